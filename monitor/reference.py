"""Reference noise model of a healthy estimate series: mean, AR prewhitening, long-run std.

Estimates from an adaptive law are strongly autocorrelated (the adaptation is a
low-pass; correlation times 0.2-2 s). Detection statistics are therefore computed on
the *prewhitened* series. With u_i = (x_i - mu) / sqrt(w_i) the standardized
deviation from the reference mean mu (w_i = 1, or the sample's variance relative to
the baseline's mean variance when variances are given), an AR(p) model

    u_i = phi_1 u_{i-1} + ... + phi_p u_{i-p} + e_i,      e_i ~ N(0, v_p)

is fitted by Yule-Walker on the baseline (Levinson-Durbin on the pooled sample
autocovariances gamma(0..p); order p by BIC, N ln v_m + m ln N, m <= max_order). The
whitened, unit-variance innovation is

    z_i = (u_i - sum_{j=1..m} phi_{m,j} u_{i-j}) / sqrt(v_m),     m = min(p, k_i)

where k_i counts the samples since the last restart (start of the series, or a gap
after gated or missing samples): right after a restart the best predictor from
fewer samples, the Levinson-Durbin order-m predictor, is used, which keeps z_i exactly
unit-variance for the stationary model.

A sustained shift delta of the parameter shifts the innovations by
delta (1 - sum phi) / sqrt(v_p) = delta / sigma_lr, with the *long-run* std

    sigma_lr = sqrt(v_p) / (1 - sum_j phi_{p,j})

(the square root of 2 pi times the spectral density at frequency 0): the quantity
against which a change must be judged, and the one a short baseline knows least well.
The asymptotic standard error of sum phi, se = sqrt(1' Gamma_p^-1 1 v_p / N), is kept
for the CUSUM design (:func:`monitor.cusum.design_cusum`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import toeplitz

from ._types import FloatArray

#: Fewest baseline samples a reference is fitted from.
MIN_SAMPLES = 20


@dataclass(frozen=True, slots=True, kw_only=True)
class Reference:
    """Healthy-baseline noise model of one scalar series.

    Parameters
    ----------
    mean : float
        Reference mean mu [parameter unit].
    coefficients : tuple of tuple of float
        Levinson-Durbin predictors: row m (m = 0..p) holds phi_{m,1..m}.
    innovation_var : tuple of float
        v_0..v_p: prediction error variance of the order-m predictor (v_0 is the
        marginal variance) [parameter unit^2].
    n_samples : int
        Baseline samples N the model was fitted from.
    phi_sum_se : float
        Standard error of sum_j phi_{p,j}.

    Examples
    --------
    >>> ref = Reference(mean=1.0, coefficients=((), (0.5,)), innovation_var=(4.0, 3.0),
    ...                 n_samples=100, phi_sum_se=0.09)
    >>> ref.order, ref.std, round(ref.long_run_std, 6)
    (1, 2.0, 3.464102)
    """

    mean: float
    coefficients: tuple[tuple[float, ...], ...]
    innovation_var: tuple[float, ...]
    n_samples: int
    phi_sum_se: float

    def __post_init__(self) -> None:
        p = len(self.innovation_var) - 1
        if p < 0 or len(self.coefficients) != p + 1:
            msg = (
                "coefficients and innovation_var must have p + 1 rows, got "
                f"{len(self.coefficients)} and {len(self.innovation_var)}"
            )
            raise ValueError(msg)
        for m, row in enumerate(self.coefficients):
            if len(row) != m:
                msg = f"coefficients row {m} must hold {m} values, got {len(row)}"
                raise ValueError(msg)
        if not all(v > 0 for v in self.innovation_var):
            msg = f"innovation_var must be > 0, got {self.innovation_var!r}"
            raise ValueError(msg)

    @property
    def order(self) -> int:
        """AR order p."""
        return len(self.innovation_var) - 1

    @property
    def std(self) -> float:
        """Marginal std sqrt(v_0) [parameter unit]."""
        return math.sqrt(self.innovation_var[0])

    @property
    def innovation_std(self) -> tuple[float, ...]:
        """sqrt(v_m), m = 0..p."""
        return tuple(math.sqrt(v) for v in self.innovation_var)

    @property
    def phi_sum(self) -> float:
        """sum_j phi_{p,j}."""
        return float(sum(self.coefficients[-1]))

    @property
    def long_run_std(self) -> float:
        """sigma_lr = sqrt(v_p) / (1 - sum phi) [parameter unit]."""
        return math.sqrt(self.innovation_var[-1]) / (1.0 - self.phi_sum)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict; :meth:`from_dict` restores it exactly."""
        return {
            "mean": self.mean,
            "coefficients": [list(row) for row in self.coefficients],
            "innovation_var": list(self.innovation_var),
            "n_samples": self.n_samples,
            "phi_sum_se": self.phi_sum_se,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Reference:
        """Inverse of :meth:`to_dict`."""
        return cls(
            mean=float(d["mean"]),
            coefficients=tuple(tuple(float(c) for c in row) for row in d["coefficients"]),
            innovation_var=tuple(float(v) for v in d["innovation_var"]),
            n_samples=int(d["n_samples"]),
            phi_sum_se=float(d["phi_sum_se"]),
        )


def levinson(gamma: FloatArray) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
    """Levinson-Durbin recursion: predictors phi_{m,.} and variances v_m, m = 0..p.

    kappa_m = (gamma_m - sum_j phi_{m-1,j} gamma_{m-j}) / v_{m-1},
    phi_{m,j} = phi_{m-1,j} - kappa_m phi_{m-1,m-j},  phi_{m,m} = kappa_m,
    v_m = v_{m-1} (1 - kappa_m^2).

    Examples
    --------
    >>> import numpy as np
    >>> coef, var = levinson(np.array([1.0, 0.5, 0.25]))   # AR(1), phi = 0.5
    >>> [tuple(round(c, 12) for c in row) for row in coef], [round(v, 12) for v in var]
    ([(), (0.5,), (0.5, 0.0)], [1.0, 0.75, 0.75])
    """
    gamma = np.asarray(gamma, dtype=np.float64)
    rows: list[tuple[float, ...]] = [()]
    var = [float(gamma[0])]
    phi = np.zeros(0)
    for m in range(1, gamma.size):
        # gamma[m-1:0:-1] = (gamma_{m-1}, ..., gamma_1), paired with phi_{m-1,1..m-1}.
        kappa = float((gamma[m] - phi @ gamma[m - 1 : 0 : -1]) / var[-1])
        phi = np.concatenate((phi - kappa * phi[::-1], [kappa]))
        rows.append(tuple(float(c) for c in phi))
        var.append(float(var[-1] * (1.0 - kappa * kappa)))
    return tuple(rows), tuple(var)


def fit_reference(
    segments: Sequence[FloatArray] | FloatArray,
    *,
    weights: Sequence[FloatArray] | FloatArray | None = None,
    max_order: int = 5,
) -> Reference:
    """Fit a :class:`Reference` to healthy baseline samples.

    Parameters
    ----------
    segments : ndarray (n,) or sequence of ndarray
        Baseline values [parameter unit]; several arrays are contiguous stretches
        (runs, or parts between gaps) pooled into one model.
    weights : same layout as `segments`, optional
        Relative variance w_i of each sample (1 when omitted).
    max_order : int
        Largest AR order tried (BIC picks p <= max_order, and p <= N / 10).

    Raises
    ------
    ValueError
        Fewer than :data:`MIN_SAMPLES` samples, or a constant series.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> rng = np.random.default_rng(0)
    >>> x = 5.0 + lfilter([1.0], [1.0, -0.8], rng.normal(0.0, 0.1, 20000))
    >>> ref = fit_reference(x)
    >>> ref.order, round(ref.coefficients[1][0], 2), round(ref.long_run_std, 1)   # 0.1 / 0.2
    (1, 0.8, 0.5)
    """
    segs = [np.asarray(segments, dtype=np.float64)] if _is_single(segments) else [
        np.asarray(s, dtype=np.float64) for s in segments
    ]
    if weights is None:
        ws = [np.ones_like(s) for s in segs]
    elif _is_single(weights):
        ws = [np.asarray(weights, dtype=np.float64)]
    else:
        ws = [np.asarray(w, dtype=np.float64) for w in weights]
    if len(ws) != len(segs) or any(w.shape != s.shape for w, s in zip(ws, segs, strict=True)):
        msg = "weights must have the same layout as segments"
        raise ValueError(msg)
    keep = [i for i, seg in enumerate(segs) if seg.size > 0]
    segs = [segs[i] for i in keep]
    ws = [ws[i] for i in keep]
    n = int(sum(s.size for s in segs))
    if n < MIN_SAMPLES:
        msg = f"a reference needs at least {MIN_SAMPLES} baseline samples, got {n}"
        raise ValueError(msg)
    x_all = np.concatenate(segs)
    w_all = np.concatenate(ws)
    if not (np.all(np.isfinite(x_all)) and np.all(np.isfinite(w_all)) and np.all(w_all > 0)):
        msg = "baseline values must be finite and weights finite and > 0"
        raise ValueError(msg)
    # Weighted mean: mu = sum(x / w) / sum(1 / w).
    mean = float(np.sum(x_all / w_all) / np.sum(1.0 / w_all))
    us = [(s - mean) / np.sqrt(w) for s, w in zip(segs, ws, strict=True)]
    max_order = int(min(max_order, n // 10))
    # Pooled biased autocovariance gamma(h) = sum_segments sum_i u_i u_{i+h} / N.
    gamma = np.array(
        [sum(float(u[h:] @ u[: u.size - h]) for u in us if u.size > h) / n
         for h in range(max_order + 1)]
    )
    if not gamma[0] > 1e-300:
        msg = "baseline values are constant: the reference std is 0"
        raise ValueError(msg)
    coefficients, variances = levinson(gamma)
    # BIC(m) = N ln v_m + m ln N.
    bic = [n * math.log(v) + m * math.log(n) for m, v in enumerate(variances)]
    p = int(np.argmin(bic))
    coefficients = coefficients[: p + 1]
    variances = variances[: p + 1]
    if p > 0:
        # Var(phi_hat) = v_p Gamma_p^-1 / N  ->  se(sum phi) = sqrt(1' Gamma_p^-1 1 v_p / N).
        ones = np.ones(p)
        quad = float(ones @ np.linalg.solve(toeplitz(gamma[:p]), ones))
        phi_sum_se = math.sqrt(max(quad, 0.0) * variances[-1] / n)
    else:
        phi_sum_se = 0.0
    return Reference(
        mean=mean,
        coefficients=coefficients,
        innovation_var=variances,
        n_samples=n,
        phi_sum_se=phi_sum_se,
    )


def whiten(
    reference: Reference,
    x: FloatArray,
    *,
    weights: FloatArray | None = None,
    starts: FloatArray | None = None,
    center: bool = True,
) -> FloatArray:
    """Whitened innovations z (..., n) of x (..., n) under `reference`.

    Parameters
    ----------
    x : ndarray, shape (..., n)
        Values along the last axis [parameter unit].
    weights : ndarray, shape (n,), optional
        Relative variance of each sample.
    starts : ndarray of bool, shape (n,), optional
        True where the predictor restarts (a gap before the sample); index 0 always.
    center : bool
        Subtract the reference mean (False to whiten regression columns).

    Examples
    --------
    >>> import numpy as np
    >>> ref = Reference(mean=0.0, coefficients=((), (0.5,)), innovation_var=(4.0, 3.0),
    ...                 n_samples=100, phi_sum_se=0.0)
    >>> z = whiten(ref, np.array([2.0, 1.0, 3.0]))
    >>> np.round(z * np.sqrt(3.0), 6)     # [2/2*sqrt(3), 1 - 0.5*2, 3 - 0.5*1]
    array([1.732051, 0.      , 2.5     ])
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[-1]
    u = x - reference.mean if center else x.copy()
    if weights is not None:
        u = u / np.sqrt(np.asarray(weights, dtype=np.float64))
    m = predictor_orders(reference.order, n, starts)
    out = u.copy()
    # z_i = (u_i - sum_j phi_{m_i, j} u_{i-j}) / sqrt(v_{m_i}), subtracting lag 1 first
    # (the same order of operations as the streaming step, so both agree to the bit).
    # lags beyond the series have no past to subtract (and u[..., : n - j] would wrap)
    for j in range(1, min(reference.order, n - 1) + 1):
        a_j = np.array([reference.coefficients[mi][j - 1] if mi >= j else 0.0 for mi in range(
            reference.order + 1)])[m]
        out[..., j:] = out[..., j:] - a_j[j:] * u[..., : n - j]
    return out / np.asarray(reference.innovation_std)[m]


def predictor_orders(order: int, n: int, starts: FloatArray | None = None) -> FloatArray:
    """m_i = min(order, samples since the last restart), shape (n,), dtype int.

    Examples
    --------
    >>> predictor_orders(2, 6, np.array([1, 0, 0, 0, 1, 0], dtype=bool))
    array([0, 1, 2, 2, 0, 1])
    """
    idx = np.arange(n)
    if starts is None:
        last = np.zeros(n, dtype=np.intp)
    else:
        flags = np.asarray(starts, dtype=bool).copy()
        if n:
            flags[0] = True
        last = np.maximum.accumulate(np.where(flags, idx, 0))
    return np.minimum(idx - last, order).astype(np.intp)


def whiten_step(reference: Reference, history: Sequence[float], u: float) -> float:
    """One whitened innovation z from a standardized value u and past u's (oldest first).

    Only the last ``reference.order`` entries of `history` are used; an empty history
    is a restart. This is the streaming form of :func:`whiten`.

    Examples
    --------
    >>> ref = Reference(mean=0.0, coefficients=((), (0.5,)), innovation_var=(4.0, 3.0),
    ...                 n_samples=100, phi_sum_se=0.0)
    >>> round(whiten_step(ref, [1.0], 3.0) ** 2 * 3.0, 12)   # (3 - 0.5)^2
    6.25
    """
    m = min(reference.order, len(history))
    acc = u
    row = reference.coefficients[m]
    for j in range(1, m + 1):
        acc = acc - row[j - 1] * history[-j]
    return acc / math.sqrt(reference.innovation_var[m])


def _is_single(x: object) -> bool:
    return isinstance(x, np.ndarray) and x.ndim == 1 or (
        isinstance(x, list | tuple) and (len(x) == 0 or np.ndim(x[0]) == 0)
    )
