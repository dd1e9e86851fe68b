"""Health summary per axis, for the REST service and ``analyze --json``.

Axis status, by priority: ``break`` if an active alarm of the axis is a break,
``wear`` if one is wear, ``insufficient_excitation`` if a monitored parameter of the
axis could not be tested on its latest sample (or has no baseline), else
``healthy``. ``ready`` is False while a parameter's baseline is still being
collected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from .alarm import Alarm
from .classify import FaultKind


class HealthStatus(StrEnum):
    """Summary status of an axis.

    Examples
    --------
    >>> str(HealthStatus.INSUFFICIENT_EXCITATION)
    'insufficient_excitation'
    """

    HEALTHY = "healthy"
    BREAK = "break"
    WEAR = "wear"
    INSUFFICIENT_EXCITATION = "insufficient_excitation"


@dataclass(frozen=True, slots=True, kw_only=True)
class ParameterHealth:
    """Latest state of one monitored parameter of an axis.

    Attributes
    ----------
    parameter : str
    kind : FaultKind
        none, break / wear (an active alarm), or insufficient_excitation.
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
        The active alarm of this parameter, if any (the latest).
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

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {
            "parameter": self.parameter,
            "kind": str(self.kind),
            "ready": self.ready,
            **{k: _clean(getattr(self, k)) for k in ("value", "level", "slope", "slope_std",
                                                     "excitation", "baseline")},
            "alarm_id": self.alarm_id,
        }


@dataclass(frozen=True, slots=True, kw_only=True)
class AxisHealth:
    """Status of one axis and of its monitored parameters."""

    axis: str
    status: HealthStatus
    ready: bool
    parameters: tuple[ParameterHealth, ...]
    open_alarms: tuple[str, ...]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict with key ``status``."""
        return {
            "status": str(self.status),
            "ready": self.ready,
            "open_alarms": list(self.open_alarms),
            "parameters": {p.parameter: p.to_dict() for p in self.parameters},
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
    ...                     excitation=0.9, baseline=5.0, alarm_id=a.id)
    >>> h = Health(t=10.0, axes=(axis_health("x", (p,), (a,)),), alarms=(a,))
    >>> d = h.to_dict()
    >>> d["health"]["x"]["status"], d["alarms"][0]["kind"]
    ('break', 'break')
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


def axis_health(
    axis: str, parameters: tuple[ParameterHealth, ...], alarms: tuple[Alarm, ...]
) -> AxisHealth:
    """Summarize an axis from its parameters and the alarms (module docstring rule).

    Examples
    --------
    >>> p = ParameterHealth(parameter="viscous", kind=FaultKind.INSUFFICIENT_EXCITATION,
    ...                     ready=True, value=None, level=None, slope=None, slope_std=None,
    ...                     excitation=0.01, baseline=15.0, alarm_id=None)
    >>> str(axis_health("y", (p,), ()).status)
    'insufficient_excitation'
    """
    active = [a for a in alarms if a.axis == axis and a.active]
    if any(a.kind is FaultKind.BREAK for a in active):
        status = HealthStatus.BREAK
    elif active:
        status = HealthStatus.WEAR
    elif any(p.kind is FaultKind.INSUFFICIENT_EXCITATION for p in parameters):
        status = HealthStatus.INSUFFICIENT_EXCITATION
    else:
        status = HealthStatus.HEALTHY
    return AxisHealth(
        axis=axis,
        status=status,
        ready=all(p.ready for p in parameters),
        parameters=parameters,
        open_alarms=tuple(a.id for a in active),
    )


def _clean(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)
