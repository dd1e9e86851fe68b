"""Healthy baseline: per channel the noise model, the trend noise and the CUSUM design.

:func:`fit_baseline` takes one or more healthy reference runs (timestamps, estimate
vectors with their labels, optional excitation and variances), bins and gates them
exactly as the monitor does, and fits per monitored channel

* a :class:`~monitor.reference.Reference` (mean, AR prewhitening, long-run std),
* a :class:`~monitor.trend.TrendNoise` (Whittle estimate for the Kalman trend),
* a :class:`~monitor.cusum.CusumDesign` from the settings' smallest change and
  false-alarm rate, the rate shared by all calibrated channels.

A channel with too few excited samples in the baseline stays uncalibrated: its health
is ``not_enough_baseline`` (with the seconds of excited baseline it lacked,
:attr:`Baseline.needed`) and it never raises alarms. The nominal sample
period is the median spacing of the monitored (binned) samples within runs.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from . import _validate as v
from ._aggregate import bin_indices, binned_sums, close_bin, contributions
from ._types import FloatArray
from .channels import Channel, channel_sources, monitored_channels
from .classify import separability
from .cusum import CusumDesign, design_cusum
from .motion import MotionCorrection, fit_motion_correction
from .reference import MIN_SAMPLES, Reference, fit_reference
from .settings import MonitorSettings
from .trend import TrendNoise, estimate_trend_noise


@dataclass(frozen=True, slots=True, kw_only=True)
class ChannelBaseline:
    """Calibration of one channel.

    Attributes
    ----------
    key : str
        Channel key (``coulomb_x``).
    reference : Reference
    trend_noise : TrendNoise
    design : CusumDesign
    variance_ref : float or None
        Mean baseline variance (relative weights w = variance / variance_ref), None
        when the baseline had no variances.
    n_samples : int
        Monitored baseline samples used.
    t_start, t_end : float
        Baseline time span [s].
    mean_excitation : float
    motion : MotionCorrection or None
        The channel's motion correction (:mod:`monitor.motion`), None when the
        baseline's values do not follow the motion enough to need one.
    """

    key: str
    reference: Reference
    trend_noise: TrendNoise
    design: CusumDesign
    variance_ref: float | None
    n_samples: int
    t_start: float
    t_end: float
    mean_excitation: float
    motion: MotionCorrection | None = None

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {
            "key": self.key,
            "reference": self.reference.to_dict(),
            "trend_noise": self.trend_noise.to_dict(),
            "design": self.design.to_dict(),
            "variance_ref": self.variance_ref,
            "n_samples": self.n_samples,
            "t_start": self.t_start,
            "t_end": self.t_end,
            "mean_excitation": self.mean_excitation,
            "motion": None if self.motion is None else self.motion.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> ChannelBaseline:
        """Inverse of :meth:`to_dict`."""
        return cls(
            key=str(d["key"]),
            reference=Reference.from_dict(d["reference"]),
            trend_noise=TrendNoise.from_dict(d["trend_noise"]),
            design=CusumDesign.from_dict(d["design"]),
            variance_ref=None if d["variance_ref"] is None else float(d["variance_ref"]),
            n_samples=int(d["n_samples"]),
            t_start=float(d["t_start"]),
            t_end=float(d["t_end"]),
            mean_excitation=float(d["mean_excitation"]),
            motion=None if d.get("motion") is None else MotionCorrection.from_dict(d["motion"]),
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class Baseline:
    """Calibration of a monitor: per channel, plus the nominal sample period.

    Attributes
    ----------
    channels : tuple of ChannelBaseline
    sample_period : float
        Nominal period T_s of the monitored samples [s].
    uncalibrated : mapping of str to str
        Channel key -> why it could not be calibrated.
    needed : mapping of str to float
        Uncalibrated channel key -> seconds of excited baseline it lacked [s]: the
        missing samples of :data:`monitor.reference.MIN_SAMPLES` times the sample
        period (absent when more samples would not help, e.g. a constant series).

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(0.0, 300.0, 0.01)                     # 100 Hz for 5 min
    >>> noise = lfilter([0.02], [1.0, -0.98], rng.normal(0.0, 0.05, t.size))
    >>> theta = np.stack([5.0 + noise, 15.0 + 3.0 * noise], axis=1)
    >>> base = fit_baseline(t, theta, ["coulomb_x", "viscous_x"])
    >>> [c.key for c in base.channels], round(base.sample_period, 3)
    (['coulomb_x', 'viscous_x'], 0.1)
    >>> round(base.channel("coulomb_x").reference.mean, 2)
    5.0
    >>> base.separability("coulomb_x", 0.5, 10.0) > 3.84    # a 0.5 N ramp over 10 s
    True
    """

    channels: tuple[ChannelBaseline, ...]
    sample_period: float
    uncalibrated: Mapping[str, str]
    needed: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(self.channels))
        object.__setattr__(self, "uncalibrated", MappingProxyType(dict(self.uncalibrated)))
        object.__setattr__(self, "needed", MappingProxyType(
            {str(k): float(x) for k, x in dict(self.needed).items()}))

    @property
    def keys(self) -> tuple[str, ...]:
        """Keys of the calibrated channels."""
        return tuple(c.key for c in self.channels)

    def channel(self, key: str) -> ChannelBaseline:
        """The calibration of channel `key`."""
        for c in self.channels:
            if c.key == key:
                return c
        msg = f"key must be a calibrated channel {self.keys}, got {key!r}"
        raise ValueError(msg)

    def separability(self, key: str, delta: float, duration: float, *,
                     sustained: bool = False) -> float:
        """Step-vs-ramp separability of a ramp on channel `key`.

        :func:`monitor.classify.separability` with this channel's long-run std and the
        nominal sample period; below chi2_{1, 1-alpha} a ramp of rise `delta`
        [parameter unit] over `duration` [s] counts as either kind.
        """
        cb = self.channel(key)
        return separability(delta, duration, long_run_std=cb.reference.long_run_std,
                            sample_period=self.sample_period, sustained=sustained)

    def __reduce__(self) -> tuple[object, tuple[object, ...]]:
        # Pickle through the JSON form: the read-only mappings (MappingProxyType) held by
        # this class cannot be pickled, and worker processes need to receive it.
        return (type(self).from_dict, (self.to_dict(),))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {
            "channels": [c.to_dict() for c in self.channels],
            "sample_period": self.sample_period,
            "uncalibrated": dict(self.uncalibrated),
            "needed": dict(self.needed),
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> Baseline:
        """Inverse of :meth:`to_dict`."""
        return cls(
            channels=tuple(ChannelBaseline.from_dict(c) for c in d["channels"]),
            sample_period=float(d["sample_period"]),
            uncalibrated=dict(d["uncalibrated"]),
            needed=dict(d.get("needed", {})),
        )


@dataclass(frozen=True, slots=True, eq=False)
class _Bins:
    """Binned, gated channel values of one run (arrays owned, shape (n_bins, n_ch))."""

    labels: FloatArray   # bin labels (int), (n_bins,)
    t: FloatArray        # mean raw time per bin [s], (n_bins,)
    value: FloatArray
    valid: FloatArray
    excitation: FloatArray
    variance: FloatArray | None
    nonfinite: FloatArray  # raw samples skipped per channel for non-finite input, (n_ch,)
    first_bad_t: float | None


def check_times(t: FloatArray, *, offset: int = 0, previous: float | None = None) -> None:
    """Refuse non-finite or backward timestamps, naming the sample and both times.

    Examples
    --------
    >>> import numpy as np
    >>> check_times(np.array([0.0, 1.0, 0.5]))
    Traceback (most recent call last):
    ...
    ValueError: t must not go backwards: sample 2 has t=0.5 [s] < previous t=1.0 [s]
    """
    if not np.all(np.isfinite(t)):
        i = int(np.argmax(~np.isfinite(t)))
        msg = f"t must be finite [s], got {t[i]!r} at sample {i + offset}"
        raise ValueError(msg)
    full = t if previous is None else np.concatenate(([previous], t))
    back = np.diff(full) < 0
    if back.any():
        j = int(np.argmax(back))
        i = j + (0 if previous is not None else 1)
        msg = (
            f"t must not go backwards: sample {i + offset} has t={float(full[j + 1])!r} [s] "
            f"< previous t={float(full[j])!r} [s]"
        )
        raise ValueError(msg)


def _aggregate_run(
    t: FloatArray,
    theta: FloatArray,
    excitation: FloatArray | None,
    variance: FloatArray | None,
    channels: Sequence[Channel],
    settings: MonitorSettings,
    *,
    flush: bool = True,
) -> _Bins:
    """Bin one run (batch path); the last bin is dropped unless `flush`."""
    first, second = channel_sources(channels)
    amplitude = np.array([c.is_amplitude for c in channels], dtype=bool)
    a, b, e, var, valid, finite, bad = contributions(
        theta, excitation, variance, first, second, amplitude, settings.excitation_threshold
    )
    bins = bin_indices(t, settings.sample_period)
    parts = [t, np.ones_like(t), a, b, e, valid.astype(np.float64), finite.astype(np.float64)]
    if variance is not None:
        parts.append(var)
    labels, sums = binned_sums(bins, parts)
    sum_t, n_raw, sum_a, sum_b, sum_e, count, count_finite = sums[:7]
    sum_v = sums[7] if variance is not None else None
    value, ok, exc, var_bin = close_bin(sum_a, sum_b, sum_e, sum_v, count, count_finite,
                                        amplitude)
    tb = sum_t / n_raw
    if not flush and settings.sample_period is not None and labels.size:
        labels, tb, value, ok, exc = labels[:-1], tb[:-1], value[:-1], ok[:-1], exc[:-1]
        var_bin = None if var_bin is None else var_bin[:-1]
    nonfinite = bad.sum(axis=0)
    rows_bad = np.nonzero(bad.any(axis=1))[0]
    return _Bins(
        labels=labels,
        t=tb,
        value=value,
        valid=ok,
        excitation=exc,
        variance=var_bin,
        nonfinite=nonfinite,
        first_bad_t=float(t[rows_bad[0]]) if rows_bad.size else None,
    )


def restart_flags(
    labels: FloatArray, t: FloatArray, valid: FloatArray, period: float, factor: float
) -> FloatArray:
    """Predictor restarts, shape (n_bins, n_ch): first valid bin of a channel, a skipped
    bin label, or a time gap > factor * period since the channel's previous valid bin."""
    out = np.zeros(valid.shape, dtype=bool)
    for c in range(valid.shape[1]):
        idx = np.nonzero(valid[:, c])[0]
        if idx.size == 0:
            continue
        flags = np.ones(idx.size, dtype=bool)
        flags[1:] = (labels[idx[1:]] != labels[idx[:-1]] + 1) | (
            t[idx[1:]] - t[idx[:-1]] > factor * period
        )
        out[idx, c] = flags
    return out


