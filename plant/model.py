"""The machine as it really is: M(q) ddq + C(q, dq) dq + g(q, dq) = f (seed eq. 1).

Each axis is driven by its own motor (the paper's m control inputs for m DOF). The
true generalized friction force of an axis with velocity v is the "more elaborate"
model of seed section 3.3, extended by a sqrt and a linear viscous term so that a
plant can also match the estimator's model exactly:

    g_f(v) = sgn(v) [ F_c + F_s exp(-|v| / v_s) + F_sat (1 - exp(-|v| / v_sat))
                      + F_sqrt sqrt|v| + F_v |v| ]

with every coefficient taken from its ``_pos`` field while v > 0 and its ``_neg``
field while v < 0 (direction-dependent friction); at v = 0 the Coulomb + Stribeck
part is a set-valued static friction in [-(F_c + F_s)_neg, (F_c + F_s)_pos] that the
simulator resolves exactly (see :mod:`plant.sim`). The periodic disturbance of seed
section 3.2 is

    g_d(q, v) = A_sin sin(w_p q) + A_cos cos(w_p q)      (A from _pos / _neg by sgn v)

Effects the estimator's model does not contain (all off by default): a constant
force ``offset``, a second spatial frequency (``periodic2_sin``, ``periodic2_cos``,
``spatial_frequency_2``), transmission compliance between motor and load (a spring
``stiffness`` and damper ``damping``, with the encoder on the motor side, as the
belts of the XY-table of seed section 4.1), ``backlash`` in that transmission,
actuator lag (first order, ``actuator_lag``), force saturation
(``force_limit``), friction that changes along the travel (``position_friction``
more Coulomb friction while ``position_friction_start <= q < position_friction_end``)
and a coupling force ``coupling * dq_j`` from the velocity of another axis j =
``coupling_axis`` (a cable chain or a hose dragged by the other slide); measurement
realism: ``encoder_resolution`` (position
quantization), ``force_noise`` (std of a white force disturbance held over a
control period) and ``velocity_noise``.

Units: SI. On a prismatic axis forces are [N], positions [m]; on a revolute axis
read [N m] for [N] and [rad] for [m] everywhere (masses become [kg m^2]).

Mechanisms (``PlantParams.mechanism``):

* ``"xy_table"``: two prismatic axes x, y in the horizontal plane, the x axis
  carrying the y slide: M = diag(m_x + m_y + b_x, m_y + b_y), C = 0, g_g = 0.
* ``"independent"``: n decoupled axes (a single linear axis, a gantry):
  M = diag(m_i + b_i).
* ``"two_link_arm"``: a planar arm with revolute joints j1, j2, gravity ``gravity``
  along -y of the plane (0 for a horizontal SCARA-like arm); link i has ``mass``,
  ``length``, ``com`` (joint to centre of mass) and ``link_inertia`` (about the
  centre of mass); b_i are the reflected rotor inertias. M, C and g_g follow the
  standard equations, written out in :func:`mass_matrix`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from ._types import FloatArray

MECHANISMS: tuple[str, ...] = ("xy_table", "independent", "two_link_arm")


@dataclass(frozen=True, slots=True, kw_only=True)
class AxisParams:
    """Physical parameters of one axis (SI; [N], [m] read [N m], [rad] if revolute).

    Examples
    --------
    >>> a = AxisParams.symmetric(coulomb=4.0, viscous=12.0)
    >>> a.coulomb_pos, a.coulomb_neg, a.viscous_neg
    (4.0, 4.0, 12.0)
    >>> AxisParams(mass=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: mass must be > 0 [kg], got -1.0
    """

    # rigid body
    mass: float = 3.0  # moving mass of this axis' slide, or link mass [kg]
    rotor_inertia: float = 0.3  # drive inertia reflected to the axis [kg or kg m^2]
    length: float = 0.0  # link length, arm only [m]
    com: float = 0.0  # joint to link centre of mass, arm only [m]
    link_inertia: float = 0.0  # link inertia about its centre of mass, arm only [kg m^2]
    # true friction, seed section 3.3 (coefficients >= 0)
    coulomb_pos: float = 4.0  # [N]
    coulomb_neg: float = 4.0  # [N]
    stribeck_pos: float = 0.0  # extra static friction decaying with speed [N]
    stribeck_neg: float = 0.0  # [N]
    stribeck_velocity: float = 0.01  # Stribeck velocity v_s [m/s]
    saturating_pos: float = 0.0  # viscous-like term saturating at this force [N]
    saturating_neg: float = 0.0  # [N]
    saturating_velocity: float = 0.1  # its velocity scale v_sat [m/s]
    sqrt_pos: float = 0.0  # [N (s/m)^0.5]
    sqrt_neg: float = 0.0  # [N (s/m)^0.5]
    viscous_pos: float = 12.0  # [N s/m]
    viscous_neg: float = 12.0  # [N s/m]
    # periodic disturbance, seed section 3.2
    periodic_sin_pos: float = 0.0  # [N]
    periodic_sin_neg: float = 0.0  # [N]
    periodic_cos_pos: float = 0.0  # [N]
    periodic_cos_neg: float = 0.0  # [N]
    spatial_frequency: float = (
        2.0 * math.pi / 0.12
    )  # w_p: one cycle per 0.12 m belt pulley turn [rad/m]
    # unmodelled effects (off by default)
    offset: float = 0.0  # constant force, e.g. a cable carrier or gravity on a tilt [N]
    periodic2_sin: float = 0.0  # second spatial frequency [N]
    periodic2_cos: float = 0.0  # [N]
    spatial_frequency_2: float = 0.0  # [rad/m]; 0 = off
    stiffness: float = math.inf  # transmission spring motor-load [N/m]; inf = rigid
    damping: float = 0.0  # transmission damper [N s/m]
    backlash: float = 0.0  # total free play in the transmission [m]
    actuator_lag: float = 0.0  # first-order time constant of the force [s]
    position_friction: float = 0.0  # extra Coulomb friction inside an interval [N]
    position_friction_start: float = 0.0  # that interval of the travel, start [m]
    position_friction_end: float = 0.0  # and end [m] (start <= q < end; empty if end <= start)
    coupling: float = 0.0  # force on this axis per unit velocity of another [N s/m]
    coupling_axis: float = 0.0  # index of that other axis (an integer) [-]
    force_limit: float = math.inf  # |f| saturation [N]
    # measurement realism
    encoder_resolution: float = 0.0  # position quantum [m]; 0 = exact
    force_noise: float = 0.0  # std of the force disturbance per control period [N]
    velocity_noise: float = 0.0  # std of the velocity measurement noise [m/s]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                msg = f"{f.name} must be a real number, got {type(value).__name__}"
                raise TypeError(msg)
            if math.isnan(value) or (math.isinf(value) and f.name not in _MAY_BE_INF):
                msg = f"{f.name} must be finite, got {value!r}"
                raise ValueError(msg)
        if self.mass <= 0:
            msg = f"mass must be > 0 [kg], got {self.mass!r}"
            raise ValueError(msg)
        for name in _NON_NEGATIVE:
            value = getattr(self, name)
            if value < 0:
                msg = f"{name} must be >= 0, got {value!r}"
                raise ValueError(msg)
        for name in ("stribeck_velocity", "saturating_velocity", "stiffness", "force_limit"):
            if getattr(self, name) <= 0:
                msg = f"{name} must be > 0, got {getattr(self, name)!r}"
                raise ValueError(msg)
        if math.isfinite(self.stiffness) and self.rotor_inertia <= 0:
            msg = (
                "rotor_inertia must be > 0 [kg] with a compliant transmission "
                f"(stiffness={self.stiffness!r}), got {self.rotor_inertia!r}"
            )
            raise ValueError(msg)
        if self.coupling_axis != int(self.coupling_axis):
            msg = f"coupling_axis must be an axis index (integer), got {self.coupling_axis!r}"
            raise ValueError(msg)
        if self.backlash > 0 and not math.isfinite(self.stiffness):
            msg = f"backlash={self.backlash!r} [m] needs a finite stiffness [N/m], got inf"
            raise ValueError(msg)

    @classmethod
    def symmetric(cls, **values: float) -> AxisParams:
        """Build with direction-independent values: ``coulomb=4`` sets both _pos and _neg."""
        expanded: dict[str, float] = {}
        for key, value in values.items():
            if key in SYMMETRIC_ALIASES:
                for target in SYMMETRIC_ALIASES[key]:
                    expanded[target] = value
            else:
                expanded[key] = value
        return cls(**expanded)

    @property
    def compliant(self) -> bool:
        """True when motor and load are coupled by a spring (a two-mass axis)."""
        return math.isfinite(self.stiffness)


AXIS_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(AxisParams))
_MAY_BE_INF = frozenset({"stiffness", "force_limit"})
_NON_NEGATIVE = tuple(
    n
    for n in AXIS_FIELDS
    if n not in {"mass", "offset", "spatial_frequency_2", "stiffness", "force_limit",
                 "position_friction_start", "position_friction_end", "coupling"}
    and not n.startswith(("periodic_", "periodic2_"))
)
# A name without _pos/_neg addresses both directions ("coulomb" -> coulomb_pos, coulomb_neg).
SYMMETRIC_ALIASES: dict[str, tuple[str, str]] = {
    n[: -len("_pos")]: (n, n[: -len("_pos")] + "_neg") for n in AXIS_FIELDS if n.endswith("_pos")
}


def resolve_parameter(name: str) -> tuple[str, ...]:
    """Axis fields addressed by `name` (a field or a symmetric alias).

    Examples
    --------
    >>> resolve_parameter("coulomb")
    ('coulomb_pos', 'coulomb_neg')
    >>> resolve_parameter("mass")
    ('mass',)
    """
    if name in SYMMETRIC_ALIASES:
        return SYMMETRIC_ALIASES[name]
    if name in AXIS_FIELDS:
        return (name,)
    known = sorted(set(AXIS_FIELDS) | set(SYMMETRIC_ALIASES))
    msg = f"unknown plant parameter {name!r}; known: {', '.join(known)}"
    raise ValueError(msg)


@dataclass(frozen=True, slots=True, kw_only=True)
class PlantParams:
    """A whole machine: mechanism, named axes and their physical parameters.

    Examples
    --------
    >>> p = xy_table()
    >>> p.axis_names, p.n_dof
    (('x', 'y'), 2)
    >>> p.axis("y").coulomb_pos
    4.0
    """

    mechanism: str = "xy_table"
    axis_names: tuple[str, ...] = ("x", "y")
    axes: tuple[AxisParams, ...] = (AxisParams(), AxisParams())
    gravity: float = 0.0  # along -y of the arm's plane [m/s^2]

    def __post_init__(self) -> None:
        if self.mechanism not in MECHANISMS:
            msg = f"mechanism must be one of {MECHANISMS}, got {self.mechanism!r}"
            raise ValueError(msg)
        if len(self.axis_names) != len(self.axes) or not self.axes:
            msg = (
                f"axis_names ({len(self.axis_names)}) and axes ({len(self.axes)}) "
                "must have the same, non-zero length"
            )
            raise ValueError(msg)
        if len(set(self.axis_names)) != len(self.axis_names):
            msg = f"axis_names must be unique, got {self.axis_names!r}"
            raise ValueError(msg)
        if any(not isinstance(a, AxisParams) for a in self.axes):
            msg = "axes must be AxisParams instances"
            raise TypeError(msg)
        if self.mechanism in ("xy_table", "two_link_arm") and len(self.axes) != 2:
            msg = f"a {self.mechanism} has 2 axes, got {len(self.axes)}"
            raise ValueError(msg)
        if self.mechanism == "two_link_arm":
            for name, a in zip(self.axis_names, self.axes, strict=True):
                if a.length <= 0 or not 0 <= a.com <= a.length:
                    msg = (
                        f"axis {name}: an arm link needs length > 0 [m] and "
                        f"0 <= com <= length, got length={a.length!r}, com={a.com!r}"
                    )
                    raise ValueError(msg)
        for name, a in zip(self.axis_names, self.axes, strict=True):
            j = int(a.coupling_axis)
            if not 0 <= j < len(self.axes):
                msg = (
                    f"axis {name}: coupling_axis must be an axis index in "
                    f"0..{len(self.axes) - 1} (its own index adds viscous friction), "
                    f"got {a.coupling_axis!r}"
                )
                raise ValueError(msg)
        if not math.isfinite(self.gravity):
            msg = f"gravity must be finite [m/s^2], got {self.gravity!r}"
            raise ValueError(msg)

    @property
    def n_dof(self) -> int:
        """Number of axes."""
        return len(self.axes)

    def axis(self, name: str) -> AxisParams:
        """Parameters of the axis called `name`."""
        try:
            return self.axes[self.axis_names.index(name)]
        except ValueError:
            msg = f"unknown axis {name!r}; the plant has axes {self.axis_names}"
            raise ValueError(msg) from None

    def with_axis(self, name: str, **changes: float) -> PlantParams:
        """A copy with fields (or symmetric aliases) of axis `name` changed."""
        self.axis(name)  # refuses an unknown axis with the list of known ones
        i = self.axis_names.index(name)
        expanded: dict[str, float] = {}
        for key, value in changes.items():
            for target in resolve_parameter(key):
                expanded[target] = value
        axes = list(self.axes)
        axes[i] = replace(axes[i], **expanded)
        return replace(self, axes=tuple(axes))

    def to_array(self) -> FloatArray:
        """Axis fields as an array of shape (n_fields, n_dof), rows in AXIS_FIELDS order."""
        return np.array([[getattr(a, n) for a in self.axes] for n in AXIS_FIELDS], dtype=float)


def xy_table(**overrides: float) -> PlantParams:
    """The XY-table of seed section 4.1 with the defaults of a 1 m x 1 m belt-driven table.

    Defaults (documented for reproducibility): gantry (x carriage with the y beam)
    10 kg, y slide with tool 3 kg, each driven by a belt on a 0.12 m-circumference
    pulley (radius 0.0191 m); the rotors reflect as 0.8 kg (x: 2.9e-4 kg m^2 motor)
    and 0.33 kg (y: 1.2e-4 kg m^2).
    Friction x: Coulomb 8 N, sqrt 4 N (s/m)^0.5, viscous 20 N s/m; y: 4 N, 2, 12.
    Periodic disturbance once per pulley turn (w_p = 2 pi / 0.12 m = 52.4 rad/m),
    amplitudes x (1.0, 0.5) N, y (0.6, -0.8) N: pulley eccentricity and belt tooth
    load. Everything else (Stribeck, compliance, noise, ...) off: this is the model-
    matched plant of the paper's simulations; pass ``overrides`` as
    ``<field>_<axis>=value`` (symmetric aliases allowed) to change it.

    Examples
    --------
    >>> xy_table(coulomb_y=6.0).axis("y").coulomb_neg
    6.0
    """
    x = AxisParams.symmetric(
        mass=10.0, rotor_inertia=0.8, coulomb=8.0, sqrt=4.0, viscous=20.0,
        periodic_sin=1.0, periodic_cos=0.5,
    )  # fmt: skip
    y = AxisParams.symmetric(
        mass=3.0, rotor_inertia=0.33, coulomb=4.0, sqrt=2.0, viscous=12.0,
        periodic_sin=0.6, periodic_cos=-0.8,
    )  # fmt: skip
    return with_overrides(
        PlantParams(mechanism="xy_table", axis_names=("x", "y"), axes=(x, y)), overrides
    )


def xy_table_realistic(**overrides: float) -> PlantParams:
    """The XY-table as a real one behaves: what the estimator's model leaves out.

    On top of :func:`xy_table`: friction with a Stribeck term (extra 40 % static
    friction decaying over 0.01 m/s) and a saturating viscous-like term (3 N / 2 N
    over 0.1 m/s) instead of the sqrt term; belt compliance 2e5 N/m with 40 N s/m
    damping (a resonance near 125 Hz, encoder on the motor side), a 1 um encoder,
    0.2 N force noise. Used for the paper's "experimental" Fig. 3, where the
    estimates converge from zero and a deterministic tracking error remains.
    """
    base = xy_table()
    out = base
    for name, a in zip(base.axis_names, base.axes, strict=True):
        out = out.with_axis(
            name,
            sqrt=0.0,
            stribeck=0.4 * a.coulomb_pos,
            stribeck_velocity=0.01,
            saturating=3.0 if name == "x" else 2.0,
            saturating_velocity=0.1,
            stiffness=2e5,
            damping=40.0,
            encoder_resolution=1e-6,
            force_noise=0.2,
        )
    return with_overrides(out, overrides)


def two_link_arm(**overrides: float) -> PlantParams:
    """A planar two-link arm (joints j1, j2) in a vertical plane, to show generality.

    Links of 0.4 m and 0.3 m, masses 4 kg and 2 kg, centres of mass at mid-link,
    uniform-rod inertias m l^2 / 12; reflected rotor inertias 0.05 and 0.02 kg m^2;
    friction j1: Coulomb 1.5 N m, viscous 2 N m s/rad; j2: 0.8, 1.0; a periodic
    disturbance at w_p = 4 rad/rad (a 4-lobe gear error) of 0.1 N m; g = 9.81 m/s^2.
    """
    j1 = AxisParams.symmetric(
        mass=4.0, rotor_inertia=0.05, length=0.4, com=0.2, link_inertia=4.0 * 0.4**2 / 12,
        coulomb=1.5, viscous=2.0, periodic_sin=0.1, spatial_frequency=4.0,
        stribeck_velocity=0.01, saturating_velocity=0.1,
    )  # fmt: skip
    j2 = AxisParams.symmetric(
        mass=2.0, rotor_inertia=0.02, length=0.3, com=0.15, link_inertia=2.0 * 0.3**2 / 12,
        coulomb=0.8, viscous=1.0, periodic_cos=0.1, spatial_frequency=4.0,
        stribeck_velocity=0.01, saturating_velocity=0.1,
    )  # fmt: skip
    arm = PlantParams(
        mechanism="two_link_arm", axis_names=("j1", "j2"), axes=(j1, j2), gravity=9.81
    )
    return with_overrides(arm, overrides)


def with_overrides(params: PlantParams, overrides: dict[str, float]) -> PlantParams:
    """A copy of `params` with ``<field>_<axis>`` overrides (symmetric aliases allowed).

    Examples
    --------
    >>> with_overrides(xy_table(), {"viscous_x": 25.0}).axis("x").viscous_neg
    25.0
    """
    for key, value in overrides.items():
        head, _, axis = key.rpartition("_")
        if not head or axis not in params.axis_names:
            msg = f"override {key!r} must be <parameter>_<axis> with axis in {params.axis_names}"
            raise ValueError(msg)
        params = params.with_axis(axis, **{head: value})
    return params


# --------------------------------------------------------------------------------------
# Dynamics on field arrays. `p` maps field name -> array broadcastable to (..., n_dof);
# these kernels are shared by the simulator (batched over runs) and the public wrappers.
# --------------------------------------------------------------------------------------
def _mass_matrix(
    mechanism: str, p: dict[str, FloatArray], q: FloatArray, gravity: float
) -> FloatArray:
    """M(q), shape (..., n_dof, n_dof), rotor inertias included (rigid transmission)."""
    m, b = p["mass"], p["rotor_inertia"]
    m, b = np.broadcast_arrays(m, b, q)[:2]
    if mechanism == "independent":
        return np.einsum("...i,ij->...ij", m + b, np.eye(m.shape[-1]))
    if mechanism == "xy_table":
        diag = np.stack((m[..., 0] + m[..., 1] + b[..., 0], m[..., 1] + b[..., 1]), axis=-1)
        return np.einsum("...i,ij->...ij", diag, np.eye(2))
    p1, p2, p3 = _arm_inertial(p)
    c2 = np.cos(q[..., 1])
    m11 = p1 + p2 + 2.0 * p3 * c2 + b[..., 0]
    m12 = p2 + p3 * c2
    m22 = p2 + b[..., 1]
    return np.stack((np.stack((m11, m12), -1), np.stack((m12, m22), -1)), -2)


def _arm_inertial(p: dict[str, FloatArray]) -> tuple[FloatArray, FloatArray, FloatArray]:
    m, lc, length, inertia = p["mass"], p["com"], p["length"], p["link_inertia"]
    p1 = inertia[..., 0] + m[..., 0] * lc[..., 0] ** 2 + m[..., 1] * length[..., 0] ** 2
    p2 = inertia[..., 1] + m[..., 1] * lc[..., 1] ** 2
    p3 = m[..., 1] * length[..., 0] * lc[..., 1]
    return p1, p2, p3


def _coriolis_gravity(
    mechanism: str, p: dict[str, FloatArray], q: FloatArray, dq: FloatArray, gravity: float
) -> FloatArray:
    """C(q, dq) dq + g_g(q), shape (..., n_dof)."""
    if mechanism != "two_link_arm":
        return np.zeros(np.broadcast_shapes(q.shape, dq.shape))
    _, _, p3 = _arm_inertial(p)
    h = p3 * np.sin(q[..., 1])
    dq1, dq2 = dq[..., 0], dq[..., 1]
    m, lc, length = p["mass"], p["com"], p["length"]
    p4 = (m[..., 0] * lc[..., 0] + m[..., 1] * length[..., 0]) * gravity
    p5 = m[..., 1] * lc[..., 1] * gravity
    c12 = np.cos(q[..., 0] + q[..., 1])
    tau1 = -h * (2.0 * dq1 * dq2 + dq2**2) + p4 * np.cos(q[..., 0]) + p5 * c12
    tau2 = h * dq1**2 + p5 * c12
    return np.stack((tau1, tau2), axis=-1)


def _pick(p: dict[str, FloatArray], name: str, positive: FloatArray) -> FloatArray:
    return np.where(positive, p[name + "_pos"], p[name + "_neg"])


def _sliding_friction(p: dict[str, FloatArray], dq: FloatArray) -> FloatArray:
    """The velocity-dependent friction beyond the static level, sgn(v)[F_sat(..) + ...]."""
    speed = np.abs(dq)
    pos = dq > 0
    magnitude = (
        _pick(p, "saturating", pos) * -np.expm1(-speed / p["saturating_velocity"])
        + _pick(p, "sqrt", pos) * np.sqrt(speed)
        + _pick(p, "viscous", pos) * speed
    )
    return np.sign(dq) * magnitude


def _static_friction(p: dict[str, FloatArray], dq: FloatArray, positive: bool) -> FloatArray:
    """Coulomb + Stribeck level F_c + F_s exp(-|v|/v_s) for one direction [N]."""
    side = "_pos" if positive else "_neg"
    return p["coulomb" + side] + p["stribeck" + side] * np.exp(-np.abs(dq) / p["stribeck_velocity"])


def _disturbance(p: dict[str, FloatArray], q: FloatArray, dq: FloatArray) -> FloatArray:
    """Position-periodic disturbance plus the unmodelled offset and second frequency."""
    pos = dq >= 0
    phase = p["spatial_frequency"] * q
    out = _pick(p, "periodic_sin", pos) * np.sin(phase) + _pick(p, "periodic_cos", pos) * np.cos(
        phase
    )
    phase2 = p["spatial_frequency_2"] * q
    return (
        out
        + p["periodic2_sin"] * np.sin(phase2)
        + p["periodic2_cos"] * np.cos(phase2)
        + p["offset"]
    )


def _position_friction_level(p: dict[str, FloatArray], q: FloatArray) -> FloatArray:
    """Extra Coulomb level inside the interval [start, end) of the travel [N]."""
    inside = (q >= p["position_friction_start"]) & (q < p["position_friction_end"])
    return np.where(inside, p["position_friction"], 0.0)


def _coupling_force(p: dict[str, FloatArray], dq: FloatArray) -> FloatArray:
    """Force on each axis from the velocity of its coupling axis, coupling * dq_j [N]."""
    coupling = np.broadcast_to(p["coupling"], dq.shape)
    if not np.any(coupling != 0):
        return np.zeros(dq.shape)
    j = np.broadcast_to(p["coupling_axis"], dq.shape).astype(np.intp)
    return coupling * np.take_along_axis(dq, j, axis=-1)


def field_dict(params: PlantParams) -> dict[str, FloatArray]:
    """Axis fields of `params` as {name: array (n_dof,)}."""
    arr = params.to_array()
    return {n: arr[i] for i, n in enumerate(AXIS_FIELDS)}


def friction_force(params: PlantParams, dq: FloatArray) -> FloatArray:
    """True friction force g_f(dq), shape (..., n_dof) [N]; zero at dq = 0.

    Examples
    --------
    >>> import numpy as np
    >>> p = xy_table()
    >>> friction_force(p, np.array([0.25, -0.25])).round(3)   # x: 8 + 4*0.5 + 20*0.25
    array([15., -8.])
    """
    dq = np.asarray(dq, dtype=float)
    p = field_dict(params)
    static = np.where(dq > 0, _static_friction(p, dq, True), _static_friction(p, dq, False))
    return np.sign(dq) * static + _sliding_friction(p, dq)


def inverse_dynamics(
    params: PlantParams, q: FloatArray, dq: FloatArray, ddq: FloatArray
) -> FloatArray:
    """Force f = M(q) ddq + C(q, dq) dq + g(q, dq) of the rigid machine, shape (..., n_dof).

    The transmission is taken as rigid (the quasi-static force a compliant axis needs
    on average); friction is zero at dq = 0 exactly.

    Parameters
    ----------
    params : PlantParams
    q, dq, ddq : ndarray, shape (..., n_dof)
        Position [m], velocity [m/s], acceleration [m/s^2] (rad on revolute axes).

    Examples
    --------
    >>> import numpy as np
    >>> p = xy_table(periodic_sin_x=0.0, periodic_cos_x=0.0, periodic_sin_y=0.0, periodic_cos_y=0.0)
    >>> inverse_dynamics(p, np.zeros(2), np.array([0.25, 0.0]), np.array([1.0, 1.0])).round(3)
    array([28.8 ,  3.33])
    """
    q, dq, ddq = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (q, dq, ddq)))
    if q.shape[-1:] != (params.n_dof,):
        msg = f"q must have shape (..., {params.n_dof}), got {q.shape}"
        raise ValueError(msg)
    p = field_dict(params)
    m = _mass_matrix(params.mechanism, p, q, params.gravity)
    return (
        np.einsum("...ij,...j->...i", m, ddq)
        + _coriolis_gravity(params.mechanism, p, q, dq, params.gravity)
        + friction_force(params, dq)
        + np.sign(dq) * _position_friction_level(p, q)
        + _coupling_force(p, dq)
        + _disturbance(p, q, dq)
    )


def mass_matrix(params: PlantParams, q: FloatArray) -> FloatArray:
    """Inertia matrix M(q), shape (..., n_dof, n_dof) [kg or kg m^2].

    Two-link arm: with p1 = I1 + m1 lc1^2 + m2 l1^2, p2 = I2 + m2 lc2^2, p3 = m2 l1 lc2,
    M = [[p1 + p2 + 2 p3 cos q2 + b1, p2 + p3 cos q2], [p2 + p3 cos q2, p2 + b2]];
    C(q, dq) dq = p3 sin q2 [-(2 dq1 dq2 + dq2^2), dq1^2]; g_g = [p4 cos q1 + p5 cos(q1+q2),
    p5 cos(q1+q2)] with p4 = (m1 lc1 + m2 l1) g, p5 = m2 lc2 g.

    Examples
    --------
    >>> import numpy as np
    >>> mass_matrix(xy_table(), np.zeros(2)).round(2)
    array([[13.8 ,  0.  ],
           [ 0.  ,  3.33]])
    """
    q = np.asarray(q, dtype=float)
    return _mass_matrix(params.mechanism, field_dict(params), q, params.gravity)


def kinetic_energy(params: PlantParams, q: FloatArray, dq: FloatArray) -> FloatArray:
    """Kinetic energy 0.5 dq^T M(q) dq of the rigid machine, shape (...) [J]."""
    m = mass_matrix(params, q)
    return 0.5 * np.einsum("...i,...ij,...j->...", dq, m, dq)


def potential_energy(params: PlantParams, q: FloatArray) -> FloatArray:
    """Gravitational potential energy, shape (...) [J] (zero for planar tables)."""
    q = np.asarray(q, dtype=float)
    if params.mechanism != "two_link_arm":
        return np.zeros(q.shape[:-1])
    a1, a2 = params.axes
    y1 = a1.com * np.sin(q[..., 0])
    y2 = a1.length * np.sin(q[..., 0]) + a2.com * np.sin(q[..., 0] + q[..., 1])
    return params.gravity * (a1.mass * y1 + a2.mass * y2)
