"""Monitor settings: what to watch, how finely, and what the user accepts.

Defaults and why:

* ``sample_period = 0.1`` [s]: dense online estimates (100 Hz or more) are averaged
  in 0.1 s bins. The adaptation law's correlation times are 0.2-2 s, so 10 Hz keeps
  every change resolvable while cutting the per-sample work tenfold. ``None``
  monitors every sample as it comes (one estimate per run or per window, source 2).
* ``excitation_threshold = 0.05``: the estimator's excitation measure is the
  inverse variance-inflation factor relative to typical motion; below 0.05 a
  parameter's information is 20 times below normal and its estimate drifts with the
  other parameters, so it is not used for detection.
* ``min_change = 0.1``: a 10 % change of a coefficient relative to its baseline is
  worth detecting (``min_change_abs`` overrides per parameter in parameter units;
  give one for the periodic amplitude when its healthy value is near zero).
* ``false_alarm_hours = 100``: one false alarm per 100 h of operation, for the
  whole monitor.
* ``baseline_duration = 60`` [s]: the first minute (in the estimates' time base)
  is the healthy baseline when none is given. Longer is better: the design's
  baseline-uncertainty margin shrinks with the baseline's length in correlation times.
* ``baseline_confidence = 0.9``: the stated false-alarm rate holds with 90 %
  probability over the baseline draw (:mod:`monitor.cusum`).
* ``max_order = 5``: AR prewhitening order, chosen by BIC up to 5.
* ``confidence = 0.95``: level of the alarm intervals and of the step/ramp test.
* ``window_samples = 600``: the classification window (60 s at 10 Hz).
* ``relative_limit = 0.5``: without an absolute limit, remaining life is counted to
  a 50 % change from the baseline (at least twice the smallest change).
* ``max_gap_factor = 2.5``: a gap of more than 2.5 sample periods, or a skipped bin,
  restarts the prewhitening predictor.
* ``stale_after = None`` [s]: derived per channel from its calibration, as the longer
  of the estimates' correlation time (:func:`monitor._book.correlation_time`: a
  shorter unexcited stretch loses less than one independent estimate) and the
  detection delay of the smallest change (the designed CUSUM's average run length at
  a shift of min_change times the sample period: a fault starting during a shorter
  stretch could not have been detected yet anyway). Health keeps the last trusted
  status through an unexcited stretch up to this long (:mod:`monitor.health`).
* ``motion_correction = True``: where a channel's baseline values follow the motion
  its windows hold, the monitor compares like with like (:mod:`monitor.motion`);
  the baseline keeps a correction only where it at least halves the variance that
  sets the smallest resolvable change.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType

from . import _validate as v
from .channels import DEFAULT_PARAMETERS, MONITORABLE, Channel


@dataclass(frozen=True, slots=True, kw_only=True)
class MonitorSettings:
    """Tuning of a :class:`monitor.Monitor` (see the module docstring for defaults).

    Parameters
    ----------
    parameters : tuple of str
        Watched parameters, subset of ``coulomb, viscous, periodic, sqrt, inertia``.
    sample_period : float or None
        Bin width [s] for averaging dense estimates; None: no binning.
    excitation_threshold : float
        In [0, 1); samples less excited are not used for detection.
    min_change : float
        Smallest change worth detecting, relative to the baseline mean, > 0.
    min_change_abs : mapping of str to float
        Absolute smallest change [parameter unit] by channel key (``coulomb_x``),
        parameter (``coulomb_pos``) or base name (``coulomb``), first match wins.
    false_alarm_hours : float
        One false alarm per this many hours of operation (whole monitor), > 0.
    baseline_duration : float
        Length [s] of the automatic baseline at the start of the stream.
    baseline_confidence : float or None
        In (0, 1): guarantee level of the false-alarm design; None: plug-in design.
    max_order : int
        Largest AR prewhitening order (0..20).
    confidence : float
        In (0, 1): level of intervals and of the step/ramp distinction.
    window_samples : int
        Monitored samples kept for classification, >= 20.
    limits : mapping of str to float
        Absolute limits [parameter unit] for remaining life, keyed like
        `min_change_abs`.
    relative_limit : float
        Default limit as a fraction of the baseline mean, > 0.
    max_gap_factor : float
        Predictor restart when samples are more than this many periods apart, >= 1.
    stale_after : float or None
        Age [s] after which the latest trusted estimate is stale (health: the
        unexcited parameters turn the status into ``not_excited``); None: derived
        from the calibration (module docstring).
    motion_correction : bool
        Let the baseline fit a motion correction per channel (:mod:`monitor.motion`).

    Examples
    --------
    >>> s = MonitorSettings(min_change_abs={"periodic": 0.2})
    >>> s.sample_period, dict(s.min_change_abs)
    (0.1, {'periodic': 0.2})
    >>> MonitorSettings.from_dict(s.to_dict()) == s
    True
    """

    parameters: tuple[str, ...] = DEFAULT_PARAMETERS
    sample_period: float | None = 0.1
    excitation_threshold: float = 0.05
    min_change: float = 0.1
    min_change_abs: Mapping[str, float] = field(default_factory=dict)
    false_alarm_hours: float = 100.0
    baseline_duration: float = 60.0
    baseline_confidence: float | None = 0.9
    max_order: int = 5
    confidence: float = 0.95
    window_samples: int = 600
    limits: Mapping[str, float] = field(default_factory=dict)
    relative_limit: float = 0.5
    max_gap_factor: float = 2.5
    stale_after: float | None = None
    motion_correction: bool = True

    def __post_init__(self) -> None:
        params = tuple(self.parameters)
        if not params or any(p not in MONITORABLE for p in params):
            msg = f"parameters must be a non-empty subset of {MONITORABLE}, got {params!r}"
            raise ValueError(msg)
        object.__setattr__(self, "parameters", params)
        if self.sample_period is not None:
            v.positive(self.sample_period, "sample_period", "[s]")
        thr = v.as_float(self.excitation_threshold, "excitation_threshold")
        if not 0.0 <= thr < 1.0:
            msg = f"excitation_threshold must be in [0, 1), got {thr!r}"
            raise ValueError(msg)
        v.positive(self.min_change, "min_change", "[relative to baseline]")
        v.positive(self.false_alarm_hours, "false_alarm_hours", "[h]")
        v.positive(self.baseline_duration, "baseline_duration", "[s]")
        if self.baseline_confidence is not None:
            v.open_unit(self.baseline_confidence, "baseline_confidence")
        v.integer(self.max_order, "max_order", minimum=0, maximum=20)
        v.open_unit(self.confidence, "confidence")
        v.integer(self.window_samples, "window_samples", minimum=20)
        v.positive(self.relative_limit, "relative_limit", "[relative to baseline]")
        gap = v.as_float(self.max_gap_factor, "max_gap_factor")
        if gap < 1.0:
            msg = f"max_gap_factor must be >= 1 [sample periods], got {gap!r}"
            raise ValueError(msg)
        if self.stale_after is not None:
            v.positive(self.stale_after, "stale_after", "[s]")
        if not isinstance(self.motion_correction, bool):
            msg = f"motion_correction must be true or false, got {self.motion_correction!r}"
            raise TypeError(msg)
        for name in ("min_change_abs", "limits"):
            mapping = getattr(self, name)
            if not isinstance(mapping, Mapping):
                msg = f"{name} must be a mapping of str to float, got {type(mapping).__name__}"
                raise TypeError(msg)
            clean = {str(k): v.as_float(x, f"{name}[{k!r}]") for k, x in mapping.items()}
            if name == "min_change_abs":
                for k, x in clean.items():
                    v.positive(x, f"min_change_abs[{k!r}]", "[parameter unit]")
            object.__setattr__(self, name, MappingProxyType(clean))

    def lookup(self, name: str, channel: Channel) -> float | None:
        """Entry of `min_change_abs` or `limits` for a channel (key, parameter, base)."""
        mapping = getattr(self, name)
        for k in (channel.key, channel.parameter, channel.base):
            if k in mapping:
                return float(mapping[k])
        return None

    def min_change_for(self, channel: Channel, baseline_mean: float) -> float:
        """Absolute smallest change [parameter unit] for a channel.

        Examples
        --------
        >>> from monitor.channels import Channel
        >>> c = Channel(axis="x", parameter="coulomb", sources=(1,))
        >>> MonitorSettings().min_change_for(c, 5.0)
        0.5
        """
        given = self.lookup("min_change_abs", channel)
        if given is not None:
            return given
        value = self.min_change * abs(baseline_mean)
        # a zero baseline has no relative scale: leave it to the resolution limit
        return value if value > 0 else math.ulp(1.0)

    def limit_for(self, channel: Channel, baseline_mean: float, direction: int,
                  min_change_used: float) -> float:
        """Remaining-life limit [parameter unit] in the direction (+1 / -1) of a change.

        Examples
        --------
        >>> from monitor.channels import Channel
        >>> c = Channel(axis="x", parameter="coulomb", sources=(1,))
        >>> MonitorSettings().limit_for(c, 5.0, 1, 0.5)
        7.5
        """
        given = self.lookup("limits", channel)
        if given is not None:
            return given
        return baseline_mean + direction * max(self.relative_limit * abs(baseline_mean),
                                               2.0 * min_change_used)

    def __reduce__(self) -> tuple[object, tuple[object, ...]]:
        # Pickle through the JSON form: the read-only mappings (MappingProxyType) held by
        # this class cannot be pickled, and worker processes need to receive it.
        return (type(self).from_dict, (self.to_dict(),))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        out: dict[str, object] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Mapping):
                value = dict(value)
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> MonitorSettings:
        """Inverse of :meth:`to_dict`; unknown keys are refused."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            msg = f"unknown monitor settings {unknown}; known: {sorted(names)}"
            raise ValueError(msg)
        kwargs = dict(d)
        if "parameters" in kwargs:
            kwargs["parameters"] = tuple(kwargs["parameters"])  # type: ignore[arg-type]
        return cls(**kwargs)  # type: ignore[arg-type]
