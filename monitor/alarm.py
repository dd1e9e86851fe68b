"""Alarms: what changed, where, how much, since when, why; and their lifecycle.

An alarm is one physical event on one axis (:mod:`monitor._book`): the parameter that
moved (``parameter``: of the parameters of the axis that changed during the event, the
one with the largest standardized change |magnitude| / sigma_lr) and, in
``side_effects``, the other parameters of the same axis whose estimates moved with it
(for example the estimator's transient on viscous after a Coulomb step). Its lifecycle:

* ``open``: raised by a CUSUM detection whose change, with its interval, reaches the
  monitor's smallest change;
* ``acknowledged``: a user has seen it (:meth:`monitor.Monitor.acknowledge`); it is
  still updated;
* ``cleared``: every parameter of the event is back within bounds (a CUSUM for the
  return to the baseline crossed and the level since is back; see
  :mod:`monitor.monitor`). A later detection of the same fault opens a new alarm.

While an alarm is open or acknowledged, a repeated detection of the same fault
updates it (``n_detections``, ``last_detection`` and, while the evidence grows, the
classification and the values) instead of raising a new one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from enum import StrEnum
from types import MappingProxyType

from .classify import FaultKind
from .rul import RemainingLife


class AlarmStatus(StrEnum):
    """Lifecycle state of an alarm.

    Examples
    --------
    >>> [str(s) for s in AlarmStatus]
    ['open', 'acknowledged', 'cleared']
    """

    OPEN = "open"
    ACKNOWLEDGED = "acknowledged"
    CLEARED = "cleared"


_INTERVALS = ("onset_interval", "value_before_interval", "value_after_interval",
              "magnitude_interval", "slope_interval")
#: Keys of one entry of :attr:`Alarm.side_effects`.
SIDE_EFFECT_KEYS = ("parameter", "kind", "direction", "magnitude", "detected_at")


@dataclass(frozen=True, slots=True, kw_only=True)
class Alarm:
    """A detected change of one monitored parameter.

    Times are in the time base of the estimates [s]; values in parameter units
    (slopes per second); intervals are (low, high) at the monitor's confidence.

    Attributes
    ----------
    id : str
        ``<axis>-<n>``, n counting the monitor's alarms from 1; it stays the same for
        the alarm's life (also when a later detection names another parameter).
    axis, parameter : str
        Where (``parameter`` is ``periodic`` for the periodic amplitude): the
        parameter of the event with the largest standardized change.
    direction : str
        ``"up"`` or ``"down"``.
    kind : FaultKind
        BREAK or WEAR (:mod:`monitor.classify`), or CHANGE while the two are not
        told apart at the confidence level (``distinguishable`` False).
    status : AlarmStatus
    onset, onset_interval : float, (float, float)
        Change time of the chosen model and its likelihood interval.
    onset_dated : bool
        False where the change happened inside a stretch of estimates set aside (a
        motion the baseline never held) that do not tell where in it: the onset is
        then only known to lie in ``onset_interval``, the whole stretch
        (:func:`monitor.classify.date_step_in_gap`).
    onset_cusum : float
        CUSUM change-point estimate (after the statistic's last zero).
    detected_at, last_detection : float
        First and latest detection time of the event (any of its parameters).
    n_detections : int
        Detections of the event (all its parameters).
    value_before, value_before_interval : float, (float, float)
    value_after, value_after_interval : float, (float, float)
        After the step, or the ramp's value at the last assessment.
    magnitude, magnitude_interval : float, (float, float) or None
        value_after - value_before, with half-width sqrt(h_before^2 + h_after^2) from
        the two values' half-widths; in the alarm's direction it reaches the monitor's
        smallest change: direction * magnitude + half-width >= min_change.
    relative_change : float or None
        (value_after - baseline) / abs(baseline); None for a zero baseline.
    slope, slope_interval : float or None
        Ramp slope [unit/s] for wear; None for a break.
    baseline : float
        Reference mean.
    excitation : float
        Mean excitation of the samples after the onset.
    part, causes : str, tuple of str
        Determination (:mod:`monitor.determination`).
    asymmetric : bool
        Only this direction of travel changed (``_pos`` / ``_neg`` models).
    remaining_life : RemainingLife or None
        For wear.
    log_likelihood_ratio : float
        log(L_step / L_ramp) of the assessment.
    distinguishable : bool
        Step and ramp told apart at the confidence level.
    assessed : bool
        False if the window was too short to fit (kind then ``change`` until a
        repeat detection assesses it).
    trend_level, trend_slope, trend_slope_std : float
        Kalman trend at the latest detection.
    settings : mapping
        Detector settings (CUSUM design, excitation threshold, ...).
    side_effects : tuple of dict
        The other parameters of the axis that moved during the event, in order of
        detection: ``{"parameter", "kind", "direction", "magnitude", "detected_at"}``.
    acknowledged_at, cleared_at : float or None

    Examples
    --------
    >>> from monitor.alarm import _example_alarm
    >>> a = _example_alarm()
    >>> d = a.to_dict()
    >>> d["axis"], d["parameter"], d["kind"], d["onset"], d["part"]
    ('x', 'coulomb', 'break', 8.0, 'bearing')
    >>> Alarm.from_dict(d) == a
    True
    >>> d["side_effects"][0]["parameter"], d["magnitude_interval"]
    ('viscous', [0.86, 1.14])
    """

    id: str
    axis: str
    parameter: str
    direction: str
    kind: FaultKind
    status: AlarmStatus
    onset: float
    onset_interval: tuple[float, float]
    onset_dated: bool = True
    onset_cusum: float
    detected_at: float
    last_detection: float
    n_detections: int
    value_before: float
    value_before_interval: tuple[float, float]
    value_after: float
    value_after_interval: tuple[float, float]
    magnitude: float
    magnitude_interval: tuple[float, float] | None = None
    relative_change: float | None
    slope: float | None
    slope_interval: tuple[float, float] | None
    baseline: float
    excitation: float
    part: str
    causes: tuple[str, ...]
    asymmetric: bool
    remaining_life: RemainingLife | None
    log_likelihood_ratio: float
    distinguishable: bool
    assessed: bool
    trend_level: float
    trend_slope: float
    trend_slope_std: float
    settings: Mapping[str, object]
    side_effects: tuple[Mapping[str, object], ...] = ()
    acknowledged_at: float | None = None
    cleared_at: float | None = None

    def __post_init__(self) -> None:
        if self.direction not in ("up", "down"):
            msg = f"direction must be 'up' or 'down', got {self.direction!r}"
            raise ValueError(msg)
        object.__setattr__(self, "kind", FaultKind(self.kind))
        object.__setattr__(self, "status", AlarmStatus(self.status))
        object.__setattr__(self, "settings", MappingProxyType(dict(self.settings)))
        effects = []
        for i, e in enumerate(self.side_effects):
            missing = [k for k in SIDE_EFFECT_KEYS if k not in e]
            if missing:
                msg = f"side_effects[{i}] must have keys {list(SIDE_EFFECT_KEYS)}, lacks {missing}"
                raise ValueError(msg)
            effects.append(MappingProxyType({
                "parameter": str(e["parameter"]), "kind": str(FaultKind(e["kind"])),
                "direction": str(e["direction"]), "magnitude": _float(e["magnitude"]),
                "detected_at": _float(e["detected_at"])}))
        object.__setattr__(self, "side_effects", tuple(effects))

    @property
    def key(self) -> tuple[str, str, str]:
        """(axis, parameter, direction): the identity of the fault."""
        return (self.axis, self.parameter, self.direction)

    @property
    def active(self) -> bool:
        """Open or acknowledged (not cleared)."""
        return self.status is not AlarmStatus.CLEARED

    def __reduce__(self) -> tuple[object, tuple[object, ...]]:
        # Pickle through the JSON form: the read-only mappings (MappingProxyType) held by
        # this class cannot be pickled, and worker processes need to receive it.
        return (type(self).from_dict, (self.to_dict(),))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict: keys axis, parameter, kind, onset, magnitude, part, ... .

        Non-finite floats become None; :meth:`from_dict` restores the alarm exactly.
        """
        out: dict[str, object] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("kind", "status"):
                value = str(value)
            elif f.name in _INTERVALS:
                value = None if value is None else [_json_float(x) for x in value]
            elif f.name == "causes":
                value = list(value)
            elif f.name == "remaining_life":
                value = None if value is None else value.to_dict()
            elif f.name == "settings":
                value = dict(value)
            elif f.name == "side_effects":
                value = [{k: _json_float(x) if isinstance(x, float) else x
                          for k, x in e.items()} for e in value]
            elif isinstance(value, float):
                value = _json_float(value)
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> Alarm:
        """Inverse of :meth:`to_dict` (a dict of an older torquewatch, without
        ``side_effects`` and ``magnitude_interval``, reads with none of either, and
        without ``onset_dated`` as dated)."""
        kwargs: dict[str, object] = {}
        for f in fields(cls):
            value = d[f.name] if f.name in d else None
            if f.name == "side_effects":
                value = () if value is None else tuple(value)
            if f.name == "onset_dated":
                value = True if value is None else bool(value)

            if f.name in _INTERVALS:
                value = None if value is None else tuple(
                    math.nan if x is None else float(x) for x in value)
            elif f.name == "causes":
                value = tuple(value)
            elif f.name == "remaining_life":
                value = None if value is None else RemainingLife.from_dict(value)
            kwargs[f.name] = value
        return cls(**kwargs)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Alarm):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]


def _float(x: object) -> float:
    return math.nan if x is None else float(x)


def _json_float(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def _example_alarm() -> Alarm:
    """A small hand-made alarm for doctests."""
    return Alarm(
        id="x-1", axis="x", parameter="coulomb", direction="up",
        kind=FaultKind.BREAK, status=AlarmStatus.OPEN, onset=8.0,
        onset_interval=(7.9, 8.1), onset_cusum=8.2, detected_at=9.0, last_detection=9.0,
        n_detections=1, value_before=5.0, value_before_interval=(4.9, 5.1),
        value_after=6.0, value_after_interval=(5.9, 6.1), magnitude=1.0,
        magnitude_interval=(0.86, 1.14), relative_change=0.2, slope=None, slope_interval=None,
        baseline=5.0,
        excitation=0.8, part="bearing", causes=("damaged bearing",), asymmetric=False,
        remaining_life=None, log_likelihood_ratio=12.0, distinguishable=True,
        assessed=True, trend_level=5.9, trend_slope=0.1, trend_slope_std=0.05,
        settings={"drift": 0.5},
        side_effects=({"parameter": "viscous", "kind": "wear", "direction": "down",
                       "magnitude": -0.4, "detected_at": 9.0},),
    )
