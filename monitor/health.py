"""Health summary per axis, for the REST service and ``analyze --json``.

Axis ``status``, by priority:

* ``break`` / ``wear``: an active alarm of that kind on the axis (break wins);
* ``change``: an active alarm whose kind is not yet told apart (step and ramp fit
  its window equally well at the confidence level, or the window was too short to
  fit): something changed, break or wear is not yet known;
* ``not_enough_baseline``: a monitored parameter of the axis is not calibrated (the
  automatic baseline is still being collected, or it held too few excited samples);
  ``baseline_needed`` says how many seconds of excited recording it still needs and
  ``reason`` why, in plain words;
* ``not_excited``: a monitored parameter has not been excited for longer than
  ``stale_after`` since its latest trusted estimate; ``not_excited`` lists the
  unexcited parameters with the time their stretch began;
* else ``healthy``.

Health reflects the latest *trusted* estimate (excited and calibrated): ``t_trusted``
is the oldest of the parameters' latest trusted times, ``stale`` is True when that is
more than ``stale_after`` seconds before the monitor's latest sample ``t``. A shorter
unexcited stretch (a stop, the end of a file) keeps the last trusted status; the
axis dict lists the unexcited parameters meanwhile. ``model_mismatch`` and
``not_modelled`` are set by the analysis and the service, never by the monitor.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import StrEnum

from .alarm import Alarm
from .classify import FaultKind


class HealthStatus(StrEnum):
    """Summary status of an axis (and of one parameter).

    Examples
    --------
    >>> str(HealthStatus.NOT_ENOUGH_BASELINE), str(HealthStatus.NOT_EXCITED)
    ('not_enough_baseline', 'not_excited')
    """

    HEALTHY = "healthy"
    BREAK = "break"
    WEAR = "wear"
    CHANGE = "change"
    NOT_ENOUGH_BASELINE = "not_enough_baseline"
    NOT_EXCITED = "not_excited"
    MODEL_MISMATCH = "model_mismatch"
    NOT_MODELLED = "not_modelled"


#: The statuses that an active alarm sets, in order of priority.
FAULT_STATUSES: tuple[str, ...] = (HealthStatus.BREAK.value, HealthStatus.WEAR.value,
                                   HealthStatus.CHANGE.value)


@dataclass(frozen=True, slots=True, kw_only=True)
class ParameterHealth:
    """Latest state of one monitored parameter of an axis.

    Attributes
    ----------
    parameter : str
    kind : FaultKind
        none, break / wear (an active alarm names this parameter), or
        insufficient_excitation (its latest sample is not excited, or no baseline).
    ready : bool
        Baseline known and detector running.
    value : float or None
        Latest monitored value [parameter unit].
    level, slope, slope_std : float or None
        Kalman trend [parameter unit, parameter unit / s].
    excitation : float or None
        Latest excitation in [0, 1].
    baseline : float or None
        Reference mean.
    alarm_id : str or None
        The latest active alarm this parameter is part of (named or side effect).
    t_trusted : float or None
        Time of its latest trusted (excited, calibrated) sample [s].
    not_excited_since : float or None
        Start of the current unexcited stretch [s]; None if the latest is excited.
    stale_after : float or None
        Its staleness age [s] (:mod:`monitor.settings`); None before calibration.
    baseline_needed : float or None
        Seconds of excited recording its calibration still needs [s] (None: ready,
        or more data would not help; see `reason`).
    level_std : float or None
        Standard deviation of the trend's level [parameter unit].
    reason : str or None
        Why it is not calibrated.
    outside_range : bool
        Some estimates since `not_excited_since` were excited but not compared (the
        caller's ``compared`` input: outside the operating range the baseline saw, or
        at a phase of the motion's cycle it did not compare, api.cycle).
    unconfirmed : mapping or None
        {``t``, ``onset`` [s], ``change`` [parameter unit]: the last estimate minus
        the baseline mean}: at the end of a replayed history, a change its last
        estimate shows alone (the fit's change reaches no second estimate); nothing
        later confirms it, so it opened no alarm. None
        otherwise (always in a stream, whose next estimates decide).
    """

    parameter: str
    kind: FaultKind
    ready: bool
    value: float | None
    level: float | None
    slope: float | None
    slope_std: float | None
    excitation: float | None
    baseline: float | None
    alarm_id: str | None
    t_trusted: float | None = None
    not_excited_since: float | None = None
    stale_after: float | None = None
    baseline_needed: float | None = None
    reason: str | None = None
    #: std of the trend's level [parameter unit]
    level_std: float | None = None
    #: estimates excited but not compared since not_excited_since (outside the range)
    outside_range: bool = False
    #: {t, onset, change}: a change the last estimate of a finished history shows
    #: alone, which nothing later confirms (no alarm; replay_monitor only)
    unconfirmed: Mapping[str, float] | None = None

    def age(self, t: float | None) -> float | None:
        """Seconds since the latest trusted sample (or since the unexcited stretch
        began, if none) at time t; None if unknown."""
        ref = self.t_trusted if self.t_trusted is not None else self.not_excited_since
        return None if t is None or ref is None else t - ref

    def status(self, t: float | None) -> HealthStatus:
        """This parameter's status at time t (the axis rule, module docstring)."""
        if self.kind is FaultKind.BREAK:
            return HealthStatus.BREAK
        if self.kind is FaultKind.WEAR:
            return HealthStatus.WEAR
        if self.kind is FaultKind.CHANGE:
            return HealthStatus.CHANGE
        if not self.ready:
            return HealthStatus.NOT_ENOUGH_BASELINE
        if self.not_excited_since is not None and self._stale(t):
            return HealthStatus.NOT_EXCITED
        return HealthStatus.HEALTHY

    def _stale(self, t: float | None) -> bool:
        age = self.age(t)
        return bool(self.ready and age is not None and self.stale_after is not None
                    and age > self.stale_after)

    def to_dict(self, t: float | None = None) -> dict[str, object]:
        """JSON-ready dict (``status`` and ``stale`` at time t)."""
        return {
            "parameter": self.parameter,
            "status": str(self.status(t)),
            "kind": str(self.kind),
            "ready": self.ready,
            **{k: _clean(getattr(self, k)) for k in ("value", "level", "level_std", "slope",
                                                     "slope_std", "excitation", "baseline")},
            "alarm_id": self.alarm_id,
            "t_trusted": _clean(self.t_trusted),
            "stale": self._stale(t),
            "stale_after": _clean(self.stale_after),
            "not_excited_since": _clean(self.not_excited_since),
            "outside_range": self.outside_range,
            "baseline_needed": _clean(self.baseline_needed),
            "reason": self.reason,
            **({} if self.unconfirmed is None else {"unconfirmed": dict(self.unconfirmed)}),
        }


@dataclass(frozen=True, slots=True, kw_only=True)
class AxisHealth:
    """Status of one axis and of its monitored parameters (module docstring).

    Attributes
    ----------
    axis : str
    status : HealthStatus
    ready : bool
        Every parameter calibrated.
    parameters : tuple of ParameterHealth
    open_alarms : tuple of str
        Ids of the active alarms of the axis.
    t_trusted : float or None
        Oldest of the calibrated parameters' latest trusted times [s].
    stale : bool
        A calibrated parameter's latest trusted estimate is older than stale_after.
    stale_after : float or None
        Largest of the parameters' [s].
    not_excited : dict of str to float
        Unexcited parameters -> start of their stretch [s].
    baseline_needed : float or None
        Largest of the parameters' [s].
    reason : str or None
        Plain words for not_enough_baseline and not_excited.
    """

    axis: str
    status: HealthStatus
    ready: bool
    parameters: tuple[ParameterHealth, ...]
    open_alarms: tuple[str, ...]
    t_trusted: float | None = None
    stale: bool = False
    stale_after: float | None = None
    not_excited: dict[str, float] | None = None
    baseline_needed: float | None = None
    reason: str | None = None
    t: float | None = None

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict: status, ready, open_alarms, t_trusted, stale, stale_after,
        not_excited, baseline_needed, reason, parameters."""
        return {
            "status": str(self.status),
            "ready": self.ready,
            "open_alarms": list(self.open_alarms),
            "t_trusted": _clean(self.t_trusted),
            "stale": self.stale,
            "stale_after": _clean(self.stale_after),
            "not_excited": dict(self.not_excited or {}),
            "baseline_needed": _clean(self.baseline_needed),
            "reason": self.reason,
            "parameters": {p.parameter: p.to_dict(self.t) for p in self.parameters},
        }


@dataclass(frozen=True, slots=True, kw_only=True)
class Health:
    """Health of every monitored axis plus all alarms (active and cleared).

    Examples
    --------
    >>> from monitor.alarm import _example_alarm
    >>> a = _example_alarm()
    >>> p = ParameterHealth(parameter="coulomb", kind=FaultKind.BREAK, ready=True,
    ...                     value=6.0, level=5.9, slope=0.0, slope_std=0.01,
    ...                     excitation=0.9, baseline=5.0, alarm_id=a.id, t_trusted=10.0,
    ...                     stale_after=2.0)
    >>> h = Health(t=10.0, axes=(axis_health("x", (p,), (a,), t=10.0),), alarms=(a,))
    >>> d = h.to_dict()
    >>> d["health"]["x"]["status"], d["health"]["x"]["stale"], d["alarms"][0]["kind"]
    ('break', False, 'break')
    """

    t: float | None
    axes: tuple[AxisHealth, ...]
    alarms: tuple[Alarm, ...]

    def axis(self, name: str) -> AxisHealth:
        """The AxisHealth of axis `name`."""
        for a in self.axes:
            if a.axis == name:
                return a
        msg = f"axis must be one of {[a.axis for a in self.axes]}, got {name!r}"
        raise ValueError(msg)

    @property
    def status(self) -> dict[str, str]:
        """{axis: status}."""
        return {a.axis: str(a.status) for a in self.axes}

    def to_dict(self) -> dict[str, object]:
        """``{"t": ..., "health": {AXIS: {"status": ...}}, "alarms": [...]}``."""
        return {
            "t": _clean(self.t),
            "health": {a.axis: a.to_dict() for a in self.axes},
            "alarms": [a.to_dict() for a in self.alarms],
        }


def not_compared_reason(since: Mapping[str, float], outside: Iterable[str]) -> str:
    """Why parameters have no trusted estimate lately: "not excited: P since t = ..."
    and, for those whose estimates were excited but unlike the motion the baseline
    compared (outside its operating range, or at a phase of the cycle it did not
    compare), "not compared (excited, but ...): P since t = ...".

    >>> print(not_compared_reason({"coulomb": 12.0, "viscous": 14.5}, {"viscous"}))
    ... # doctest: +NORMALIZE_WHITESPACE
    not excited: coulomb since t = 12 s; not compared (excited, but unlike the motion
    the baseline compared: outside its operating range, or at a phase of the cycle it
    did not compare): viscous since t = 14.5 s
    """
    out = set(outside)
    parts = []
    for label, names in (("not excited", [k for k in since if k not in out]),
                         ("not compared (excited, but unlike the motion the baseline "
                          "compared: outside its operating range, or at a phase of the "
                          "cycle it did not compare)", [k for k in since if k in out])):
        if names:
            parts.append(f"{label}: " + ", ".join(f"{k} since t = {since[k]:.6g} s"
                                                  for k in names))
    return "; ".join(parts)


def axis_health(
    axis: str, parameters: tuple[ParameterHealth, ...], alarms: tuple[Alarm, ...],
    *, t: float | None = None,
) -> AxisHealth:
    """Summarize an axis at time t from its parameters and the alarms (module docstring).

    Examples
    --------
    >>> p = ParameterHealth(parameter="viscous", kind=FaultKind.INSUFFICIENT_EXCITATION,
    ...                     ready=True, value=None, level=None, slope=None, slope_std=None,
    ...                     excitation=0.01, baseline=15.0, alarm_id=None, t_trusted=50.0,
    ...                     not_excited_since=51.0, stale_after=4.0)
    >>> h = axis_health("y", (p,), (), t=53.0)         # unexcited for 3 s: kept
    >>> str(h.status), h.stale, h.not_excited
    ('healthy', False, {'viscous': 51.0})
    >>> h = axis_health("y", (p,), (), t=60.0)         # 10 s > 4 s
    >>> str(h.status), h.stale, h.t_trusted
    ('not_excited', True, 50.0)
    """
    active = [a for a in alarms if a.axis == axis and a.active]
    statuses = [p.status(t) for p in parameters]
    not_excited = {p.parameter: float(p.not_excited_since) for p in parameters
                   if p.ready and p.not_excited_since is not None}
    reason = None
    if any(a.kind is FaultKind.BREAK for a in active):
        status = HealthStatus.BREAK
    elif any(a.kind is FaultKind.WEAR for a in active):
        status = HealthStatus.WEAR
    elif active:
        status = HealthStatus.CHANGE
    elif HealthStatus.NOT_ENOUGH_BASELINE in statuses:
        status = HealthStatus.NOT_ENOUGH_BASELINE
    elif HealthStatus.NOT_EXCITED in statuses:
        status = HealthStatus.NOT_EXCITED
    else:
        status = HealthStatus.HEALTHY
    unready = [p for p in parameters if not p.ready]
    if unready:
        reason = "baseline not calibrated: " + "; ".join(
            f"{p.parameter}: {p.reason or 'being collected'}" for p in unready)
    elif status is HealthStatus.NOT_EXCITED:
        gone = [p for p, st in zip(parameters, statuses, strict=True)
                if st is HealthStatus.NOT_EXCITED]
        reason = not_compared_reason({p.parameter: p.not_excited_since for p in gone},
                                     {p.parameter for p in gone if p.outside_range})
    ready = [p for p in parameters if p.ready]
    trusted = [p.t_trusted for p in ready]
    after = [p.stale_after for p in ready if p.stale_after is not None]
    needed = [p.baseline_needed for p in unready if p.baseline_needed is not None]
    return AxisHealth(
        axis=axis,
        status=status,
        ready=not unready,
        parameters=parameters,
        open_alarms=tuple(a.id for a in active),
        t_trusted=min(trusted) if trusted and None not in trusted else None,
        stale=any(p._stale(t) for p in ready),
        stale_after=max(after) if after else None,
        not_excited=not_excited,
        baseline_needed=max(needed) if needed else None,
        reason=reason,
        t=t,
    )


def _clean(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)