def _nominal_period(runs: Sequence[_Bins]) -> float:
    diffs = np.concatenate([np.diff(r.t) for r in runs]) if runs else np.zeros(0)
    diffs = diffs[diffs > 0]
    if diffs.size == 0:
        msg = "baseline must hold at least two monitored samples in one run to give a sample period"
        raise ValueError(msg)
    return float(np.median(diffs))


def _fit_from_bins(
    channels: Sequence[Channel], runs: Sequence[_Bins], settings: MonitorSettings
) -> Baseline:
    """Calibrate every channel from binned baseline runs."""
    period = _nominal_period(runs)
    fitted: list[tuple] = []
    uncalibrated: dict[str, str] = {}
    needed: dict[str, float] = {}
    for c, ch in enumerate(channels):
        segs: list[FloatArray] = []
        wsegs: list[FloatArray] = []
        exc: list[FloatArray] = []
        times: list[FloatArray] = []
        variances: list[FloatArray] = []
        descs: list[FloatArray] = []
        src = motion_sources(channels, c)
        has_var = all(r.variance is not None for r in runs)
        for r in runs:
            starts = restart_flags(r.labels, r.t, r.valid, period, settings.max_gap_factor)[:, c]
            idx = np.nonzero(r.valid[:, c])[0]
            if idx.size == 0:
                continue
            cuts = np.nonzero(starts[idx])[0]
            for lo, hi in zip(cuts, list(cuts[1:]) + [idx.size], strict=True):
                sel = idx[lo:hi]
                segs.append(r.value[sel, c])
                descs.append(r.excitation[np.ix_(sel, src)])
                if has_var:
                    variances.append(r.variance[sel, c])
            exc.append(r.excitation[idx, c])  # mean over finite samples of valid bins
            times.append(r.t[idx])
        n = int(sum(s.size for s in segs))
        if n < MIN_SAMPLES:
            needed[ch.key] = (MIN_SAMPLES - n) * period
        if n == 0:
            uncalibrated[ch.key] = "no sufficiently excited baseline sample"
            continue
        var_ref = None
        if has_var:
            allv = np.concatenate(variances)
            var_ref = float(np.mean(allv)) if np.all(allv > 0) else None
        if var_ref is not None:
            wsegs = [vv / var_ref for vv in variances]
        wts = wsegs if var_ref is not None else None
        try:
            ref = fit_reference(segs, weights=wts, max_order=settings.max_order)
        except ValueError as exc_:
            uncalibrated[ch.key] = str(exc_)
            continue
        needed.pop(ch.key, None)
        motion = None
        if settings.motion_correction:
            motion, fixed_ref = fit_motion_correction(
                segs, descs, [channels[j].key for j in src], weights=wts,
                max_order=settings.max_order)
            if motion is not None:
                cols = [[channels[j].key for j in src].index(k) for k in motion.sources]
                segs = [s - motion.offset(d[:, cols]) for s, d in zip(segs, descs, strict=True)]
                ref = fixed_ref
        noise = estimate_trend_noise(segs, period)
        tt = np.concatenate(times)
        fitted.append((ch, ref, noise, var_ref, n, float(tt.min()), float(tt.max()),
                       float(np.mean(np.concatenate(exc))), motion))
    out: list[ChannelBaseline] = []
    for ch, ref, noise, var_ref, n, t0, t1, e, motion in fitted:
        design = design_cusum(
            ref,
            min_change=settings.min_change_for(ch, ref.mean),
            sample_period=period,
            false_alarm_hours=settings.false_alarm_hours,
            n_channels=len(fitted),
            confidence=settings.baseline_confidence,
            name=ch.key,
        )
        out.append(ChannelBaseline(key=ch.key, reference=ref, trend_noise=noise, design=design,
                                   variance_ref=var_ref, n_samples=n, t_start=t0, t_end=t1,
                                   mean_excitation=e, motion=motion))
    return Baseline(channels=tuple(out), sample_period=period, uncalibrated=uncalibrated,
                    needed=needed)


