"""Two-sided CUSUM on whitened innovations, designed from a stated change and false-alarm rate.

Recurrence (Page 1954), on the unit-variance innovations z of
:mod:`monitor.reference`:

    g+_i = max(0, g+_{i-1} + z_i - k),      g-_i = max(0, g-_{i-1} - z_i - k)

alarm when g+ > h or g- > h; the statistics then restart at zero and the reference
is kept. The change-point estimate is the sample after the last zero of the
statistic that crossed.

Design (:func:`design_cusum`). The user states the smallest change worth detecting,
delta_min [parameter unit], and the false alarms they accept, one per N hours. With
the baseline's long-run std sigma_lr a sustained shift delta moves z by
delta / sigma_lr, so the drift is half the smallest shift:

    k = delta_min / (2 sigma_lr).

The in-control average run length of a one-sided CUSUM on z ~ N(mu, s^2) is, by
Siegmund's (1985) corrected Brownian approximation,

    ARL(Delta, b) = (exp(-2 Delta b) + 2 Delta b - 1) / (2 Delta^2)    (b^2 if Delta = 0),
    Delta = (mu - k) / s,     b = h / s + 1.166,

and the two sides combine as 1/ARL0 = 1/ARL+ + 1/ARL-. The target, in samples per
channel, is ARL0 = n_channels N 3600 / T_s (T_s the monitored sample period [s]; the
stated rate is for the whole monitor, split evenly over its channels, a union bound).
h solves ARL0(h) = target.

The baseline is finite, so its mean and noise are only estimated; an error of a few
percent in the scale changes ARL0 by a large factor (it is exponential in k b). The
design therefore holds with probability `confidence` over the baseline draw
("guaranteed conditional performance", Gandy & Kvaloy 2013, here with asymptotic
bounds instead of a bootstrap). With N baseline samples, alpha = (1 - confidence)/3
for each of three bounds (Bonferroni):

* reference mean error, in z units: |mu| <= eps s, eps = z_{1-alpha/2} / sqrt(N);
* innovation std: s_v = sqrt((N - p) / chi2_{alpha}(N - p));
* persistence (sum phi underestimated makes the whitened z's long-run std > 1):
  s_lr = d / (d - z_{1-alpha} se(sum phi)), d = 1 - sum phi (capped at 2);

and s = s_v s_lr. h is solved with Delta+- = +-eps - k/s. When eps > k / (2 s) the
baseline cannot resolve delta_min: the drift is raised to k = 2 s eps (the
resolvable change, min_change_used = 2 k sigma_lr) and ``resolution_limited`` is
set, with a RuntimeWarning. ``confidence=None`` gives the plug-in design (s = 1,
eps = 0). Autocorrelation is handled by the prewhitening (:mod:`monitor.reference`);
the calibration is checked by simulation in tests/test_monitor_calibration.py.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass

from scipy.optimize import brentq
from scipy.stats import chi2, norm

from . import _validate as v
from .reference import Reference, fit_reference, whiten_step

#: Siegmund's overshoot correction 2 * 0.583 for Gaussian increments.
OVERSHOOT = 1.166


def cusum_step(g_up: float, g_down: float, z: float, drift: float) -> tuple[float, float]:
    """One two-sided CUSUM step: (max(0, g+ + z - k), max(0, g- - z - k)).

    Examples
    --------
    >>> cusum_step(0.0, 0.0, 2.0, 0.5)
    (1.5, 0.0)
    >>> cusum_step(1.5, 0.0, -1.0, 0.5)
    (0.0, 0.5)
    """
    return max(0.0, g_up + z - drift), max(0.0, g_down - z - drift)


def siegmund_arl(
    drift: float, threshold: float, *, shift: float = 0.0, scale: float = 1.0
) -> float:
    """Average run length [samples] of a one-sided CUSUM on z ~ N(shift, scale^2).

    Examples
    --------
    >>> round(siegmund_arl(0.5, 5.0))       # classic table value: 938 (exact ~930)
    938
    >>> round(siegmund_arl(0.5, 5.0, shift=1.0), 1)   # 1-sigma shift (exact ~10.4)
    10.3
    """
    delta = (shift - drift) / scale
    b = threshold / scale + OVERSHOOT
    if abs(delta) < 1e-12:
        return b * b
    x = -2.0 * delta * b
    if x > 700.0:
        return math.inf
    # (exp(x) - x - 1) / (2 delta^2), written with expm1 for small |x|.
    return (math.expm1(x) - x) / (2.0 * delta * delta)


def two_sided_arl(
    drift: float, threshold: float, *, shift: float = 0.0, scale: float = 1.0
) -> float:
    """ARL [samples] of the two-sided CUSUM: 1/ARL = 1/ARL+(shift) + 1/ARL-(-shift).

    Examples
    --------
    >>> round(two_sided_arl(0.5, 5.0))
    469
    """
    up = siegmund_arl(drift, threshold, shift=shift, scale=scale)
    down = siegmund_arl(drift, threshold, shift=-shift, scale=scale)
    return 1.0 / (1.0 / up + 1.0 / down)


# Threshold returned when h = 0 would already meet the false-alarm target [z units].
_MIN_THRESHOLD = 1e-9


def cusum_threshold(drift: float, arl0: float, *, shift: float = 0.0, scale: float = 1.0) -> float:
    """Threshold h with two-sided ARL0 = `arl0` [samples] for the given drift.

    Examples
    --------
    >>> h = cusum_threshold(0.5, 469.0)
    >>> round(h, 2)
    5.0
    """
    drift = v.positive(drift, "drift", "[z units]")
    arl0 = v.positive(arl0, "arl0", "[samples]")

    def gap(h: float) -> float:
        return math.log(two_sided_arl(drift, h, shift=shift, scale=scale)) - math.log(arl0)

    if gap(0.0) >= 0.0:
        # Even h -> 0 (alarm on the first z beyond the drift) meets the target: the drift
        # alone keeps false alarms rarer than asked. Cusum needs h > 0, so return the
        # smallest threshold it accepts with the same behaviour.
        return _MIN_THRESHOLD
    hi = 1.0
    while gap(hi) < 0.0:
        hi *= 2.0
        if hi > 1e9:
            msg = f"no threshold reaches arl0={arl0!r} [samples] with drift={drift!r}"
            raise ValueError(msg)
    return float(brentq(gap, 0.0, hi, xtol=1e-10, rtol=1e-12))


@dataclass(frozen=True, slots=True, kw_only=True)
class CusumDesign:
    """Drift and threshold of one channel's CUSUM and where they come from.

    Parameters
    ----------
    drift, threshold : float
        k and h [z units].
    min_change : float
        Smallest change worth detecting as stated [parameter unit].
    min_change_used : float
        The change the drift is designed for (larger when resolution limited).
    false_alarm_hours : float
        Stated: one false alarm per this many hours of operation (whole monitor).
    n_channels : int
        Channels sharing that budget.
    arl0 : float
        Target in-control run length of this channel [samples].
    sample_period : float
        Monitored sample period T_s [s].
    long_run_std : float
        sigma_lr of the baseline [parameter unit].
    mean_bias, scale : float
        eps and s of the baseline-uncertainty bounds (0 and 1 for the plug-in design).
    confidence : float or None
        Probability over the baseline draw that the stated rate holds.
    resolution_limited : bool
        True if the baseline could not resolve `min_change` (see module docstring).

    Examples
    --------
    >>> d = CusumDesign(drift=0.5, threshold=5.0, min_change=1.0, min_change_used=1.0,
    ...                 false_alarm_hours=1.0, n_channels=1, arl0=469.0,
    ...                 sample_period=0.1, long_run_std=1.0, mean_bias=0.0, scale=1.0,
    ...                 confidence=None, resolution_limited=False)
    >>> CusumDesign.from_dict(d.to_dict()) == d
    True
    """

    drift: float
    threshold: float
    min_change: float
    min_change_used: float
    false_alarm_hours: float
    n_channels: int
    arl0: float
    sample_period: float
    long_run_std: float
    mean_bias: float
    scale: float
    confidence: float | None
    resolution_limited: bool

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict of the fields."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> CusumDesign:
        """Inverse of :meth:`to_dict`."""
        return cls(**d)


def design_cusum(
    reference: Reference,
    *,
    min_change: float,
    sample_period: float,
    false_alarm_hours: float,
    n_channels: int = 1,
    confidence: float | None = 0.9,
    name: str = "channel",
) -> CusumDesign:
    """Drift and threshold from the smallest change and the accepted false-alarm rate.

    Parameters
    ----------
    reference : Reference
        Baseline noise model (gives sigma_lr, N, p, se(sum phi)).
    min_change : float
        Smallest change worth detecting [parameter unit], > 0.
    sample_period : float
        Monitored sample period [s].
    false_alarm_hours : float
        One false alarm per this many hours for the whole monitor.
    n_channels : int
        Number of channels sharing the false-alarm budget.
    confidence : float in (0, 1) or None
        Baseline-uncertainty guarantee (module docstring); None: plug-in design.
    name : str
        Channel name used in the warning.

    Examples
    --------
    >>> ref = Reference(mean=5.0, coefficients=((),), innovation_var=(0.01,),
    ...                 n_samples=10**6, phi_sum_se=0.0)
    >>> d = design_cusum(ref, min_change=0.1, sample_period=0.1,
    ...                  false_alarm_hours=1.0, confidence=None)
    >>> d.drift, round(d.threshold, 2), d.arl0
    (0.5, 9.33, 36000.0)
    """
    min_change = v.positive(min_change, "min_change", "[parameter unit]")
    sample_period = v.positive(sample_period, "sample_period", "[s]")
    false_alarm_hours = v.positive(false_alarm_hours, "false_alarm_hours", "[h]")
    n_channels = v.integer(n_channels, "n_channels", minimum=1)
    sigma_lr = reference.long_run_std
    arl0 = n_channels * false_alarm_hours * 3600.0 / sample_period
    k = min_change / (2.0 * sigma_lr)
    limited = False
    if confidence is None:
        eps, scale = 0.0, 1.0
    else:
        confidence = v.open_unit(confidence, "confidence")
        alpha = (1.0 - confidence) / 3.0
        n = reference.n_samples
        p = reference.order
        eps = float(norm.ppf(1.0 - alpha / 2.0)) / math.sqrt(n)
        s_v = math.sqrt((n - p) / float(chi2.ppf(alpha, n - p)))
        d = 1.0 - reference.phi_sum
        u = float(norm.ppf(1.0 - alpha)) * reference.phi_sum_se
        if u < d / 2.0:
            s_lr = d / (d - u)
        else:
            s_lr, limited = 2.0, True
        scale = s_v * s_lr
        if eps > k / (2.0 * scale):
            k, limited = 2.0 * scale * eps, True
    if limited:
        msg = (
            f"baseline of {name} is too short to resolve min_change={min_change:.6g} "
            f"[parameter unit] at confidence {confidence}: designed for "
            f"{2.0 * k * sigma_lr:.6g} instead ({reference.n_samples} samples; give a "
            "longer baseline, ideally over 100 correlation times)"
        )
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    h = cusum_threshold(k, arl0, shift=eps * scale, scale=scale)
    return CusumDesign(
        drift=k,
        threshold=h,
        min_change=min_change,
        min_change_used=2.0 * k * sigma_lr,
        false_alarm_hours=false_alarm_hours,
        n_channels=n_channels,
        arl0=arl0,
        sample_period=sample_period,
        long_run_std=sigma_lr,
        mean_bias=eps,
        scale=scale,
        confidence=confidence,
        resolution_limited=limited,
    )


@dataclass(frozen=True, slots=True)
class CusumState:
    """Snapshot after one :meth:`Cusum.update`.

    Attributes
    ----------
    n_seen : int
        Samples consumed, warm-up included.
    ready : bool
        False while the reference is being estimated.
    g_up, g_down : float
        Upper and lower statistics [z units] (before the restart on an alarm).
    alarm : bool
        A statistic crossed the threshold on this sample.
    z : float
        Whitened innovation of this sample (nan during warm-up).
    direction : int
        +1 (upward change) or -1 (downward) on an alarm, else 0.
    onset : int
        On an alarm, 0-based index (counting every sample seen) of the estimated
        first changed sample; -1 otherwise.
    """

    n_seen: int
    ready: bool
    g_up: float
    g_down: float
    alarm: bool
    z: float
    direction: int
    onset: int


class Cusum:
    """Two-sided CUSUM on AR-prewhitened standardized deviations from a reference.

    Parameters
    ----------
    drift : float
        k [z units], > 0 (see :func:`design_cusum`).
    threshold : float
        h [z units], > 0.
    n_warmup : int
        Samples that estimate the reference when none is given (>= 20, and
        >= 10 max_order); they are not tested.
    reference : Reference, optional
        A frozen reference from a healthy baseline; then there is no warm-up.
    max_order : int
        Largest AR order fitted at the end of the warm-up (0: plain mean and std).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> det = Cusum(drift=0.5, threshold=5.0, n_warmup=50)
    >>> xs = np.concatenate([rng.normal(0.0, 1.0, 100), rng.normal(3.0, 1.0, 20)])
    >>> states = [det.update(x) for x in xs]
    >>> states[49].ready, states[50].ready
    (False, True)
    >>> first = next(s for s in states if s.alarm)
    >>> first.direction, 100 <= first.n_seen - 1 <= 105, first.onset >= 98
    (1, True, True)
    """

    def __init__(
        self,
        *,
        drift: float = 0.5,
        threshold: float = 5.0,
        n_warmup: int = 50,
        reference: Reference | None = None,
        max_order: int = 0,
    ) -> None:
        self.drift = v.positive(drift, "drift", "[z units]")
        self.threshold = v.positive(threshold, "threshold", "[z units]")
        self.max_order = v.integer(max_order, "max_order", minimum=0, maximum=20)
        self.n_warmup = v.integer(n_warmup, "n_warmup", minimum=20)
        if self.n_warmup < 10 * self.max_order:
            msg = f"n_warmup must be >= 10 * max_order = {10 * self.max_order}, got {n_warmup}"
            raise ValueError(msg)
        if reference is not None and not isinstance(reference, Reference):
            msg = f"reference must be a Reference, got {type(reference).__name__}"
            raise TypeError(msg)
        self._given = reference
        self.reset()

    @property
    def reference(self) -> Reference | None:
        """The frozen reference (None during the warm-up)."""
        return self._reference

    def reset(self) -> None:
        """Forget everything, including a reference estimated in the warm-up."""
        self._reference = self._given
        self._n_seen = 0
        self._warm_x: list[float] = []
        self._warm_w: list[float] = []
        self._history: list[float] = []
        self._g_up = 0.0
        self._g_down = 0.0
        self._up_start = -1
        self._down_start = -1

    def interrupt(self) -> None:
        """Restart the whitening predictor (a gap: the next sample has no usable past)."""
        self._history = []

    def update(self, x: float, *, weight: float = 1.0) -> CusumState:
        """Consume one sample x [parameter unit] with relative variance `weight`."""
        x = v.as_float(x, "x")
        weight = v.positive(weight, "weight")
        i = self._n_seen
        self._n_seen += 1
        if self._reference is None:
            self._warm_x.append(x)
            self._warm_w.append(weight)
            if len(self._warm_x) == self.n_warmup:
                ref = fit_reference(self._warm_x, weights=self._warm_w, max_order=self.max_order)
                self._reference = ref
                us = [(a - ref.mean) / math.sqrt(w) for a, w in zip(self._warm_x, self._warm_w,
                                                                    strict=True)]
                self._history = us[len(us) - ref.order :] if ref.order else []
                self._warm_x, self._warm_w = [], []
            return CusumState(i + 1, False, 0.0, 0.0, False, math.nan, 0, -1)
        ref = self._reference
        u = (x - ref.mean) / math.sqrt(weight)
        z = whiten_step(ref, self._history, u)
        if ref.order:
            self._history.append(u)
            if len(self._history) > ref.order:
                del self._history[0]
        g_up, g_down = cusum_step(self._g_up, self._g_down, z, self.drift)
        # Page's change-point estimate: the sample after the statistic's last zero.
        if g_up > 0.0 and self._g_up == 0.0:
            self._up_start = i
        elif g_up == 0.0:
            self._up_start = -1
        if g_down > 0.0 and self._g_down == 0.0:
            self._down_start = i
        elif g_down == 0.0:
            self._down_start = -1
        self._g_up, self._g_down = g_up, g_down
        h = self.threshold
        if g_up > h or g_down > h:
            up = g_up - h >= g_down - h
            onset = self._up_start if up else self._down_start
            self._g_up = self._g_down = 0.0
            self._up_start = self._down_start = -1
            return CusumState(i + 1, True, g_up, g_down, True, z, 1 if up else -1, onset)
        return CusumState(i + 1, True, g_up, g_down, False, z, 0, -1)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready state; :meth:`from_dict` resumes exactly."""
        return {
            "drift": self.drift,
            "threshold": self.threshold,
            "n_warmup": self.n_warmup,
            "max_order": self.max_order,
            "given_reference": None if self._given is None else self._given.to_dict(),
            "reference": None if self._reference is None else self._reference.to_dict(),
            "n_seen": self._n_seen,
            "warm_x": list(self._warm_x),
            "warm_w": list(self._warm_w),
            "history": list(self._history),
            "g_up": self._g_up,
            "g_down": self._g_down,
            "up_start": self._up_start,
            "down_start": self._down_start,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Cusum:
        """Rebuild a detector from :meth:`to_dict` output."""
        given = None if d["given_reference"] is None else Reference.from_dict(d["given_reference"])
        det = cls(
            drift=d["drift"],
            threshold=d["threshold"],
            n_warmup=d["n_warmup"],
            reference=given,
            max_order=d["max_order"],
        )
        det._reference = None if d["reference"] is None else Reference.from_dict(d["reference"])
        det._n_seen = int(d["n_seen"])
        det._warm_x = [float(a) for a in d["warm_x"]]
        det._warm_w = [float(a) for a in d["warm_w"]]
        det._history = [float(a) for a in d["history"]]
        det._g_up = float(d["g_up"])
        det._g_down = float(d["g_down"])
        det._up_start = int(d["up_start"])
        det._down_start = int(d["down_start"])
        return det


def _cusum_kernel(
    z: list[float], drift: float, threshold: float, g_up: float = 0.0, g_down: float = 0.0,
    up_start: int = -1, down_start: int = -1, offset: int = 0,
) -> tuple[list[float], list[float], list[int], list[int], tuple[float, float, int, int]]:
    """Batch form of the CUSUM part of :meth:`Cusum.update` (same arithmetic).

    Returns g_up, g_down (before restarts), direction (0/+1/-1) and onset per sample
    (indices count from `offset`), and the final (g_up, g_down, up_start, down_start).
    """
    gu_out: list[float] = []
    gd_out: list[float] = []
    dirs: list[int] = []
    onsets: list[int] = []
    h = threshold
    for n, zi in enumerate(z):
        i = n + offset
        gu = max(0.0, g_up + zi - drift)
        gd = max(0.0, g_down - zi - drift)
        if gu > 0.0 and g_up == 0.0:
            up_start = i
        elif gu == 0.0:
            up_start = -1
        if gd > 0.0 and g_down == 0.0:
            down_start = i
        elif gd == 0.0:
            down_start = -1
        gu_out.append(gu)
        gd_out.append(gd)
        if gu > h or gd > h:
            up = gu - h >= gd - h
            dirs.append(1 if up else -1)
            onsets.append(up_start if up else down_start)
            g_up = g_down = 0.0
            up_start = down_start = -1
        else:
            dirs.append(0)
            onsets.append(-1)
            g_up, g_down = gu, gd
    return gu_out, gd_out, dirs, onsets, (g_up, g_down, up_start, down_start)
