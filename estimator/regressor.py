"""The regressor Y of the merged model (seed eqs. 1-3): f = Y(q, dq, dq_r, ddq_r) theta.

The controller's model of the machine is linear in physically meaningful parameters
theta. For a mechanism M(q) ddq + C(q, dq) dq + g(q, dq) = f (seed eq. 1), with
g = g_g + g_f + g_d (gravity, friction, periodic disturbance), the Slotine-Li
control law needs

    Y(q, dq, dq_r, ddq_r) theta = M(q) ddq_r + C(q, dq) dq_r + g(q, dq)

and the identity ``regressor(q, dq, dq, ddq) @ theta`` = inverse-dynamics force
defines Y. The columns split in two blocks:

* mechanism columns (shared between axes): none for a ``cartesian`` mechanism (an
  XY-table or any set of independent linear or rotary axes), the base inertial
  parameters for the ``two_link_arm``;
* per-axis columns, block diagonal: ``inertia`` (cartesian only), the friction
  columns of :mod:`estimator.friction` and the periodic columns of
  :mod:`estimator.disturbance`.

Parameter labels are ``<name>_<axis>`` for per-axis parameters (``coulomb_y``,
``periodic_sin_x``) and the bare name for mechanism parameters (``link_coupling``);
the vector order is ``param_labels``.

Two-link arm (planar, joints j1 and j2, gravity along -y of the plane): with
c2 = cos q2, s2 = sin q2, c1 = cos q1, c12 = cos(q1 + q2),

    M = [[p1 + p2 + 2 p3 c2, p2 + p3 c2], [p2 + p3 c2, p2 + b2]]
    C = p3 s2 [[-dq2, -(dq1 + dq2)], [dq1, 0]]
    g_g = [p4 c1 + p5 c12, p5 c12]

with p1 = I1 + m1 lc1^2 + m2 l1^2 + b1 (``link_inertia_1``), p2 = I2 + m2 lc2^2
(``link_inertia_2``), p3 = m2 l1 lc2 (``link_coupling``), p4 = (m1 lc1 + m2 l1) g0
(``link_gravity_1``), p5 = m2 lc2 g0 (``link_gravity_2``) and b2 the reflected rotor
inertia of joint 2 (``rotor_inertia_2``); b1 cannot be told from p1 and is part of it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ._types import FloatArray
from .disturbance import PERIODIC_NAMES, PERIODIC_NAMES_DIRECTIONAL, periodic_columns_into
from .friction import (
    FRICTION_NAMES,
    FRICTION_NAMES_DIRECTIONAL,
    friction_columns_into,
    n_friction_columns,
)

MECHANISMS: tuple[str, ...] = ("cartesian", "two_link_arm")
ARM_PARAM_NAMES: tuple[str, ...] = (
    "link_inertia_1",
    "link_inertia_2",
    "link_coupling",
    "link_gravity_1",
    "link_gravity_2",
    "rotor_inertia_2",
)


@dataclass(frozen=True, kw_only=True)
class ModelStructure:
    """What the controller believes about the machine: which columns Y has.

    Parameters
    ----------
    mechanism : str
        ``"cartesian"`` (independent axes, each with its own ``inertia``; the
        XY-table of seed section 4.1) or ``"two_link_arm"``.
    axis_names : tuple of str
        One name per axis, used in parameter labels and recording columns.
    spatial_frequency : tuple of float
        w_p per axis [rad/m or rad/rad], > 0 (seed section 3.2).
    direction_dependent : bool
        Split friction and periodic coefficients into ``_pos`` / ``_neg``.
    periodic : bool
        Include the periodic-disturbance columns.
    v_eps : float
        Smooth-sign velocity scale [m/s or rad/s]; default 1e-3, well below the
        velocities of a working move and above encoder-derived velocity noise.

    Examples
    --------
    >>> s = ModelStructure()
    >>> s.param_labels[:6]
    ('inertia_x', 'coulomb_x', 'sqrt_x', 'viscous_x', 'periodic_sin_x', 'periodic_cos_x')
    >>> s.n_params
    12
    """

    mechanism: str = "cartesian"
    axis_names: tuple[str, ...] = ("x", "y")
    spatial_frequency: tuple[float, ...] = (50.0, 50.0)
    direction_dependent: bool = False
    periodic: bool = True
    v_eps: float = 1e-3

    def __post_init__(self) -> None:
        if self.mechanism not in MECHANISMS:
            msg = f"mechanism must be one of {MECHANISMS}, got {self.mechanism!r}"
            raise ValueError(msg)
        names = tuple(self.axis_names)
        if not names or any(not isinstance(n, str) or not n for n in names):
            msg = f"axis_names must be non-empty strings, got {self.axis_names!r}"
            raise ValueError(msg)
        if len(set(names)) != len(names):
            msg = f"axis_names must be unique, got {self.axis_names!r}"
            raise ValueError(msg)
        if self.mechanism == "two_link_arm" and len(names) != 2:
            msg = f"a two_link_arm has 2 axes, got axis_names {self.axis_names!r}"
            raise ValueError(msg)
        freq = tuple(float(w) for w in self.spatial_frequency)
        if len(freq) != len(names):
            msg = f"spatial_frequency must have one value per axis ({len(names)}), got {len(freq)}"
            raise ValueError(msg)
        if self.periodic and not all(np.isfinite(w) and w > 0 for w in freq):
            msg = f"spatial_frequency must be > 0 [rad/m or rad/rad], got {freq}"
            raise ValueError(msg)
        if not (np.isfinite(self.v_eps) and self.v_eps > 0):
            msg = f"v_eps must be > 0 [m/s or rad/s], got {self.v_eps!r}"
            raise ValueError(msg)
        object.__setattr__(self, "axis_names", names)
        object.__setattr__(self, "spatial_frequency", freq)

    # -- names -------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        """Number of axes."""
        return len(self.axis_names)

    @cached_property
    def mechanism_param_names(self) -> tuple[str, ...]:
        """Names of the mechanism (shared) parameters, in vector order."""
        return ARM_PARAM_NAMES if self.mechanism == "two_link_arm" else ()

    @cached_property
    def axis_param_names(self) -> tuple[str, ...]:
        """Names of the per-axis parameters, in their order inside an axis block."""
        inertia = ("inertia",) if self.mechanism == "cartesian" else ()
        if self.direction_dependent:
            friction, periodic = FRICTION_NAMES_DIRECTIONAL, PERIODIC_NAMES_DIRECTIONAL
        else:
            friction, periodic = FRICTION_NAMES, PERIODIC_NAMES
        return inertia + friction + (periodic if self.periodic else ())

    @cached_property
    def param_labels(self) -> tuple[str, ...]:
        """Labels of theta in vector order: mechanism, then axis by axis."""
        per_axis = tuple(f"{n}_{a}" for a in self.axis_names for n in self.axis_param_names)
        return self.mechanism_param_names + per_axis

    @cached_property
    def param_axes(self) -> tuple[str | None, ...]:
        """Axis of each parameter (None for mechanism parameters)."""
        n_axis = len(self.axis_param_names)
        return (None,) * len(self.mechanism_param_names) + tuple(
            a for a in self.axis_names for _ in range(n_axis)
        )

    @cached_property
    def param_names(self) -> tuple[str, ...]:
        """Parameter name of each entry of theta, without the axis suffix."""
        return self.mechanism_param_names + self.axis_param_names * self.n_dof

    @property
    def n_params(self) -> int:
        """Length of theta."""
        return len(self.param_labels)

    def index(self, name: str, axis: str | None = None) -> int:
        """Position of parameter `name` (of `axis`) in theta.

        Examples
        --------
        >>> ModelStructure().index("coulomb", "y")
        7
        """
        label = name if axis is None else f"{name}_{axis}"
        try:
            return self.param_labels.index(label)
        except ValueError:
            msg = f"parameter {label!r} is not in the model; it has {self.param_labels}"
            raise ValueError(msg) from None

    def theta_to_dict(self, theta: FloatArray) -> dict[str, float]:
        """theta (n_params,) as {label: value}."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self.n_params,):
            msg = f"theta must have shape ({self.n_params},), got {theta.shape}"
            raise ValueError(msg)
        return {k: float(v) for k, v in zip(self.param_labels, theta, strict=True)}

    def theta_from_dict(self, values: dict[str, float], *, default: float = 0.0) -> FloatArray:
        """theta (n_params,) from {label: value}; unknown labels are refused."""
        unknown = sorted(set(values) - set(self.param_labels))
        if unknown:
            msg = f"unknown parameter label(s) {unknown}; the model has {self.param_labels}"
            raise ValueError(msg)
        return np.array([float(values.get(k, default)) for k in self.param_labels])

    # -- columns -----------------------------------------------------------------
    def axis_columns_into(
        self, q: FloatArray, dq: FloatArray, ddq_r: FloatArray, out: FloatArray
    ) -> None:
        """Write the per-axis block feature-first: out[k] (shape of `q`) is column k.

        `out` has shape (n_axis_params, ..., n_dof); the controller keeps one such
        buffer so that no arrays are stacked per control period.
        """
        k = 0
        if self.mechanism == "cartesian":
            out[0] = ddq_r
            k = 1
        n_fric = n_friction_columns(self.direction_dependent)
        friction_columns_into(
            dq, self.v_eps, out[k : k + n_fric], directional=self.direction_dependent
        )
        k += n_fric
        if self.periodic:
            periodic_columns_into(
                q, dq, self._frequency, self.v_eps, out[k:], directional=self.direction_dependent
            )

    @cached_property
    def _frequency(self) -> FloatArray:
        return np.asarray(self.spatial_frequency, dtype=np.float64)

    def axis_columns(self, q: FloatArray, dq: FloatArray, ddq_r: FloatArray) -> FloatArray:
        """Per-axis block of Y, shape (..., n_dof, n_axis_params).

        Row i holds the columns of axis i's own parameters; the full Y places them on
        the block diagonal. The friction and periodic columns use the measured
        velocity `dq` (the paper's g(q, dq)); the inertia column uses ddq_r.
        """
        q, dq, ddq_r = np.broadcast_arrays(
            *(np.asarray(a, dtype=np.float64) for a in (q, dq, ddq_r))
        )
        out = np.empty((len(self.axis_param_names), *q.shape))
        self.axis_columns_into(q, dq, ddq_r, out)
        return np.moveaxis(out, 0, -1)

    def mechanism_columns(
        self, q: FloatArray, dq: FloatArray, dq_r: FloatArray, ddq_r: FloatArray
    ) -> FloatArray:
        """Mechanism block of Y, shape (..., n_dof, n_mechanism_params)."""
        if self.mechanism == "cartesian":
            return np.zeros((*q.shape, 0))
        q2 = q[..., 1]
        c2, s2 = np.cos(q2), np.sin(q2)
        c1, c12 = np.cos(q[..., 0]), np.cos(q[..., 0] + q2)
        dq1, dq2 = dq[..., 0], dq[..., 1]
        r1, r2 = dq_r[..., 0], dq_r[..., 1]
        a1, a2 = ddq_r[..., 0], ddq_r[..., 1]
        zero = np.zeros_like(a1)
        row1 = (a1, a1 + a2, c2 * (2 * a1 + a2) - s2 * (dq2 * r1 + (dq1 + dq2) * r2), c1, c12, zero)
        row2 = (zero, a1 + a2, c2 * a1 + s2 * dq1 * r1, zero, c12, a2)
        return np.stack((np.stack(row1, axis=-1), np.stack(row2, axis=-1)), axis=-2)

    def regressor(
        self, q: FloatArray, dq: FloatArray, dq_r: FloatArray, ddq_r: FloatArray
    ) -> FloatArray:
        """Full regressor Y, shape (..., n_dof, n_params), for inputs (..., n_dof).

        Parameters
        ----------
        q, dq : ndarray, shape (..., n_dof)
            Position [m or rad] and velocity [m/s or rad/s].
        dq_r, ddq_r : ndarray, shape (..., n_dof)
            Reference velocity and acceleration of Slotine-Li (dq_r = dq_d + lam e);
            pass dq and ddq for inverse dynamics.

        Examples
        --------
        >>> import numpy as np
        >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(50.0,))
        >>> Y = s.regressor(np.zeros(1), np.array([0.1]), np.array([0.1]), np.array([2.0]))
        >>> Y.shape
        (1, 6)
        >>> float(Y[0] @ np.array([5.0, 4.0, 0.0, 10.0, 0.0, 1.0]))  # 5*2 + 4 + 10*0.1 + 1
        16.0
        """
        q, dq, dq_r, ddq_r = np.broadcast_arrays(
            *(np.asarray(a, dtype=np.float64) for a in (q, dq, dq_r, ddq_r))
        )
        if q.shape[-1:] != (self.n_dof,):
            msg = f"q must have shape (..., {self.n_dof}), got {q.shape}"
            raise ValueError(msg)
        mech = self.mechanism_columns(q, dq, dq_r, ddq_r)
        axis = self.axis_columns(q, dq, ddq_r)
        n_mech, n_axis = mech.shape[-1], axis.shape[-1]
        y = np.zeros((*q.shape, self.n_params))
        y[..., :n_mech] = mech
        for i in range(self.n_dof):  # loop over axes (2-6), not samples
            start = n_mech + i * n_axis
            y[..., i, start : start + n_axis] = axis[..., i, :]
        return y