def motion_sources(channels: Sequence[Channel], c: int) -> list[int]:
    """Indices of the channels whose excitations describe channel c's motion: the
    channels of its axis, in channel order (:mod:`monitor.motion`)."""
    return [j for j, ch in enumerate(channels) if ch.axis == channels[c].axis]


def motion_terms(baseline: Baseline, channels: Sequence[Channel],
                 excitation: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Per bin and channel, shapes excitation.shape ((n_bins, n_channels)): the motion
    offset to subtract and whether the bin's motion is one the channel's baseline held
    (:class:`MotionCorrection`; 0 and True where a channel has no correction)."""
    offsets = np.zeros(excitation.shape)
    covered = np.ones(excitation.shape, dtype=bool)
    keys = [ch.key for ch in channels]
    for c, ch in enumerate(channels):
        motion = baseline.channel(ch.key).motion if ch.key in baseline.keys else None
        if motion is None:
            continue
        d = excitation[:, [keys.index(k) for k in motion.sources]]
        offsets[:, c] = motion.offset(d)
        covered[:, c] = motion.covers(d)
    return offsets, covered


def warmup_needed(t: FloatArray, valid: FloatArray, settings: MonitorSettings
                  ) -> tuple[FloatArray, float]:
    """Seconds of excited recording an automatic baseline still needs, per channel.

    While the first ``settings.baseline_duration`` seconds are collected (bins at
    times `t`, shape (n_bins,), validity `valid` (n_bins, n_channels)), a channel
    needs the rest of the duration and, of excited samples, the missing ones of
    :data:`monitor.reference.MIN_SAMPLES` times the sample period (the settings' bin
    width, else the median spacing so far): max of the two [s]. Returns the needs
    (n_channels,) and the elapsed baseline time [s].

    Examples
    --------
    >>> import numpy as np
    >>> s = MonitorSettings(sample_period=0.5, baseline_duration=20.0)
    >>> t = np.arange(0.0, 6.0, 0.5)                      # 12 bins, 5.5 s
    >>> valid = np.ones((12, 1), dtype=bool)
    >>> need, elapsed = warmup_needed(t, valid, s)
    >>> float(need[0]), float(elapsed)
    (14.5, 5.5)
    """
    n_ch = valid.shape[1] if valid.ndim == 2 else 0
    elapsed = float(t[-1] - t[0]) if t.size else 0.0
    left = max(0.0, settings.baseline_duration - elapsed)
    period = settings.sample_period
    if period is None and t.size >= 2:
        d = np.diff(t)
        d = d[d > 0]
        period = float(np.median(d)) if d.size else None
    counts = valid.sum(axis=0) if t.size else np.zeros(n_ch)
    short = np.maximum(0, MIN_SAMPLES - counts)
    if period is None:
        return np.full(n_ch, left), elapsed
    return np.maximum(left, short * period), elapsed


def _is_multi(t: object) -> bool:
    """A list or tuple of 1-D arrays is several runs; an array or a flat list is one."""
    return isinstance(t, list | tuple) and len(t) > 0 and np.ndim(t[0]) >= 1


def check_inputs(
    t: object, theta: object, excitation: object, variance: object, n_params: int,
    *, name: str = "",
) -> tuple[FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
    """Arrays of a run: t (n,), theta (n, n_params), excitation and variance like theta."""
    sfx = f" of {name}" if name else ""
    t = v.as_array(t, f"t{sfx}", ndim=1, finite=False)
    theta = v.as_array(theta, f"theta{sfx}", ndim=2, finite=False)
    if theta.shape != (t.size, n_params):
        msg = f"theta{sfx} must have shape ({t.size}, {n_params}), got {theta.shape}"
        raise ValueError(msg)
    out = []
    for label, arr in (("excitation", excitation), ("variance", variance)):
        if arr is None:
            out.append(None)
            continue
        arr = v.as_array(arr, f"{label}{sfx}", ndim=2, finite=False)
        if arr.shape != theta.shape:
            msg = f"{label}{sfx} must have shape {theta.shape}, got {arr.shape}"
            raise ValueError(msg)
        out.append(arr)
    return t, theta, out[0], out[1]


def warn_nonfinite(channels: Sequence[Channel], counts: FloatArray, t_first: float | None,
                   *, stacklevel: int = 3) -> None:
    """RuntimeWarning naming the channels whose non-finite samples were skipped."""
    if t_first is None or not np.any(counts):
        return
    which = ", ".join(f"{c.key}: {int(n)}" for c, n in zip(channels, counts, strict=True) if n)
    msg = f"skipped non-finite estimates (samples per channel: {which}; first at t={t_first!r} [s])"
    warnings.warn(msg, RuntimeWarning, stacklevel=stacklevel)


def fit_baseline(
    t: FloatArray | Sequence[FloatArray],
    theta: FloatArray | Sequence[FloatArray],
    labels: Sequence[str],
    *,
    excitation: FloatArray | Sequence[FloatArray] | None = None,
    variance: FloatArray | Sequence[FloatArray] | None = None,
    settings: MonitorSettings | None = None,
    axes: Sequence[str] | None = None,
) -> Baseline:
    """Calibrate a monitor from healthy reference runs.

    Parameters
    ----------
    t : ndarray (n_samples,) or a list of them (one per run)
        Timestamps [s], non-decreasing within a run.
    theta : ndarray (n_samples, n_params) or a list of them
        Estimates, columns in the order of `labels`.
    labels : sequence of str
        Parameter labels (``coulomb_x``, ``periodic_sin_y``, ...).
    excitation, variance : like `theta`, optional
        Excitation in [0, 1] and variance [parameter unit^2] of each estimate.
    settings : MonitorSettings, optional
    axes : sequence of str, optional
        Axis names, to disambiguate labels.

    Returns
    -------
    Baseline

    Raises
    ------
    ValueError
        Bad shapes, backward timestamps, no monitored label, or fewer than two
        monitored samples.

    Examples
    --------
    See :class:`Baseline`.
    """
    settings = MonitorSettings() if settings is None else settings
    channels = monitored_channels(labels, settings.parameters, axes=axes)
    if not channels:
        msg = f"labels contain no monitored parameter {settings.parameters}, got {list(labels)}"
        raise ValueError(msg)
    multi = _is_multi(t)
    ts = list(t) if multi else [t]
    thetas = list(theta) if multi else [theta]
    excs = [None] * len(ts) if excitation is None else (list(excitation) if multi else [excitation])
    varis = [None] * len(ts) if variance is None else (list(variance) if multi else [variance])
    if not len(ts) == len(thetas) == len(excs) == len(varis):
        msg = "t, theta, excitation and variance must hold the same number of runs"
        raise ValueError(msg)
    runs = []
    for k, (tk, th, ex, va) in enumerate(zip(ts, thetas, excs, varis, strict=True)):
        tk, th, ex, va = check_inputs(tk, th, ex, va, len(labels),
                                      name=f"run {k}" if len(ts) > 1 else "")
        check_times(tk)
        if tk.size == 0:
            continue
        bins = _aggregate_run(tk, th, ex, va, channels, settings)
        warn_nonfinite(channels, bins.nonfinite, bins.first_bad_t)
        runs.append(bins)
    return _fit_from_bins(channels, runs, settings)

