"""Like-with-like comparison: a channel's bias that follows the motion a window holds.

An estimate from a window of motion is biased by whatever the model leaves out, and
by how the motion splits the collinear friction terms; the bias depends on the motion
(a circle, a point-to-point move and a multi-sine give another Coulomb estimate of
the same healthy axis). Where a recording mixes motions, its estimates follow the
segment each window holds, and the scatter across segments, not the noise, then
sets what the monitor can resolve.

The excitations of the axis's monitored parameters (:mod:`estimator.excitation`, a
function of the motion only) describe the window's motion. The baseline fits the
channel's value as a linear function of them (weighted least squares, weights the
inverse relative variances)

    x_i = mu + sum_j b_j (d_ij - c_j) + e_i,       c_j = the baseline's mean of d_j,

and the monitor then watches the *motion-corrected* value

    x_i - sum_j b_j (clip(d_ij, lo_j, hi_j) - c_j),

the value the window would have given for the baseline's average motion. A window
whose motion the baseline never held (a descriptor outside the baseline's range,
widened by :data:`RANGE_MARGIN` of it) is not compared at all: the monitor treats it
as not excited. Of the descriptors that vary in the baseline (std at least
:data:`MIN_SPREAD`), the subset that predicts best out of sample is used (least
leave-one-out error; a larger subset only where it cuts that error by a tenth,
:data:`EARN`), of at most as many descriptors as give the baseline
:data:`SAMPLES_PER_COEFFICIENT` samples per fitted coefficient (with fewer samples than
the model of every usable descriptor needs, the subset fitted on either half of the
baseline in time must also predict the other half, by :data:`GAIN` against its mean).
A correction is kept only where it pays for itself (:func:`fit_motion_correction`):
the long-run std of the corrected series, inflated for the fitted coefficients, must
fall below :data:`GAIN` times the uncorrected one,
and so must its leave-one-out (PRESS) prediction error against the leave-one-out
mean's: weakly excited windows have a high leverage, and a fit that follows them
does not predict the next window of the same motion.
A change of the parameter itself moves every window's value and passes through the
correction unchanged.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ._types import FloatArray
from .reference import Reference, fit_reference

#: A correction is kept when it shrinks the long-run std to below this share of the
#: uncorrected one (after the degrees-of-freedom inflation), and its leave-one-out
#: prediction error below this share of the leave-one-out mean's: it must halve the
#: variance that sets the smallest resolvable change, in and out of sample.
GAIN = 0.7
#: A window is compared only where its motion is one the baseline held: each
#: descriptor within the baseline's range widened by this share of it on each side.
RANGE_MARGIN = 0.1
#: A further descriptor is taken only where it cuts the leave-one-out (PRESS) error of
#: the best smaller subset by a tenth: each coefficient must earn its place.
EARN = 0.9
#: Baseline samples per fitted coefficient, at least: subsets of up to n / 10 - 1
#: descriptors are tried (below 10 per coefficient of the model of every usable
#: descriptor, only those that hold across the baseline's halves are kept).
SAMPLES_PER_COEFFICIENT = 10
#: Smallest baseline std of a descriptor that takes part [excitation, 1]: the width of
#: the monitor's default gating threshold. A descriptor that moves less does not tell
#: motions apart (a circle at constant speed holds every excitation near 1), and a
#: coefficient fitted on it would follow noise, or a fault inside the baseline.
MIN_SPREAD = 0.05


@dataclass(frozen=True, slots=True, kw_only=True)
class MotionCorrection:
    """The fitted motion dependence of one channel.

    Attributes
    ----------
    sources : tuple of str
        Channel keys whose excitations describe the motion (the axis's channels).
    coefficients : tuple of float
        b_j [parameter unit per unit excitation].
    center, low, high : tuple of float
        Baseline mean, minimum and maximum of each descriptor.
    long_run_std_ratio : float
        Long-run std of the corrected baseline over the uncorrected one (dof inflated).

    Examples
    --------
    >>> m = MotionCorrection(sources=("coulomb_x",), coefficients=(2.0,), center=(0.5,),
    ...                      low=(0.2,), high=(0.9,), long_run_std_ratio=0.3)
    >>> (5.0 - m.offset(np.array([[0.5], [1.0]]))).tolist()    # 1.0 counts as 0.9
    [5.0, 4.2]
    """

    sources: tuple[str, ...]
    coefficients: tuple[float, ...]
    center: tuple[float, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    long_run_std_ratio: float

    def __post_init__(self) -> None:
        k = len(self.sources)
        if not (k and len(self.coefficients) == len(self.center) == len(self.low)
                == len(self.high) == k):
            msg = ("sources, coefficients, center, low and high must have one equal, "
                   f"non-zero length, got {len(self.sources)}, {len(self.coefficients)}, "
                   f"{len(self.center)}, {len(self.low)}, {len(self.high)}")
            raise ValueError(msg)

    def offset(self, d: FloatArray) -> FloatArray:
        """sum_j b_j (clip(d_j) - c_j), shape d.shape[:-1] (d: (..., k)).

        Accumulated term by term in the order of `sources`, the same IEEE operations as
        :meth:`offset_one`, so that the batch and the streaming monitor agree to the bit.
        """
        d = np.asarray(d, dtype=np.float64)
        out = np.zeros(d.shape[:-1])
        for j, b in enumerate(self.coefficients):
            dj = d[..., j]
            dj = np.minimum(np.maximum(np.where(np.isfinite(dj), dj, 0.0), self.low[j]),
                            self.high[j])
            out = out + b * (dj - self.center[j])
        return out

    def offset_one(self, d: Sequence[float]) -> float:
        """Scalar form of :meth:`offset`."""
        out = 0.0
        for j, b in enumerate(self.coefficients):
            dj = float(d[j])
            dj = 0.0 if not math.isfinite(dj) else dj
            dj = min(max(dj, self.low[j]), self.high[j])
            out = out + b * (dj - self.center[j])
        return out

    def covers(self, d: FloatArray) -> FloatArray:
        """Whether each row of d (..., k) is a motion the baseline held: every descriptor
        within the baseline's range widened by RANGE_MARGIN of it on each side. Shape
        d.shape[:-1], bool."""
        d = np.asarray(d, dtype=np.float64)
        ok = np.ones(d.shape[:-1], dtype=bool)
        for j in range(len(self.coefficients)):
            pad = RANGE_MARGIN * (self.high[j] - self.low[j])
            dj = d[..., j]
            ok &= (dj >= self.low[j] - pad) & (dj <= self.high[j] + pad)
        return ok

    def covers_one(self, d: Sequence[float]) -> bool:
        """Scalar form of :meth:`covers`."""
        for j in range(len(self.coefficients)):
            pad = RANGE_MARGIN * (self.high[j] - self.low[j])
            dj = float(d[j])
            if not (dj >= self.low[j] - pad and dj <= self.high[j] + pad):
                return False
        return True

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"sources": list(self.sources), "coefficients": list(self.coefficients),
                "center": list(self.center), "low": list(self.low), "high": list(self.high),
                "long_run_std_ratio": self.long_run_std_ratio}

    @classmethod
    def from_dict(cls, d: Mapping) -> MotionCorrection:
        """Inverse of :meth:`to_dict`."""
        return cls(sources=tuple(str(s) for s in d["sources"]),
                   coefficients=tuple(float(x) for x in d["coefficients"]),
                   center=tuple(float(x) for x in d["center"]),
                   low=tuple(float(x) for x in d["low"]),
                   high=tuple(float(x) for x in d["high"]),
                   long_run_std_ratio=float(d["long_run_std_ratio"]))


def _holds_across_halves(x: FloatArray, dc: FloatArray, sw: FloatArray) -> bool:
    """Whether a correction fitted on one half of the baseline (in time) predicts the
    other half better than that half's mean does, both ways, by GAIN: with fewer
    samples than the full model needs, the subset was chosen among few, and it must
    hold on motion of the baseline it was not fitted to."""
    n = x.size
    halves = (np.arange(n) < n // 2, np.arange(n) >= n // 2)
    err_c = err_m = 0.0
    for fit_on, test in (halves, halves[::-1]):
        a = np.column_stack([np.ones(int(fit_on.sum())), dc[fit_on]]) * sw[fit_on, None]
        coef, _, rank, _ = np.linalg.lstsq(a, x[fit_on] * sw[fit_on], rcond=None)
        if rank < a.shape[1]:
            return False
        mean = float(np.sum(x[fit_on] * sw[fit_on] ** 2) / np.sum(sw[fit_on] ** 2))
        pred = coef[0] + dc[test] @ coef[1:]
        err_c += float(np.sum(((x[test] - pred) * sw[test]) ** 2))
        err_m += float(np.sum(((x[test] - mean) * sw[test]) ** 2))
    return err_m > 0 and math.sqrt(err_c / err_m) < GAIN


def fit_motion_correction(
    segments: Sequence[FloatArray],
    descriptors: Sequence[FloatArray],
    sources: Sequence[str],
    *,
    weights: Sequence[FloatArray] | None = None,
    max_order: int = 5,
) -> tuple[MotionCorrection | None, Reference | None]:
    """Fit a channel's motion correction and the reference of the corrected series.

    Parameters
    ----------
    segments : sequence of ndarray (n_s,)
        Contiguous baseline stretches of the channel's values.
    descriptors : sequence of ndarray (n_s, k)
        The source channels' excitations at the same samples.
    sources : sequence of str
        The k source keys.
    weights : sequence of ndarray (n_s,), optional
        Relative variances of the values.
    max_order : int
        As for :func:`monitor.reference.fit_reference`.

    Returns
    -------
    (MotionCorrection, Reference) where the correction pays for itself (module
    docstring), else (None, None). The reference's variances are inflated by
    n / (n - k - 1) for the fitted coefficients.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> d = np.repeat([0.3, 0.8, 0.5], 40)[:, None] + rng.normal(0, 0.01, (120, 1))
    >>> x = 5.0 + 2.0 * (d[:, 0] - 0.5) + rng.normal(0, 0.05, 120)
    >>> m, ref = fit_motion_correction([x], [d], ["coulomb_x"])
    >>> round(m.coefficients[0], 1), round(ref.long_run_std, 2)
    (2.0, 0.05)
    """
    k = len(sources)
    x = np.concatenate([np.asarray(s, dtype=np.float64) for s in segments])
    d = np.concatenate([np.asarray(s, dtype=np.float64).reshape(-1, k) for s in descriptors])
    n = x.size
    w = np.ones(n) if weights is None else np.concatenate(
        [np.asarray(s, dtype=np.float64) for s in weights])
    d = np.nan_to_num(d)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(w)) and np.all(w > 0)):
        return None, None
    center = np.sum(d / w[:, None], axis=0) / np.sum(1.0 / w)
    spread = np.sqrt(np.sum((d - center) ** 2 / w[:, None], axis=0) / np.sum(1.0 / w))
    usable = [j for j in range(k) if spread[j] >= MIN_SPREAD]
    few = n < SAMPLES_PER_COEFFICIENT * (len(usable) + 1)
    max_size = min(len(usable), n // SAMPLES_PER_COEFFICIENT - 1)
    if max_size < 1:
        return None, None
    sw = 1.0 / np.sqrt(w)
    # leave-one-out deviations from the mean, x_i - mean_(-i), in the weighted metric
    mean_w = float(np.sum(x / w) / np.sum(1.0 / w))
    h0 = (1.0 / w) / np.sum(1.0 / w)
    loo_mean = float(np.sum(((x - mean_w) * sw / (1.0 - h0)) ** 2))
    if not loo_mean > 0:
        return None, None
    # the subset of descriptors that predicts best out of sample: smallest PRESS (the
    # leave-one-out residuals e_i / (1 - h_ii); weakly excited windows have a high
    # leverage)
    best: tuple[float, list[int], FloatArray] | None = None
    for size in range(1, max_size + 1):
        # a larger subset is taken only where its best cuts PRESS by EARN
        floor = math.inf if best is None else EARN * best[0]
        size_best: tuple[float, list[int], FloatArray] | None = None
        for subset in itertools.combinations(usable, size):
            cols = list(subset)
            a = np.column_stack([np.ones(n), d[:, cols] - center[cols]]) * sw[:, None]
            coef, _, rank, _ = np.linalg.lstsq(a, x * sw, rcond=None)
            if rank < size + 1:
                continue
            q, _ = np.linalg.qr(a)
            lev = np.minimum(np.sum(q * q, axis=1), 1.0 - 1e-12)
            press = float(np.sum(((x * sw - a @ coef) / (1.0 - lev)) ** 2))
            if press < floor and (size_best is None or press < size_best[0]):
                size_best = (press, cols, coef)
        if size_best is not None:
            best = size_best
    if best is None or not math.sqrt(best[0] / loo_mean) < GAIN:
        return None, None
    _, keep, coef = best
    if few and not _holds_across_halves(x, d[:, keep] - center[keep], sw):
        return None, None
    k = len(keep)
    dk = d[:, keep]
    corr = MotionCorrection(sources=tuple(sources[j] for j in keep),
                            coefficients=tuple(float(c) for c in coef[1:]),
                            center=tuple(float(c) for c in center[keep]),
                            low=tuple(float(c) for c in dk.min(axis=0)),
                            high=tuple(float(c) for c in dk.max(axis=0)),
                            long_run_std_ratio=math.nan)
    raw_segs = [np.asarray(s, dtype=np.float64) for s in segments]
    bounds = np.cumsum([0] + [s.size for s in raw_segs])
    fixed = [s - corr.offset(dk[lo:hi])
             for s, lo, hi in zip(raw_segs, bounds[:-1], bounds[1:], strict=True)]
    try:
        raw = fit_reference(raw_segs, weights=weights, max_order=max_order)
        ref = fit_reference(fixed, weights=weights, max_order=max_order)
    except ValueError:
        return None, None
    inflate = n / (n - k - 1)
    ref = Reference(mean=ref.mean, coefficients=ref.coefficients,
                    innovation_var=tuple(v * inflate for v in ref.innovation_var),
                    n_samples=ref.n_samples, phi_sum_se=ref.phi_sum_se)
    ratio = ref.long_run_std / raw.long_run_std if raw.long_run_std > 0 else math.inf
    if not (ratio < GAIN):
        return None, None
    return replace(corr, long_run_std_ratio=float(ratio)), ref
