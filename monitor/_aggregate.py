"""Per-sample channel contributions and bin averaging, shared by streaming and batch.

A raw estimate sample contributes to a channel when its source estimates (and
variances, if given) are finite and its excitation (the smaller of the two sources'
for the periodic amplitude) is at least the threshold. Within a bin of width
`sample_period` [s] the contributions are averaged: for the amplitude the sine and
cosine coefficients are averaged first and the amplitude is taken of the means
(less biased than averaging amplitudes of noisy vectors). Sums run in arrival order
in both paths, so that the batch bins equal the streaming bins to the bit.
"""

from __future__ import annotations

import math

import numpy as np

from ._types import FloatArray


def contributions(
    theta: FloatArray,
    excitation: FloatArray | None,
    variance: FloatArray | None,
    first: FloatArray,
    second: FloatArray,
    amplitude: FloatArray,
    threshold: float,
) -> tuple[FloatArray, ...]:
    """Channel parts of samples theta (..., n_params).

    Returns a, b (source values, zero where not valid), e (excitation, zero where
    not finite), var (channel variance, zero where not valid; nan without
    variances), valid, finite (input usable, excitation aside) and bad (non-finite
    input), each of shape (..., n_channels).
    """
    a = theta[..., first]
    b = theta[..., second]
    finite = np.isfinite(a) & np.isfinite(b)
    if excitation is None:
        e = np.ones(a.shape)
    else:
        e = np.minimum(excitation[..., first], excitation[..., second])
        finite &= np.isfinite(e)
    if variance is None:
        var = np.full(a.shape, np.nan)
    else:
        va = variance[..., first]
        vb = variance[..., second]
        finite &= np.isfinite(va) & np.isfinite(vb) & (va >= 0) & (vb >= 0)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            # Var(sqrt(a^2 + b^2)) ~ (a^2 Var a + b^2 Var b) / (a^2 + b^2) (delta method)
            r2 = a * a + b * b
            amp_var = np.where(r2 > 0, (a * a * va + b * b * vb) / np.where(r2 > 0, r2, 1.0),
                               0.5 * (va + vb))
        var = np.where(amplitude, amp_var, va)
    valid = finite & (e >= threshold)
    return (
        np.where(valid, a, 0.0),
        np.where(valid, b, 0.0),
        np.where(finite, e, 0.0),
        np.where(valid, var, 0.0) if variance is not None else var,
        valid,
        finite,
        ~finite,
    )


def close_bin(
    sum_a: FloatArray,
    sum_b: FloatArray,
    sum_e: FloatArray,
    sum_v: FloatArray | None,
    count: FloatArray,
    count_finite: FloatArray,
    amplitude: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray | None]:
    """Channel value, validity, excitation and variance of closed bins (..., n_channels).

    The excitation is the mean over all finite samples of the bin (also when they
    were below the threshold), the value and variance over the valid ones.
    """
    valid = count > 0
    n = np.where(valid, count, 1).astype(np.float64)
    ma = sum_a / n
    mb = sum_b / n
    value = np.where(amplitude, np.sqrt(ma * ma + mb * mb), ma)
    value = np.where(valid, value, np.nan)
    nf = np.where(count_finite > 0, count_finite, 1).astype(np.float64)
    exc = np.where(count_finite > 0, sum_e / nf, np.nan)
    var = None if sum_v is None else np.where(valid, sum_v / n, np.nan)
    return value, valid, exc, var


def bin_index(t: float, t0: float, period: float | None, fallback: int) -> int:
    """Bin of time t [s]: floor((t - t0) / period), or `fallback` without binning."""
    if period is None:
        return fallback
    return int(math.floor((t - t0) / period))


def bin_indices(t: FloatArray, period: float | None) -> FloatArray:
    """Batch form of :func:`bin_index` (t0 = t[0]), shape (n_samples,)."""
    if period is None:
        return np.arange(t.size)
    # the same IEEE operations as bin_index, elementwise
    return np.floor((t - t[0]) / period).astype(np.int64)


def binned_sums(
    bins: FloatArray, parts: list[FloatArray]
) -> tuple[FloatArray, list[FloatArray]]:
    """Sums of each part (n_samples, ...) per bin, added in arrival order.

    Returns the unique bin labels (n_bins,) and one (n_bins, ...) array per part.
    """
    labels, first, inverse = np.unique(bins, return_index=True, return_inverse=True)
    pos = np.arange(bins.size) - first[inverse]
    sums = [np.zeros((labels.size,) + p.shape[1:]) for p in parts]
    for j in range(int(pos.max()) + 1 if pos.size else 0):
        sel = pos == j
        rows = inverse[sel]
        for s, p in zip(sums, parts, strict=True):
            # one sample per bin in this pass: s[row] = s[row] + p, in arrival order
            s[rows] = s[rows] + p[sel]
    return labels, sums
