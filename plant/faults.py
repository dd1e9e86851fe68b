"""Faults: physical parameters of an axis that change during a run.

Three kinds, each a frozen dataclass naming the ``axis`` and the ``parameter`` (an
:class:`~plant.model.AxisParams` field such as ``coulomb_pos``, or a symmetric alias
such as ``coulomb`` that changes both directions):

* :class:`AbruptFault` (a break): from ``t_start`` the value is multiplied by
  ``factor`` and shifted by ``delta``.
* :class:`GradualWear` (wear): from ``t_start`` the value grows at ``rate``
  [parameter unit / s], until ``t_end`` if given.
* :class:`IntermittentFault`: like an abrupt fault, but active only during the first
  ``duty`` fraction of every ``period`` between ``t_start`` and ``t_end`` (a loose
  connector, a chip caught intermittently in a guide).

Several faults may act at once, also on the same parameter; their effects compose as

    value(t) = base * prod_j factor_j(t) + sum_j delta_j(t)

with factor_j(t) = factor while fault j is active (else 1), delta_j(t) = delta while
active (abrupt, intermittent) or rate * (min(t, t_end) - t_start) once started
(wear). :func:`apply_faults` is the pure, scalar definition; :class:`FaultSchedule`
is the same computation vectorized over a batch of runs for the simulator, and a
test checks that they agree.

Faults are declared in code or in a TOML file (:func:`load_faults`)::

    [[fault]]
    kind = "abrupt"          # abrupt | wear | intermittent
    axis = "y"
    parameter = "coulomb"
    t_start = 8.0            # [s]
    factor = 2.0

    [[fault]]
    kind = "wear"
    axis = "x"
    parameter = "viscous"
    t_start = 0.0
    rate = 0.5               # [N s/m per s]
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._types import FloatArray
from .model import AXIS_FIELDS, PlantParams, resolve_parameter


def _check_common(axis: str, parameter: str, t_start: float) -> None:
    if not isinstance(axis, str) or not axis:
        msg = f"axis must be a non-empty string, got {axis!r}"
        raise ValueError(msg)
    resolve_parameter(parameter)
    if not math.isfinite(t_start) or t_start < 0:
        msg = f"t_start must be finite and >= 0 [s], got {t_start!r}"
        raise ValueError(msg)


@dataclass(frozen=True, slots=True, kw_only=True)
class AbruptFault:
    """A break: from `t_start` [s], value -> value * factor + delta.

    Examples
    --------
    >>> AbruptFault(axis="y", parameter="coulomb", t_start=8.0, factor=2.0).kind
    'abrupt'
    """

    axis: str
    parameter: str
    t_start: float
    factor: float = 1.0
    delta: float = 0.0  # [parameter unit]

    kind = "abrupt"

    def __post_init__(self) -> None:
        _check_common(self.axis, self.parameter, self.t_start)
        if not (math.isfinite(self.factor) and self.factor >= 0 and math.isfinite(self.delta)):
            msg = (
                "factor must be finite and >= 0 and delta finite, "
                f"got {self.factor!r}, {self.delta!r}"
            )
            raise ValueError(msg)

    def factor_at(self, t: FloatArray) -> FloatArray:
        """Multiplier at times t (same shape)."""
        return np.where(np.asarray(t) >= self.t_start, self.factor, 1.0)

    def delta_at(self, t: FloatArray) -> FloatArray:
        """Additive change at times t [parameter unit]."""
        return np.where(np.asarray(t) >= self.t_start, self.delta, 0.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class GradualWear:
    """Wear: from `t_start` [s] the value grows by `rate` [unit/s] (until `t_end`).

    Examples
    --------
    >>> w = GradualWear(axis="x", parameter="viscous", t_start=1.0, rate=0.5)
    >>> w.delta_at(np.array([0.0, 3.0])).tolist()
    [0.0, 1.0]
    """

    axis: str
    parameter: str
    t_start: float
    rate: float  # [parameter unit / s]
    t_end: float = math.inf

    kind = "wear"

    def __post_init__(self) -> None:
        _check_common(self.axis, self.parameter, self.t_start)
        if not math.isfinite(self.rate):
            msg = f"rate must be finite [unit/s], got {self.rate!r}"
            raise ValueError(msg)
        if not self.t_end > self.t_start:
            msg = f"t_end must be > t_start [s], got {self.t_end!r} <= {self.t_start!r}"
            raise ValueError(msg)

    def factor_at(self, t: FloatArray) -> FloatArray:
        """Multiplier at times t: always 1 for wear."""
        return np.ones_like(np.asarray(t, dtype=float))

    def delta_at(self, t: FloatArray) -> FloatArray:
        """Additive change rate * (min(t, t_end) - t_start)+ [parameter unit]."""
        elapsed = np.clip(
            np.minimum(np.asarray(t, dtype=float), self.t_end) - self.t_start, 0.0, None
        )
        return self.rate * elapsed


@dataclass(frozen=True, slots=True, kw_only=True)
class IntermittentFault:
    """A fault that comes and goes: active for `duty` of each `period` [s].

    Examples
    --------
    >>> f = IntermittentFault(axis="x", parameter="coulomb", t_start=0.0, period=2.0,
    ...                       duty=0.25, delta=3.0)
    >>> f.delta_at(np.array([0.1, 0.6, 2.2])).tolist()
    [3.0, 0.0, 3.0]
    """

    axis: str
    parameter: str
    t_start: float
    period: float  # [s]
    duty: float  # active fraction of each period, in (0, 1]
    factor: float = 1.0
    delta: float = 0.0
    t_end: float = math.inf

    kind = "intermittent"

    def __post_init__(self) -> None:
        _check_common(self.axis, self.parameter, self.t_start)
        if not (math.isfinite(self.period) and self.period > 0):
            msg = f"period must be > 0 [s], got {self.period!r}"
            raise ValueError(msg)
        if not 0 < self.duty <= 1:
            msg = f"duty must be in (0, 1], got {self.duty!r}"
            raise ValueError(msg)
        if not (math.isfinite(self.factor) and self.factor >= 0 and math.isfinite(self.delta)):
            msg = (
                "factor must be finite and >= 0 and delta finite, "
                f"got {self.factor!r}, {self.delta!r}"
            )
            raise ValueError(msg)
        if not self.t_end > self.t_start:
            msg = f"t_end must be > t_start [s], got {self.t_end!r} <= {self.t_start!r}"
            raise ValueError(msg)

    def _active(self, t: FloatArray) -> FloatArray:
        t = np.asarray(t, dtype=float)
        phase = np.mod(t - self.t_start, self.period)
        return (t >= self.t_start) & (t < self.t_end) & (phase < self.duty * self.period)

    def factor_at(self, t: FloatArray) -> FloatArray:
        """Multiplier at times t (same shape)."""
        return np.where(self._active(t), self.factor, 1.0)

    def delta_at(self, t: FloatArray) -> FloatArray:
        """Additive change at times t [parameter unit]."""
        return np.where(self._active(t), self.delta, 0.0)


Fault = AbruptFault | GradualWear | IntermittentFault
_KINDS: dict[str, type] = {
    "abrupt": AbruptFault,
    "wear": GradualWear,
    "intermittent": IntermittentFault,
}


def apply_faults(params: PlantParams, faults: Sequence[Fault], t: float) -> PlantParams:
    """The fault-modified parameters at time `t` [s] (pure; `params` is untouched).

    Raises ValueError (from AxisParams) if the faults drive a value out of its
    physical range, e.g. a negative friction coefficient.

    Examples
    --------
    >>> from plant.model import xy_table
    >>> p = xy_table()
    >>> f = [AbruptFault(axis="y", parameter="coulomb", t_start=8.0, factor=2.0)]
    >>> apply_faults(p, f, 7.9).axis("y").coulomb_pos, apply_faults(p, f, 8.0).axis("y").coulomb_pos
    (4.0, 8.0)
    """
    factors: dict[tuple[str, str], float] = {}
    deltas: dict[tuple[str, str], float] = {}
    for fault in faults:
        params.axis(fault.axis)
        for name in resolve_parameter(fault.parameter):
            key = (fault.axis, name)
            factors[key] = factors.get(key, 1.0) * float(fault.factor_at(t))
            deltas[key] = deltas.get(key, 0.0) + float(fault.delta_at(t))
    out = params
    for (axis, name), factor in factors.items():
        base = getattr(out.axis(axis), name)
        out = out.with_axis(axis, **{name: base * factor + deltas[(axis, name)]})
    return out


def fault_from_mapping(entry: Mapping[str, object], *, where: str = "fault") -> Fault:
    """One fault from a mapping such as a TOML table; errors name `where` and the key."""
    data = dict(entry)
    kind = data.pop("kind", None)
    if kind not in _KINDS:
        msg = f"{where}: kind must be one of {sorted(_KINDS)}, got {kind!r}"
        raise ValueError(msg)
    cls = _KINDS[str(kind)]
    try:
        return cls(**data)
    except TypeError as exc:
        msg = f"{where}: {exc}"
        raise ValueError(msg) from None
    except ValueError as exc:
        msg = f"{where}: {exc}"
        raise ValueError(msg) from None


def fault_to_mapping(fault: Fault) -> dict[str, object]:
    """A fault as a plain dict with its ``kind`` (the TOML/JSON form)."""
    out: dict[str, object] = {"kind": fault.kind}
    for name in fault.__dataclass_fields__:
        value = getattr(fault, name)
        if not (isinstance(value, float) and math.isinf(value)):
            out[name] = value
    return out


def load_faults(path: str | Path) -> tuple[Fault, ...]:
    """Faults declared as ``[[fault]]`` tables in a TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        msg = f"{path}: no such fault file"
        raise ValueError(msg) from None
    except tomllib.TOMLDecodeError as exc:
        msg = f"{path}: not valid TOML: {exc}"
        raise ValueError(msg) from None
    entries = data.get("fault", [])
    if not isinstance(entries, list):
        msg = f"{path}: 'fault' must be an array of tables ([[fault]])"
        raise ValueError(msg)
    return tuple(
        fault_from_mapping(e, where=f"{path}: fault {i + 1}") for i, e in enumerate(entries)
    )


