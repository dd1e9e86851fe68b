"""Catalog of candidate physics for explaining a model's residual, and their fits.

The merged model f = Y theta (:mod:`estimator.regressor`, with the extra columns of
:mod:`estimator.terms`) leaves effects out. Each :class:`Candidate` is one missing
effect written with a physical parameterization: a few *constants* that enter
nonlinearly (a Stribeck velocity, a spatial frequency, a resonance frequency, a dead
band, an interval along the travel, which axis or parameter) and are searched on a
grid (then refined by a bounded 1-D optimizer where the constant is continuous),
and *coefficients* that enter linearly,

    f = Y theta + Phi_c(q, dq, ddq, t; constants) beta_c,

so that, for given constants, the fit is linear least squares on the columns of the
model and of the candidate together. Every column is computed at the full rate from
the same filtered states as the identification (:mod:`estimator.identify`: the
zero-phase Butterworth on q and central differences) and then passed through the
same parallel FIR and decimation as Y and f, so the candidate's columns and the
model's are prepared alike.

The catalog (:data:`CANDIDATES`), on axis i with its velocity v, acceleration a,
position q, the smooth sign sg(v) = tanh(v / v_eps) of the model:

* ``stribeck``: F_s sg(v) exp(-|v| / v_s); constant v_s [m/s], coefficient F_s [N]
  (static level above Coulomb, F_s > 0).
* ``offset``: F_0; coefficient [N] (a tilt, a cable's pull, an amplifier offset).
* ``periodic``: A sin(w q) + B cos(w q); constant w [rad/m] (pitch 2 pi / w),
  coefficients A, B [N] (a spatial frequency the model lacks).
* ``position_friction``: dF sg(v) 1[q_a <= q < q_b]; constants q_a, q_b [m]
  (interval of the travel), coefficient dF [N] (friction that changes along the
  travel: a tight spot of a guide, a contaminated stretch).
* ``compliance``: -H(s) (m_l a + F_l sg(v)) with H = s^2 / (s^2 + 2 zeta w_r s +
  w_r^2): the transmission resonance of a two-mass axis measured on the motor side
  (the load's inertia and friction reach the motor through the spring); constants
  f_r = w_r / 2 pi [Hz], zeta [-], coefficients m_l [kg] (the load mass behind the
  spring) and F_l [N] (the load's Coulomb friction).
* ``backlash``: dF sg(v) 1[travel since the last reversal < b]: during the dead
  band the motor moves without the load, whose friction is missing; constant b
  [m], coefficient dF [N] (< 0). (The load's missing inertia is left out: its
  column, the acceleration near reversals, mostly fits measurement noise.)
* ``delay``: tau d/dt (Y theta): a first-order actuator lag tau between the
  commanded force and the force acting, f = f_act + tau df_act/dt, linear in tau
  [s] given the model's force (theta of the current model).
* ``coupling``: c_v v_j + c_a a_j; constant j (another axis), coefficients c_v
  [N s/m], c_a [kg] (force driven by another axis's motion).
* ``drift``: r (t - t_mid) Y_k theta_k / theta_k, i.e. parameter k changing at rate
  r during the recording; constant k (which parameter), coefficient r [unit / s].
* ``asymmetry``: dF_c |sg(v)| + dF_v |v|: friction that differs by direction
  (F_pos - F_neg = 2 dF), for a symmetric model; coefficients [N], [N s/m].
* ``unknown``: a generic basis (the mean residual in bins of signed velocity and
  of position by direction) for structured residual that no named candidate
  explains; it is not a physical name and is reported as such.

A new candidate is one small definition: a :class:`Candidate` with its columns
function, its constants and coefficients (with units and physical sign), and its
grid; add it to :data:`CANDIDATES`.

Units are written for a prismatic axis; on a revolute one read N m for N and rad
for m (:func:`estimator.terms.revolute_unit`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from scipy.signal import bilinear, lfilter

from . import _filters
from ._types import FloatArray
from .identify import FilterSettings, RegressorSpec

# The FIR's half length in decimated samples is 10 (c = 10 D): the guard left out
# between a held-out block and the training data so that no filtered sample of one
# sees raw data of the other.
_GUARD_OUT = 10
_RIDGE = 1e-10


# -- prepared data ------------------------------------------------------------------
@dataclass(frozen=True, eq=False, kw_only=True)
class PreparedRecord:
    """One recording prepared for the discrepancy analysis.

    Full-rate arrays (n_samples, n_dof): filtered position ``q``, velocity ``dq``,
    acceleration ``ddq`` (the identification's position filter and central
    differences) and the force ``f``; ``t`` (n_samples,). The fit uses the outputs:
    ``index`` (n_out,) raw sample numbers, ``t_out`` their times, ``f_out`` the
    FIR-filtered force there; ``q_out``, ``dq_out``, ``ddq_out`` the states there
    (not FIR-filtered, for locating residuals). :meth:`filtered` takes any full-rate
    column through the parallel FIR at the outputs.
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    f: FloatArray
    index: np.ndarray
    taps: FloatArray
    decimation: int
    axis_names: tuple[str, ...]
    source: str = ""
    t_out: FloatArray = field(init=False)
    f_out: FloatArray = field(init=False)
    q_out: FloatArray = field(init=False)
    dq_out: FloatArray = field(init=False)
    ddq_out: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        for name in ("t", "q", "dq", "ddq", "f", "index", "taps"):
            getattr(self, name).setflags(write=False)
        idx = self.index
        object.__setattr__(self, "t_out", self.t[idx])
        object.__setattr__(self, "q_out", self.q[idx])
        object.__setattr__(self, "dq_out", self.dq[idx])
        object.__setattr__(self, "ddq_out", self.ddq[idx])
        object.__setattr__(self, "f_out", self.filtered(self.f))
        # smooth signs sgn(v) per (axis, v_eps), computed once (columns reuse them)
        object.__setattr__(self, "_sign_cache", {})

    @property
    def n_out(self) -> int:
        """Number of fitted (decimated) samples."""
        return int(self.index.shape[0])

    @property
    def dt(self) -> float:
        """Sampling period [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.shape[0] - 1))

    def filtered(self, x: FloatArray) -> FloatArray:
        """The parallel FIR of a full-rate array x (n_samples, ...) at the outputs."""
        c = (len(self.taps) - 1) // 2
        lo, hi = int(self.index[0]) - c, int(self.index[-1]) + c + 1
        return _filters.fir_at_outputs(x[lo:hi], self.taps, self.decimation, self.n_out)

    def moving(self, v_rest: float, fraction: float = 0.05) -> np.ndarray:
        """Outputs of each axis whose FIR window is at most `fraction` slower than `v_rest`.

        The identification's rule (:attr:`estimator.identify.FilterSettings.rest_speed`):
        at rest friction is set-valued, so the analysis leaves samples near rests out.
        Stricter by default than the identification's share (REST_FRACTION, 25 %): the
        residual analysis looks for effects near rests (Stribeck, backlash) and must not
        read the set-valued force at rest as one of them. Shape (n_out, n_dof), bool.
        """
        c = (len(self.taps) - 1) // 2
        lo, hi = int(self.index[0]) - c, int(self.index[-1]) + c + 1
        return _filters.moving_outputs(self.dq[lo:hi], v_rest, self.decimation, self.n_out,
                                       fraction)


def prepare(
    t: FloatArray,
    q: FloatArray,
    f: FloatArray,
    *,
    axis_names: Sequence[str],
    filters: FilterSettings | None = None,
    source: str = "",
) -> PreparedRecord:
    """Prepare a record as :func:`estimator.identify.regression_data` does.

    The outputs are the raw samples edge, edge + D, ... up to n - 1 - edge, with the
    identification's edge margin, so that ``filtered(spec.columns(q, dq, ddq))``
    equals the identification's regressor (tested to round-off).

    Examples
    --------
    >>> t = np.arange(0.0, 4.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t))[:, None]
    >>> rec = prepare(t, q, 10.0 * q, axis_names=("x",))
    >>> rec.n_out, rec.f_out.shape
    (374, (374, 1))
    """
    filters = FilterSettings() if filters is None else filters
    t = np.array(t, dtype=np.float64)
    q = np.array(q, dtype=np.float64)
    f = np.array(f, dtype=np.float64)
    if t.ndim != 1 or t.shape[0] < 3:
        msg = f"{source or 't'}: t must hold at least 3 samples, got shape {t.shape}"
        raise ValueError(msg)
    n = t.shape[0]
    names = tuple(axis_names)
    for name, arr in (("q", q), ("f", f)):
        if arr.shape != (n, len(names)):
            msg = f"{source or name}: {name} must have shape ({n}, {len(names)}), got {arr.shape}"
            raise ValueError(msg)
    dt = float((t[-1] - t[0]) / (n - 1))
    cutoff = filters.position_cutoff(dt)
    sos = _filters.position_sos(cutoff, filters.order, dt)
    d = filters.decimation
    edge = filters.edge_samples(dt)
    first, last = edge, n - 1 - edge
    if last < first + d * 8:
        msg = (
            f"{source or 'recording'}: too short to prepare: {n} samples leave "
            f"{max(0, (last - first) // d + 1)} fitted samples after {edge} edge samples "
            f"at each end ({edge * dt:.3g} s); record longer"
        )
        raise ValueError(msg)
    q_f, dq, ddq = _filters.derivatives(q, sos, dt)
    if filters.zero_order_hold:
        f = np.concatenate((f[:1], 0.5 * (f[1:] + f[:-1])))
    index = np.arange(first, last + 1, d)
    taps = _filters.parallel_taps(d, filters.parallel_cutoff)
    return PreparedRecord(
        t=t, q=q_f, dq=dq, ddq=ddq, f=f, index=index, taps=taps, decimation=d,
        axis_names=names, source=source,
    )  # fmt: skip


# -- candidate definitions -------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class Context:
    """What a candidate's columns may depend on, for one record and one axis.

    ``rec`` the prepared record, ``axis`` the axis index, ``spec`` the nominal
    regressor, ``model_full`` the current model's columns at full rate
    (n_samples, n_dof, n_model) with ``model_labels``, ``theta`` the current
    model's coefficients (for ``delay`` and ``drift``), ``v_eps`` the smooth-sign
    velocity, ``t_mid`` the middle of the fitted time [s].
    """

    rec: PreparedRecord
    axis: int
    spec: RegressorSpec
    model_full: FloatArray
    model_labels: tuple[str, ...]
    theta: FloatArray
    v_eps: float
    t_mid: float


@dataclass(frozen=True, slots=True, kw_only=True)
class Coefficient:
    """A linear coefficient: name, unit (prismatic axis), physical sign (+1, -1, 0 any)."""

    name: str
    unit: str
    sign: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class Constant:
    """A searched constant: name, unit, and whether a 1-D optimizer may refine it."""

    name: str
    unit: str
    continuous: bool = True


@dataclass(frozen=True, kw_only=True)
class Candidate:
    """One missing effect: columns, constants and coefficients (see the module doc).

    Parameters
    ----------
    name : str
    description : str
    constants : tuple of Constant
        Searched on ``grid``; empty for a linear candidate.
    coefficients : tuple of Coefficient
        One per column of ``columns``.
    columns : callable
        ``columns(ctx, setting) -> phi``, shape (n_samples, n_coefficients): the
        columns on axis ``ctx.axis`` at the full rate.
    grid : callable
        ``grid(stats) -> list of settings`` (a setting maps constant names to
        values) from :class:`AxisSummary` of the fitting data; [{}] for none.
    applies : callable
        ``applies(spec, axis) -> bool``: whether the candidate can be missing from
        this model (``offset`` is not when the model has it).
    """

    name: str
    description: str
    constants: tuple[Constant, ...]
    coefficients: tuple[Coefficient, ...]
    columns: Callable[[Context, Mapping[str, float]], FloatArray]
    grid: Callable[[AxisSummary], list[dict[str, float]]]
    applies: Callable[[RegressorSpec, int], bool] = lambda spec, axis: True

    @property
    def n_columns(self) -> int:
        """Number of linear coefficients."""
        return len(self.coefficients)


@dataclass(frozen=True, slots=True, kw_only=True)
class AxisSummary:
    """Ranges of the fitting data on one axis that the grids are built from.

    ``q_lo``, ``q_hi`` the 1st and 99th position percentiles [m], ``v_typ`` the
    90th percentile of |v| [m/s], ``band`` the fitted band 1 / (2 D dt) times the
    parallel cutoff [Hz], ``n_dof`` axes, ``other_axes`` indices of the other axes,
    ``labels`` the model's labels acting on this axis, ``v_eps`` [m/s], ``q_quantiles``
    position quantile edges used for intervals.
    """

    q_lo: float
    q_hi: float
    v_typ: float
    band: float
    n_dof: int
    axis: int
    other_axes: tuple[int, ...]
    labels: tuple[str, ...]
    v_eps: float
    q_edges: tuple[float, ...]


def _sg(ctx: Context) -> FloatArray:
    rec = ctx.rec
    cache = getattr(rec, "_sign_cache", None)
    if cache is None:
        return np.tanh(rec.dq[:, ctx.axis] / ctx.v_eps)
    key = (ctx.axis, ctx.v_eps)
    if key not in cache:
        cache[key] = np.tanh(rec.dq[:, ctx.axis] / ctx.v_eps)
    return cache[key]


def _stribeck_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    v = ctx.rec.dq[:, ctx.axis]
    return (_sg(ctx) * np.exp(-np.abs(v) / s["stribeck_velocity"]))[:, None]


def _stribeck_grid(a: AxisSummary) -> list[dict[str, float]]:
    lo, hi = 3.0 * a.v_eps, max(6.0 * a.v_eps, 0.3 * a.v_typ)
    return [{"stribeck_velocity": float(v)} for v in np.geomspace(lo, hi, 14)]


def _offset_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    return np.ones((ctx.rec.t.shape[0], 1))


def _periodic_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    phase = s["spatial_frequency"] * ctx.rec.q[:, ctx.axis]
    return np.stack((np.sin(phase), np.cos(phase)), axis=-1)


def _periodic_grid(a: AxisSummary) -> list[dict[str, float]]:
    span = max(a.q_hi - a.q_lo, 1e-9)
    w_min = 2.0 * math.pi * 1.5 / span
    # the force it makes must lie in the fitted band at typical speed: w v / 2 pi < band / 2
    w_max = 2.0 * math.pi * 0.5 * a.band / max(a.v_typ, 1e-9)
    if w_max <= w_min:
        return []
    step = 2.0 * math.pi / span / 3.0  # a third of the Rayleigh resolution 2 pi / span
    n = min(400, int((w_max - w_min) / step) + 1)
    return [{"spatial_frequency": float(w)} for w in np.linspace(w_min, w_max, n)]


def _has_periodic(spec: RegressorSpec, axis: int) -> bool:
    return True


def _position_friction_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    q = ctx.rec.q[:, ctx.axis]
    inside = (q >= s["start"]) & (q < s["end"])
    return (_sg(ctx) * inside)[:, None]


def _position_friction_grid(a: AxisSummary) -> list[dict[str, float]]:
    e = a.q_edges
    out = []
    for i in range(len(e) - 1):
        for j in range(i + 1, len(e)):
            if i == 0 and j == len(e) - 1:
                continue  # the whole travel is Coulomb friction
            out.append({"start": float(e[i]), "end": float(e[j])})
    return out


def _compliance_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    w, zeta = s["resonance_frequency"] * 2.0 * math.pi, s["damping_ratio"]
    # The load follows the motor through the spring: m x'' = k (th - x) + c (th' - x')
    # - F_l, so with H = s^2 / (s^2 + 2 zeta w s + w^2), w^2 = k / m, 2 zeta w = c / m,
    # the rigid model's residual is -H(s) [m a + F_l(v)]: the load's own force (inertia
    # and friction), high-passed by the transmission. Causal: the load responds late.
    bh, ah = bilinear([1.0, 0.0, 0.0], [1.0, 2.0 * zeta * w, w * w], fs=1.0 / ctx.rec.dt)
    acc = ctx.rec.ddq[:, ctx.axis]
    sg = _sg(ctx)
    return -np.stack((lfilter(bh, ah, acc - acc[0]), lfilter(bh, ah, sg - sg[0])), axis=-1)


def _compliance_grid(a: AxisSummary) -> list[dict[str, float]]:
    lo, hi = 1.0, 0.9 * a.band
    if hi <= lo:
        return []
    return [
        {"resonance_frequency": float(fr), "damping_ratio": z}
        for fr in np.geomspace(lo, hi, 22)
        for z in (0.05, 0.1, 0.2)
    ]


def _travel_since_reversal(q: FloatArray, v: FloatArray, v_thr: float) -> FloatArray:
    """|q - q at the last reversal|, the reversal being where sgn(v) (|v| > v_thr) flips."""
    n = q.shape[0]
    moving = np.abs(v) > v_thr
    idx = np.where(moving, np.arange(n), 0)
    idx = np.maximum.accumulate(idx)
    direction = np.sign(v[idx])  # direction of the latest clearly moving sample
    flip = np.flatnonzero(np.diff(direction) != 0) + 1
    start = np.zeros(n, dtype=np.intp)
    start[flip] = flip
    start = np.maximum.accumulate(start)
    # the reversal itself is where the speed crossed zero: the extreme position since
    # the direction changed is the turning point (near q at the flip for small v_thr)
    return np.abs(q - q[start])


def _backlash_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    q, v = ctx.rec.q[:, ctx.axis], ctx.rec.dq[:, ctx.axis]
    travel = _travel_since_reversal(q, v, ctx.v_eps)
    gap = (travel < s["width"]).astype(np.float64)
    return (_sg(ctx) * gap)[:, None]


def _backlash_grid(a: AxisSummary) -> list[dict[str, float]]:
    span = max(a.q_hi - a.q_lo, 1e-9)
    return [{"width": float(w)} for w in np.geomspace(2e-5 * span, 0.05 * span, 16)]


def _delay_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    force = ctx.model_full[:, ctx.axis, :] @ ctx.theta
    return np.gradient(force, ctx.rec.dt)[:, None]


def _coupling_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    j = int(s["source_axis"])
    return np.stack((ctx.rec.dq[:, j], ctx.rec.ddq[:, j]), axis=-1)


def _coupling_grid(a: AxisSummary) -> list[dict[str, float]]:
    return [{"source_axis": float(j)} for j in a.other_axes]


def _drift_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    k = int(s["parameter"])
    return ((ctx.rec.t - ctx.t_mid) * ctx.model_full[:, ctx.axis, k])[:, None]


def _drift_grid(a: AxisSummary) -> list[dict[str, float]]:
    return [{"parameter": float(k)} for k in range(len(a.labels))]


def _asymmetry_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    v = ctx.rec.dq[:, ctx.axis]
    return np.stack((np.abs(_sg(ctx)), np.abs(v)), axis=-1)


def _unknown_columns(ctx: Context, s: Mapping[str, float]) -> FloatArray:
    v, q = ctx.rec.dq[:, ctx.axis], ctx.rec.q[:, ctx.axis]
    edges = np.asarray(s["edges"])
    if s["basis"] == 0.0:  # signed velocity bins
        k = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, len(edges) - 2)
        return (k[:, None] == np.arange(len(edges) - 1)).astype(np.float64)
    k = np.clip(np.searchsorted(edges, q, side="right") - 1, 0, len(edges) - 2)
    onehot = (k[:, None] == np.arange(len(edges) - 1)).astype(np.float64)
    pos = (v > 0)[:, None]
    return np.concatenate((onehot * pos, onehot * ~pos), axis=-1)


def _no_grid(a: AxisSummary) -> list[dict[str, float]]:
    return [{}]


def _symmetric(spec: RegressorSpec, axis: int) -> bool:
    return not spec.structure.direction_dependent


def _no_offset(spec: RegressorSpec, axis: int) -> bool:
    return f"offset_{spec.axis_names[axis]}" not in spec.param_labels


def _several_axes(spec: RegressorSpec, axis: int) -> bool:
    return spec.n_dof > 1


def _cartesian(spec: RegressorSpec, axis: int) -> bool:
    return spec.structure.mechanism == "cartesian"


STRIBECK = Candidate(
    name="stribeck",
    description="static friction above the Coulomb level, decaying with speed (Stribeck)",
    constants=(Constant(name="stribeck_velocity", unit="m/s"),),
    coefficients=(Coefficient(name="stribeck_level", unit="N", sign=1),),
    columns=_stribeck_columns,
    grid=_stribeck_grid,
)
OFFSET = Candidate(
    name="offset",
    description="constant force (a tilt, a cable's pull, an amplifier offset)",
    constants=(),
    coefficients=(Coefficient(name="offset", unit="N"),),
    columns=_offset_columns,
    grid=_no_grid,
    applies=_no_offset,
)
PERIODIC = Candidate(
    name="periodic",
    description="a position-periodic force at a spatial frequency the model lacks",
    constants=(Constant(name="spatial_frequency", unit="rad/m"),),
    coefficients=(
        Coefficient(name="amplitude_sin", unit="N"),
        Coefficient(name="amplitude_cos", unit="N"),
    ),
    columns=_periodic_columns,
    grid=_periodic_grid,
    applies=_has_periodic,
)
POSITION_FRICTION = Candidate(
    name="position_friction",
    description="friction that changes along the travel (a tight or worn stretch)",
    constants=(
        Constant(name="start", unit="m", continuous=False),
        Constant(name="end", unit="m", continuous=False),
    ),
    coefficients=(Coefficient(name="friction_change", unit="N"),),
    columns=_position_friction_columns,
    grid=_position_friction_grid,
)
COMPLIANCE = Candidate(
    name="compliance",
    description="a transmission resonance (two-mass axis, encoder on the motor)",
    constants=(
        Constant(name="resonance_frequency", unit="Hz"),
        Constant(name="damping_ratio", unit="1", continuous=False),
    ),
    coefficients=(
        Coefficient(name="load_mass", unit="kg", sign=1),
        Coefficient(name="load_coulomb", unit="N", sign=1),
    ),
    columns=_compliance_columns,
    grid=_compliance_grid,
    applies=_cartesian,
)
BACKLASH = Candidate(
    name="backlash",
    description="a dead band at reversals: the motor moves without the load",
    constants=(Constant(name="width", unit="m"),),
    coefficients=(Coefficient(name="friction_missing", unit="N", sign=-1),),
    columns=_backlash_columns,
    grid=_backlash_grid,
)
DELAY = Candidate(
    name="delay",
    description="actuator lag: the force acts a first-order time constant late",
    constants=(),
    coefficients=(Coefficient(name="time_constant", unit="s", sign=1),),
    columns=_delay_columns,
    grid=_no_grid,
)
COUPLING = Candidate(
    name="coupling",
    description="force driven by another axis's motion",
    constants=(Constant(name="source_axis", unit="", continuous=False),),
    coefficients=(
        Coefficient(name="velocity_coefficient", unit="N s/m"),
        Coefficient(name="acceleration_coefficient", unit="kg"),
    ),
    columns=_coupling_columns,
    grid=_coupling_grid,
    applies=_several_axes,
)
DRIFT = Candidate(
    name="drift",
    description="a model parameter changing during the recording",
    constants=(Constant(name="parameter", unit="", continuous=False),),
    coefficients=(Coefficient(name="rate", unit="1/s"),),
    columns=_drift_columns,
    grid=_drift_grid,
)
ASYMMETRY = Candidate(
    name="asymmetry",
    description="friction that differs by direction of motion",
    constants=(),
    coefficients=(
        Coefficient(name="coulomb_half_difference", unit="N"),
        Coefficient(name="viscous_half_difference", unit="N s/m"),
    ),
    columns=_asymmetry_columns,
    grid=_no_grid,
    applies=_symmetric,
)
UNKNOWN = Candidate(
    name="unknown",
    description="structured residual that no named candidate explains",
    constants=(Constant(name="basis", unit="", continuous=False),),
    coefficients=(),
    columns=_unknown_columns,
    grid=_no_grid,
)

CANDIDATES: Mapping[str, Candidate] = MappingProxyType(
    {
        c.name: c
        for c in (
            STRIBECK, OFFSET, PERIODIC, POSITION_FRICTION, COMPLIANCE, BACKLASH, DELAY,
            COUPLING, DRIFT, ASYMMETRY,
        )
    }
)  # fmt: skip
"""The named candidates by name (read-only); ``unknown`` is :data:`UNKNOWN`."""

#: Candidates that can mimic each other on some recordings (told apart by evidence).
MIMICS: tuple[tuple[str, str], ...] = (
    ("stribeck", "delay"),
    ("offset", "asymmetry"),
    ("periodic", "position_friction"),
    ("stribeck", "backlash"),
)


def axis_summary(
    records: Sequence[PreparedRecord], spec: RegressorSpec, axis: int, v_eps: float,
    *, n_intervals: int = 12,
) -> AxisSummary:
    """Ranges of the fitting data on `axis` (percentiles over all records)."""
    q = np.concatenate([r.q_out[:, axis] for r in records])
    v = np.concatenate([r.dq_out[:, axis] for r in records])
    rec = records[0]
    band = 1.0 / (2.0 * rec.decimation * rec.dt) * 0.8
    edges = np.quantile(q, np.linspace(0.0, 1.0, n_intervals + 1))
    edges[0], edges[-1] = q.min() - 1e-12, q.max() + 1e-12
    name = spec.axis_names[axis]
    labels = tuple(
        lab for lab, c in zip(spec.param_labels, range(spec.n_params), strict=True)
        if c in set(spec.axis_columns[axis].tolist()) and lab.endswith("_" + name)
    )
    return AxisSummary(
        q_lo=float(np.quantile(q, 0.01)), q_hi=float(np.quantile(q, 0.99)),
        v_typ=float(np.quantile(np.abs(v), 0.9)), band=float(band), n_dof=spec.n_dof,
        axis=axis, other_axes=tuple(j for j in range(spec.n_dof) if j != axis),
        labels=labels, v_eps=float(v_eps), q_edges=tuple(float(e) for e in edges),
    )  # fmt: skip


# -- block statistics and cross-validated fits ------------------------------------------
@dataclass(frozen=True, eq=False, kw_only=True)
class Blocks:
    """Contiguous time blocks of the fitted samples (all records concatenated).

    ``label`` (n_total,) holds the block of each sample, -1 for the guard samples
    next to a block boundary (used neither to fit nor to test), ``n_blocks`` K.
    """

    label: np.ndarray
    n_blocks: int
    weight: np.ndarray  # (n_total, n_dof): 1 where the sample of that axis is used


def make_blocks(records: Sequence[PreparedRecord], n_blocks: int,
                masks: Sequence[np.ndarray] | None = None) -> Blocks:
    """Split the records' fitted samples into `n_blocks` blocks of equal time.

    A record shorter than a block is one block; guards of the FIR's half length
    (10 fitted samples) separate neighbouring blocks; samples where ``masks`` (one
    bool array (n_out,) per record) is False are left out (label -1).
    """
    total = sum(r.n_out for r in records)
    size = max(1, total // n_blocks)
    labels = []
    k0 = 0
    for r in records:
        n = r.n_out
        per = max(1, round(n / size))
        lab = np.minimum(np.arange(n) * per // n, per - 1) + k0
        bound = np.flatnonzero(np.diff(lab)) + 1
        for b in bound:
            lab[max(0, b - _GUARD_OUT) : b + _GUARD_OUT] = -1
        labels.append(lab)
        k0 += per
    n_dof = records[0].f_out.shape[1]
    weight = (np.concatenate(masks) if masks is not None
              else np.ones((total, n_dof), dtype=bool)).astype(np.float64)
    return Blocks(label=np.concatenate(labels), n_blocks=k0, weight=weight)


def block_sums(x: FloatArray, y: FloatArray, blocks: Blocks) -> FloatArray:
    """Sum over each block of x_n^T y_n: x (n, n_dof, a), y (n, n_dof, b) -> (K, n_dof, a, b)."""
    out = np.zeros((blocks.n_blocks, x.shape[1], x.shape[2], y.shape[2]))
    lab = blocks.label
    keep = lab >= 0
    w = blocks.weight[keep][:, :, None, None]
    prod = np.einsum("nia,nib->niab", x[keep], y[keep]) * w
    np.add.at(out, lab[keep], prod)
    return out


@dataclass(frozen=True, eq=False, kw_only=True)
class Fold:
    """Cross-validated fit of one column set, per block and axis.

    ``sse_out`` (K, n_dof): held-out sum of squared residuals of each block with the
    coefficients fitted on the other blocks; ``sse_in`` (n_dof,): in-sample SSE with
    the coefficients fitted on all blocks; ``theta`` (n_cols,) that fit; ``n`` (K,
    n_dof) held-out samples per block.
    """

    sse_out: FloatArray
    sse_in: FloatArray
    theta: FloatArray
    sse_train: FloatArray


def solve_folds(g: FloatArray, h: FloatArray, s: FloatArray) -> Fold:
    """Fits from block sums: g (S, K, n_dof, p, p), h (S, K, n_dof, p), s (K, n_dof).

    S settings are solved at once (batched). The coefficients are shared by the
    axes (the sums over axes are solved), and the SSE is reported per axis.
    Returns a Fold whose arrays have a leading S axis: sse_out (S, K, n_dof),
    sse_in (S, n_dof), theta (S, p), sse_train (S, K, n_dof) (the training SSE of
    fold k, to choose a setting inside the fold).
    """
    g_tot = g.sum(axis=1)  # (S, n_dof, p, p)
    h_tot = h.sum(axis=1)
    s_tot = s.sum(axis=0)  # (n_dof,)
    g_all = g_tot.sum(axis=1)  # (S, p, p)
    h_all = h_tot.sum(axis=1)
    scale = np.sqrt(np.maximum(np.einsum("...ii->...i", g_all), 1e-300))
    ridge = _RIDGE * np.eye(g.shape[-1])

    def solve(gm: FloatArray, hm: FloatArray, sc: FloatArray) -> FloatArray:
        a = gm / (sc[..., :, None] * sc[..., None, :]) + ridge
        return np.linalg.solve(a, (hm / sc)[..., None])[..., 0] / sc

    theta = solve(g_all, h_all, scale)  # (S, p)
    sse_in = s_tot - 2 * np.einsum("sp,sip->si", theta, h_tot) + np.einsum(
        "sp,sipq,sq->si", theta, g_tot, theta
    )
    g_train = g_all[:, None] - g.sum(axis=2)  # (S, K, p, p)
    h_train = h_all[:, None] - h.sum(axis=2)
    th_k = solve(g_train, h_train, scale[:, None])  # (S, K, p)
    sse_out = s[None] - 2 * np.einsum("skp,skip->ski", th_k, h) + np.einsum(
        "skp,skipq,skq->ski", th_k, g, th_k
    )
    s_train = s_tot[None] - s  # (K, n_dof)
    h_tr_i = h_tot[:, None] - h  # (S, K, n_dof, p)
    g_tr_i = g_tot[:, None] - g
    sse_train = s_train[None] - 2 * np.einsum("skp,skip->ski", th_k, h_tr_i) + np.einsum(
        "skp,skipq,skq->ski", th_k, g_tr_i, th_k
    )
    return Fold(
        sse_out=np.maximum(sse_out, 0.0), sse_in=np.maximum(sse_in, 0.0), theta=theta,
        sse_train=np.maximum(sse_train, 0.0),
    )  # fmt: skip


__all__ = [
    "ASYMMETRY",
    "BACKLASH",
    "CANDIDATES",
    "COMPLIANCE",
    "COUPLING",
    "DELAY",
    "DRIFT",
    "MIMICS",
    "OFFSET",
    "PERIODIC",
    "POSITION_FRICTION",
    "STRIBECK",
    "UNKNOWN",
    "AxisSummary",
    "Blocks",
    "Candidate",
    "Coefficient",
    "Constant",
    "Context",
    "Fold",
    "PreparedRecord",
    "axis_summary",
    "block_sums",
    "make_blocks",
    "prepare",
    "solve_folds",
]