class FaultSchedule:
    """The faults of a batch of runs, applied to field arrays in one vectorized step.

    Parameters
    ----------
    faults_per_run : sequence of sequences of faults
        One sequence per run (empty for a healthy run).
    axis_names : tuple of str
        Axis order of the field arrays.

    Examples
    --------
    >>> step = AbruptFault(axis="y", parameter="coulomb", t_start=1.0, factor=2.0)
    >>> s = FaultSchedule([[], [step]], ("x", "y"))
    >>> base = np.ones((len(AXIS_FIELDS), 2, 2))
    >>> i = AXIS_FIELDS.index("coulomb_pos")
    >>> s.apply(base, 2.0)[i].tolist()
    [[1.0, 1.0], [1.0, 2.0]]
    """

    def __init__(
        self, faults_per_run: Sequence[Sequence[Fault]], axis_names: tuple[str, ...]
    ) -> None:
        self.faults_per_run = tuple(tuple(f) for f in faults_per_run)
        self.axis_names = tuple(axis_names)
        rows = []  # (run, axis index, field index, fault)
        for run, faults in enumerate(self.faults_per_run):
            for fault in faults:
                if fault.axis not in self.axis_names:
                    axes = self.axis_names
                    msg = f"run {run}: fault on unknown axis {fault.axis!r}; axes are {axes}"
                    raise ValueError(msg)
                for name in resolve_parameter(fault.parameter):
                    rows.append(
                        (run, self.axis_names.index(fault.axis), AXIS_FIELDS.index(name), fault)
                    )
        self._rows = rows
        self._run = np.array([r[0] for r in rows], dtype=np.intp)
        self._axis = np.array([r[1] for r in rows], dtype=np.intp)
        self._field = np.array([r[2] for r in rows], dtype=np.intp)
        kinds = [r[3].kind for r in rows]
        get = lambda name, default: np.array(  # noqa: E731
            [float(getattr(r[3], name, default)) for r in rows], dtype=float
        )
        self._t_start = get("t_start", 0.0)
        self._t_end = get("t_end", math.inf)
        self._factor = get("factor", 1.0)
        self._delta = get("delta", 0.0)
        self._rate = get("rate", 0.0)
        self._period = get("period", 1.0)
        self._duty = get("duty", 1.0)
        self._is_wear = np.array([k == "wear" for k in kinds], dtype=bool)
        # the distinct (field, run, axis) entries faults act on, and each row's entry
        entries = sorted({(r[2], r[0], r[1]) for r in rows})
        index = {e: i for i, e in enumerate(entries)}
        self._owner = np.array([index[(r[2], r[0], r[1])] for r in rows], dtype=np.intp)
        self._lead = np.arange(len(entries))
        self._entries = tuple(np.array([e[k] for e in entries], dtype=np.intp) for k in range(3))
        self._is_intermittent = np.array([k == "intermittent" for k in kinds], dtype=bool)
        self._last_key: bytes | None = None

    @property
    def empty(self) -> bool:
        """True when no run has a fault."""
        return not self._rows

    def _active(self, t: float) -> FloatArray:
        phase = np.mod(t - self._t_start, self._period)
        on = t >= self._t_start
        return np.where(
            self._is_intermittent, on & (t < self._t_end) & (phase < self._duty * self._period), on
        )

    def contributions(self, t: float) -> tuple[FloatArray, FloatArray]:
        """Per fault row: (factor, delta) at time t [s]."""
        active = self._active(t)
        factor = np.where(active & ~self._is_wear, self._factor, 1.0)
        wear = self._rate * np.clip(np.minimum(t, self._t_end) - self._t_start, 0.0, None)
        delta = np.where(self._is_wear, wear, np.where(active, self._delta, 0.0))
        return factor, delta

    def changed(self, t: float) -> bool:
        """Whether the faults' effect at `t` differs from the last call (cheap test)."""
        if self.empty:
            return False
        factor, delta = self.contributions(t)
        key = factor.tobytes() + delta.tobytes()
        if key == self._last_key:
            return False
        self._last_key = key
        return True

    def apply(self, base: FloatArray, t: float) -> FloatArray:
        """Field arrays at time t: `base` (n_fields, n_runs, n_dof) is not modified."""
        out = np.copy(base)  # order "K": keeps the caller's memory layout
        self.apply_into(base, t, out)
        return out

    def apply_into(self, base: FloatArray, t: float, out: FloatArray) -> None:
        """Write the faulted entries at time t into `out` (its other entries untouched).

        `out` must hold `base` wherever no fault acts (as after :meth:`apply`).
        """
        if self.empty:
            return
        factor, delta = self.contributions(t)
        # several faults may hit one entry: multiply / add them up per entry with ufunc.at
        mult = np.ones(self._lead.size)
        add = np.zeros(self._lead.size)
        np.multiply.at(mult, self._owner, factor)
        np.add.at(add, self._owner, delta)
        sel = self._entries
        out[sel] = base[sel] * mult + add

    @property
    def fields_touched(self) -> frozenset[str]:
        """Names of the fields any fault of any run changes."""
        return frozenset(AXIS_FIELDS[i] for i in set(self._field.tolist()))

    def breakpoints(self, t_first: float, t_final: float) -> list[float]:
        """Times in [t_first, t_final] where a fault's effect can be extreme [s]."""
        times = {float(t_first), float(t_final)}
        for t in np.concatenate((self._t_start, self._t_end)):
            if t_first <= t <= t_final:
                times.add(float(t))
        return sorted(times)

    def validate(self, base: FloatArray, t_final: float) -> None:
        """Refuse faults that drive a value out of its physical range before `t_final` [s].

        The extremes of every schedule are at t_start, t_end or t_final (wear is
        monotone, abrupt and intermittent faults are piecewise constant).
        """
        if self.empty:
            return
        times = {0.0, float(t_final)}
        times.update(float(t) for t in self._t_start if t <= t_final)
        times.update(float(t) for t in self._t_end if t <= t_final)
        for t in sorted(times):
            values = self.apply(base, t)
            for run, axis, field, fault in self._rows:
                name = AXIS_FIELDS[field]
                v = values[field, run, axis]
                if (name == "mass" and v <= 0) or (
                    v < 0 and not name.startswith(("periodic", "offset"))
                ):
                    msg = (
                        f"run {run}: fault {fault.kind} on axis {fault.axis!r} drives {name} to "
                        f"{v:.6g} at t = {t:.6g} s, outside its physical range"
                    )
                    raise ValueError(msg)
