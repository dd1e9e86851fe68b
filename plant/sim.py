"""Closed-loop simulation of a batch of runs, vectorized over runs.

:class:`PlantSim` holds the state of ``n_runs`` copies of a machine (each with its own
faults, noise and initial state) as arrays of shape (n_runs, n_dof), so that a
fault-injection campaign is one loop over time, not a loop over runs.

Time discretization
-------------------
The controller runs at a fixed period ``dt`` (default 1 ms, 1 kHz); its force is held
constant over the period (zero-order hold). The plant is integrated with
``n_substeps`` sub-steps of h = dt / n_substeps by semi-implicit (symplectic) Euler,

    v+ = v + h M^-1 (u - C v - g_g - g_sliding(v) - g_d(q, v)) - h M^-1 F_static
    q+ = q + h v+

where the Coulomb + Stribeck static friction F_static is treated implicitly as a
set-valued force (the time-stepping scheme of Moreau and Jean): per axis, with the
friction-free velocity v* and the threshold c = h (M^-1)_ii F_static,

    v+ = v* - clip(v*, -c_neg, c_pos)

which sticks exactly (v+ = 0) when the applied force cannot overcome static friction,
and never chatters, whatever h. For the XY-table (M diagonal) this is exact. For the
coupled arm the rule is applied per axis with (M^-1)_ii to find each axis' friction
force, which then acts through the full M^-1: exact while the axes slide, a Jacobi
approximation of the stick condition when one axis sticks while the other moves.
Velocity-dependent friction beyond the static level is explicit, which needs
h F_v / m < 1 (checked). A compliant transmission splits an axis into a motor
inertia b and the load: b dv_m = f - F_t, with the transmission force
F_t = k dz(theta - q, backlash) + c (v_m - v) (dz: dead zone of the backlash), also
integrated symplectically, which needs h omega < 1 for its resonance omega (checked; the
error names the number of sub-steps needed). Actuator lag is integrated exactly (first
order hold over a sub-step). Symplectic Euler keeps the energy of a frictionless,
unforced machine bounded (no drift); the tests state the tolerance.

Measurements are taken at the start of each control period: the encoder on the motor
side (``encoder_resolution`` quantizes it; the velocity is then the backward
difference of encoder positions, as a servo drive computes it) and the velocity with
``velocity_noise``. ``force_noise`` is a white disturbance force drawn once per control
period. Randomness comes from one seeded numpy Generator per simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ._types import FloatArray
from .faults import Fault, FaultSchedule, apply_faults
from .model import (
    AXIS_FIELDS,
    PlantParams,
    _arm_inertial,
    _coriolis_gravity,
)
from .recording import Samples

_FIELD = {n: i for i, n in enumerate(AXIS_FIELDS)}
# A velocity beyond this is taken as numerical divergence [m/s or rad/s].
_V_DIVERGED = 1e3


class SimulationDiverged(RuntimeError):
    """The closed loop blew up; the message names the time, run and axis."""


@dataclass(frozen=True, slots=True, eq=False)
class Measurement:
    """What the controller sees at time t: encoder position and velocity, (n_runs, n_dof)."""

    t: float
    q: FloatArray
    dq: FloatArray


class Controller(Protocol):
    """Anything with the controller's step signature (returns an object with `.f`)."""

    def step(
        self,
        t: float,
        q: FloatArray,
        dq: FloatArray,
        q_d: FloatArray,
        dq_d: FloatArray,
        ddq_d: FloatArray,
    ) -> object: ...


class Trajectory(Protocol):
    """Anything with ``n_dof`` and ``sample(t) -> (q_d, dq_d, ddq_d)``."""

    @property
    def n_dof(self) -> int: ...

    def sample(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]: ...


def _as_faults_per_run(
    faults: Sequence[Fault] | Sequence[Sequence[Fault]], n_runs: int
) -> list[list[Fault]]:
    faults = list(faults)
    if not faults:
        return [[] for _ in range(n_runs)]
    if all(not isinstance(f, list | tuple) for f in faults):  # one list for every run
        return [list(faults) for _ in range(n_runs)]
    if len(faults) != n_runs:
        msg = f"faults must be one sequence per run ({n_runs}), got {len(faults)}"
        raise ValueError(msg)
    return [list(f) for f in faults]


class PlantSim:
    """A batch of `n_runs` machines stepped together at control period `dt`.

    Parameters
    ----------
    params : PlantParams or sequence of PlantParams
        One machine for every run, or one per run (same mechanism and axes; an axis
        must be compliant in all runs or in none).
    n_runs : int, optional
        Number of runs when `params` is a single PlantParams (default 1).
    dt : float
        Control period [s], default 1e-3.
    n_substeps : int
        Integration sub-steps per control period, default 2 (h = 0.5 ms: the
        dynamics test shows this is within 0.1 % of a 32-sub-step reference on the
        paper's circle; compliant plants need more, and the error says how many).
    faults : sequence of faults, or one sequence per run
    q0, dq0 : array_like, shape (n_dof,) or (n_runs, n_dof), optional
        Initial position [m] and velocity [m/s] (motor and load alike); default 0.
    seed : int, optional
        Seed of the measurement and force noise.

    Examples
    --------
    >>> from plant.model import xy_table
    >>> sim = PlantSim(xy_table(), n_runs=3, q0=[0.5, 0.5])
    >>> for _ in range(10):
    ...     m = sim.measure()
    ...     sim.advance(np.full((3, 2), 20.0))   # 20 N on both axes, above static friction
    >>> sim.t, bool(np.all(sim.measure().dq > 0))
    (0.01, True)
    """

    def __init__(
        self,
        params: PlantParams | Sequence[PlantParams],
        *,
        n_runs: int | None = None,
        dt: float = 1e-3,
        n_substeps: int = 2,
        faults: Sequence[Fault] | Sequence[Sequence[Fault]] = (),
        q0: FloatArray | Sequence[float] | None = None,
        dq0: FloatArray | Sequence[float] | None = None,
        seed: int | None = None,
    ) -> None:
        if isinstance(params, PlantParams):
            n = 1 if n_runs is None else int(n_runs)
            runs = [params] * n
        else:
            runs = list(params)
            if n_runs is not None and n_runs != len(runs):
                msg = f"n_runs={n_runs} disagrees with {len(runs)} PlantParams given"
                raise ValueError(msg)
        if not runs or len(runs) < 1:
            msg = "n_runs must be >= 1"
            raise ValueError(msg)
        first = runs[0]
        for i, p in enumerate(runs):
            if not isinstance(p, PlantParams):
                msg = f"params[{i}] must be PlantParams, got {type(p).__name__}"
                raise TypeError(msg)
            if (p.mechanism, p.axis_names, p.gravity) != (
                first.mechanism,
                first.axis_names,
                first.gravity,
            ):
                msg = f"params[{i}] has another mechanism, axes or gravity than params[0]"
                raise ValueError(msg)
            if tuple(a.compliant for a in p.axes) != tuple(a.compliant for a in first.axes):
                msg = f"params[{i}]: each axis must be compliant in all runs or in none"
                raise ValueError(msg)
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            msg = f"dt must be > 0 [s], got {dt!r}"
            raise ValueError(msg)
        if not (isinstance(n_substeps, int) and n_substeps >= 1):
            msg = f"n_substeps must be an integer >= 1, got {n_substeps!r}"
            raise ValueError(msg)
        self.params = tuple(runs)
        self.mechanism = first.mechanism
        self.axis_names = first.axis_names
        self.gravity = float(first.gravity)
        self.n_runs = len(runs)
        self.n_dof = first.n_dof
        self.dt = float(dt)
        self.n_substeps = n_substeps
        self.h = self.dt / n_substeps
        self.faults = tuple(tuple(f) for f in _as_faults_per_run(faults, self.n_runs))
        self._schedule = FaultSchedule(self.faults, self.axis_names)
        # Field arrays (n_fields, n_runs, n_dof), stored with the runs innermost in memory
        # (n_fields, n_dof, n_runs): per-axis values then broadcast along the long runs
        # axis, about 2.5x faster in numpy than along a trailing axis of length n_dof.
        # All state arrays are Fortran-ordered (n_runs, n_dof) for the same reason.
        self._base = np.stack([p.to_array() for p in runs], axis=2).transpose(0, 2, 1)
        self._schedule.validate(self._base, 0.0)
        self._compliant = np.array([a.compliant for a in first.axes], dtype=bool)
        self._rng = np.random.default_rng(seed)
        shape = (self.n_runs, self.n_dof)
        self._q = np.asfortranarray(
            np.broadcast_to(np.asarray(0.0 if q0 is None else q0, dtype=float), shape)
        )
        self._v = np.asfortranarray(
            np.broadcast_to(np.asarray(0.0 if dq0 is None else dq0, dtype=float), shape)
        )
        for name, arr in (("q0", self._q), ("dq0", self._v)):
            if not np.all(np.isfinite(arr)):
                msg = f"{name} must be finite"
                raise ValueError(msg)
        self._theta = np.copy(self._q)  # motor-side position
        self._v_m = np.copy(self._v)  # motor-side velocity
        self._f_app = np.zeros(shape, order="F")  # force acting after the actuator lag [N]
        self._q_meas_prev: FloatArray | None = None
        self._k = 0  # control periods done
        self._set_fields(self._schedule.apply(self._base, 0.0))
        self._check_step()
        self._checked_until = 0.0  # the sub-step limits hold for the fields up to this time

    # -- parameters ------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self._k * self.dt

    def true_params(self, run: int = 0) -> PlantParams:
        """The current, fault-modified parameters of `run` (for tests and scoring)."""
        return apply_faults(self.params[run], self.faults[run], self.t)

    # Derived quantities by the fields they depend on, so that a fault that changes a few
    # fields refreshes only what depends on them (a wear ramp changes fields every period).
    _DIRECTIONAL = (
        "coulomb",
        "stribeck",
        "saturating",
        "sqrt",
        "viscous",
        "periodic_sin",
        "periodic_cos",
    )
    _MASS_FIELDS = frozenset({"mass", "rotor_inertia", "length", "com", "link_inertia"})
    _FLAG_FIELDS = frozenset(
        n
        for n in AXIS_FIELDS
        if n.startswith(("stribeck", "saturating", "sqrt", "periodic"))
        or n in ("offset", "actuator_lag", "force_limit", "force_noise", "velocity_noise")
        or n in ("encoder_resolution", "backlash")
        or n.startswith(("position_friction", "coupling"))
    )
    # fields the sub-step limits of _check_step depend on
    _STEP_FIELDS = _MASS_FIELDS | frozenset(
        n
        for n in AXIS_FIELDS
        if n.startswith(("viscous", "saturating")) or n in ("stiffness", "damping")
    )

    def _set_fields(self, fields: FloatArray) -> None:
        """Take `fields` (n_fields, n_runs, n_dof) as the current parameters."""
        self._fields = fields
        self._p = {n: fields[i] for i, n in enumerate(AXIS_FIELDS)}
        self._dir_groups: dict[str, bool] = {}
        self._refresh(frozenset(AXIS_FIELDS))

    def _refresh(self, names: frozenset[str]) -> None:
        """Recompute what depends on the fields `names` (after they changed in place)."""
        p = self._p
        for group in self._DIRECTIONAL:
            if group + "_pos" in names or group + "_neg" in names:
                self._dir_groups[group] = bool(np.any(p[group + "_pos"] != p[group + "_neg"]))
        self._directional = any(self._dir_groups.values())
        if names & self._FLAG_FIELDS:
            self._set_flags()
        if names & self._MASS_FIELDS:
            self._set_masses()
        if any(n.startswith("periodic_") for n in names):
            self._periodic_amp = [
                np.hypot(p["periodic_sin" + d], p["periodic_cos" + d]) for d in ("_pos", "_neg")
            ]
            self._periodic_shift = [
                np.arctan2(p["periodic_cos" + d], p["periodic_sin" + d]) for d in ("_pos", "_neg")
            ]
        if "actuator_lag" in names:
            lag = p["actuator_lag"]
            self._lag_alpha = np.where(
                lag > 0, -np.expm1(-self.h / np.where(lag > 0, lag, 1.0)), 1.0
            )
        if "stiffness" in names:
            self._stiff = np.where(
                self._compliant, np.where(np.isfinite(p["stiffness"]), p["stiffness"], 0.0), 0.0
            )
        if "backlash" in names:
            self._half_gap = 0.5 * p["backlash"]

    def _set_flags(self) -> None:
        p = self._p

        def nonzero(*names: str) -> bool:
            return any(bool(np.any(p[n] != 0)) for n in names)

        self._has = {n: nonzero(n + "_pos", n + "_neg") for n in ("stribeck", "saturating", "sqrt")}
        self._has["periodic"] = nonzero(
            "periodic_sin_pos", "periodic_sin_neg", "periodic_cos_pos", "periodic_cos_neg"
        )
        self._has["periodic2"] = nonzero("periodic2_sin", "periodic2_cos")
        self._has["offset"] = nonzero("offset")
        self._has["position_friction"] = nonzero("position_friction")
        self._has["coupling"] = nonzero("coupling")
        if self._has["coupling"]:
            self._coupling_index = p["coupling_axis"].astype(np.intp)
        self._has["lag"] = bool(np.any(p["actuator_lag"] > 0))
        self._has["limit"] = bool(np.any(np.isfinite(p["force_limit"])))
        self._has["force_noise"] = bool(np.any(p["force_noise"] > 0))
        self._has["velocity_noise"] = bool(np.any(p["velocity_noise"] > 0))
        self._has["encoder"] = bool(np.any(p["encoder_resolution"] > 0))
        self._has["backlash"] = bool(np.any(p["backlash"] > 0))
        self._any_compliant = bool(self._compliant.any())

    def _set_masses(self) -> None:
        p = self._p
        b = p["rotor_inertia"]
        m = p["mass"]
        # load-side mass matrix: mechanism, plus the rotor where the transmission is rigid
        b_rigid = np.where(~self._compliant, b, 0.0)
        self._diagonal = self.mechanism != "two_link_arm"
        if self.mechanism == "xy_table":
            m_load = np.copy(m)
            m_load[:, 0] += m[:, 1]
            m_load += b_rigid
        elif self.mechanism == "independent":
            m_load = m + b_rigid
        else:
            m_load = None
            self._arm_p = _arm_inertial(p)
            self._b_rigid = b_rigid
        if m_load is not None:
            self._h_inv_m = self.h / m_load
        self._m_load_diag = m_load
        self._h_inv_b = np.where(self._compliant, self.h / np.where(b > 0, b, 1.0), 0.0)

    def _check_step(self) -> None:
        """Refuse a sub-step too long for the explicit parts of the integrator."""
        p = self._p
        if self._diagonal:
            m_eff = self._m_load_diag
        else:
            p1, p2, p3 = self._arm_p
            # smallest eigenvalue bound of M over q: the diagonal at cos q2 = -1 is conservative
            m_eff = np.stack(
                (p1 + p2 - 2 * np.abs(p3) + self._b_rigid[:, 0], p2 + self._b_rigid[:, 1]), -1
            )
            m_eff = np.maximum(m_eff, 1e-12)
        slope = (
            np.maximum(p["viscous_pos"], p["viscous_neg"])
            + np.maximum(p["saturating_pos"], p["saturating_neg"]) / p["saturating_velocity"]
        )
        ratio = self.h * slope / m_eff
        if np.any(ratio >= 1.0):
            run, axis = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            limit = float((m_eff / slope)[run, axis])
            msg = (
                f"sub-step h = dt / n_substeps = {self.h:.3g} s is too long for the viscous "
                f"friction of axis {self.axis_names[axis]!r} (run {run}): "
                f"h must be < m / F_v = {limit:.3g} s"
            )
            raise ValueError(msg)
        if self._any_compliant:
            b = p["rotor_inertia"]
            inv = 1.0 / np.where(b > 0, b, np.inf) + 1.0 / m_eff
            omega = np.sqrt(self._stiff * inv)
            damp = self.h * p["damping"] * inv
            worst = np.maximum(self.h * omega, damp)
            if np.any(worst >= 1.0):
                run, axis = np.unravel_index(int(np.argmax(worst)), worst.shape)
                h_max = 1.0 / max(
                    float(omega[run, axis]), float(p["damping"][run, axis] * inv[run, axis])
                )
                need = math.ceil(self.dt / h_max) + 1
                msg = (
                    f"sub-step h = {self.h:.3g} s is too long for the transmission of axis "
                    f"{self.axis_names[axis]!r} (run {run}, resonance "
                    f"{omega[run, axis] / (2 * math.pi):.4g} Hz): "
                    f"h must be < {h_max:.3g} s, i.e. n_substeps >= {need} at dt = {self.dt:g} s"
                )
                raise ValueError(msg)

    # -- stepping ----------------------------------------------------------------------
    def measure(self) -> Measurement:
        """Encoder position and velocity now, each (n_runs, n_dof) (fresh arrays)."""
        p = self._p
        q = np.copy(self._theta)
        dq = np.copy(self._v_m)
        if self._has["encoder"]:
            res = p["encoder_resolution"]
            quantized = np.where(res > 0, np.round(q / np.where(res > 0, res, 1.0)) * res, q)
            prev = self._q_meas_prev
            if prev is not None:
                dq = np.where(res > 0, (quantized - prev) / self.dt, dq)
            self._q_meas_prev = quantized
            q = quantized
        if self._has["velocity_noise"]:
            dq = dq + p["velocity_noise"] * self._noise()
        return Measurement(self.t, q, dq)

    def advance(self, f: FloatArray) -> None:
        """Apply force `f` (n_runs, n_dof) [N] for one control period (zero-order hold)."""
        f = np.asarray(f, dtype=float)
        if f.shape != (self.n_runs, self.n_dof):
            f = np.broadcast_to(f, (self.n_runs, self.n_dof))
        p = self._p
        if self._has["limit"]:
            f = np.clip(f, -p["force_limit"], p["force_limit"])
        if self._has["force_noise"]:
            f = f + p["force_noise"] * self._noise()
        for _ in range(self.n_substeps):
            if self._has["lag"]:
                self._f_app += self._lag_alpha * (f - self._f_app)
                f_now = self._f_app
            else:
                f_now = f
            self._substep(f_now)
        self._k += 1
        if not self._schedule.empty and self._schedule.changed(self.t):
            # in place: the views in self._p stay valid, only dependent terms are redone
            self._schedule.apply_into(self._base, self.t, self._fields)
            touched = self._schedule.fields_touched
            self._refresh(touched)
            if self.t > self._checked_until and touched & self._STEP_FIELDS:
                self._check_step()
        self._check_finite()

    def _noise(self) -> FloatArray:
        """Standard normal draws, (n_runs, n_dof), Fortran-ordered like the state."""
        return self._rng.standard_normal((self.n_dof, self.n_runs)).T

    def _check_finite(self) -> None:
        v = self._v
        if np.abs(v).max() < _V_DIVERGED:  # False for NaN too
            return
        bad = ~np.isfinite(v) | (np.abs(np.nan_to_num(v, nan=np.inf)) >= _V_DIVERGED)
        run, axis = (int(i) for i in np.argwhere(bad)[0])
        msg = (
            f"simulation diverged at t = {self.t:.6g} s in run {run}, "
            f"axis {self.axis_names[axis]!r} "
            f"(velocity {v[run, axis]!r}); lower the gains or dt, or raise n_substeps"
        )
        raise SimulationDiverged(msg)

    def _substep(self, f: FloatArray) -> None:
        p, h, q, v = self._p, self.h, self._q, self._v
        # generalized forces other than static friction, at the current state
        if self._directional:
            pos = v > 0
            pick = lambda n: np.where(pos, p[n + "_pos"], p[n + "_neg"])  # noqa: E731
        else:
            pick = lambda n: p[n + "_pos"]  # noqa: E731
        load = pick("viscous") * v  # sgn(v) F_v |v| = F_v v
        if self._has["sqrt"] or self._has["saturating"]:
            speed = np.abs(v)
            if self._has["sqrt"]:
                load += pick("sqrt") * np.copysign(np.sqrt(speed), v)
            if self._has["saturating"]:
                # capped so that exp never underflows (numpy's SIMD exp is slow there)
                # sgn(v) F_sat (1 - exp(-|v| / v_sat))
                rise = -np.expm1(-np.minimum(speed / p["saturating_velocity"], 40.0))
                load += pick("saturating") * np.copysign(rise, v)
        if self._has["periodic"]:
            # A_sin sin(w q) + A_cos cos(w q) = R sin(w q + psi): one sine per sub-step
            amp, shift = self._periodic_amp, self._periodic_shift
            if self._directional:
                pos_q = v >= 0
                amp = np.where(pos_q, amp[0], amp[1])
                shift = np.where(pos_q, shift[0], shift[1])
            else:
                amp, shift = amp[0], shift[0]
            load += amp * np.sin(p["spatial_frequency"] * q + shift)
        if self._has["periodic2"]:
            phase2 = p["spatial_frequency_2"] * q
            load += p["periodic2_sin"] * np.sin(phase2) + p["periodic2_cos"] * np.cos(phase2)
        if self._has["offset"]:
            load += p["offset"]
        if self._has["coupling"]:
            # coupling * dq_j, j = coupling_axis of each axis
            load += p["coupling"] * np.take_along_axis(v, self._coupling_index, axis=1)
        if self.mechanism == "two_link_arm":
            load += _coriolis_gravity(self.mechanism, p, q, v, self.gravity)
        # force delivered to the load: the motor force, or the transmission force
        if self._any_compliant:
            stretch = self._theta - q
            if self._has["backlash"]:
                gap = self._half_gap
                stretch = stretch - np.clip(stretch, -gap, gap)
            f_t = self._stiff * stretch + p["damping"] * (self._v_m - v)
            drive = np.where(self._compliant, f_t, f)
            # motor side: b dv_m = f - F_t (symplectic: velocity first, then position)
            self._v_m = np.where(self._compliant, self._v_m + self._h_inv_b * (f - f_t), 0.0)
        else:
            drive = f
        # static friction level per direction, F_c + F_s exp(-|v| / v_s)
        fs_pos, fs_neg = p["coulomb_pos"], p["coulomb_neg"]
        if self._has["stribeck"]:
            decay = np.exp(-np.minimum(np.abs(v) / p["stribeck_velocity"], 40.0))
            fs_pos = fs_pos + p["stribeck_pos"] * decay
            fs_neg = fs_neg + p["stribeck_neg"] * decay
        if self._has["position_friction"]:
            # more Coulomb friction inside [start, end) of the travel (load position)
            inside = (q >= p["position_friction_start"]) & (q < p["position_friction_end"])
            extra = np.where(inside, p["position_friction"], 0.0)
            fs_pos = fs_pos + extra
            fs_neg = fs_neg + extra
        # v* = v + h M^-1 (drive - load);  v+ = v* - clip(v*, -h Minv_ii Fs_neg, h Minv_ii Fs_pos)
        if self._diagonal:
            h_inv_m = self._h_inv_m
            v_free = v + h_inv_m * (drive - load)
            v_new = v_free - np.minimum(np.maximum(v_free, -h_inv_m * fs_neg), h_inv_m * fs_pos)
        else:
            # Coupled axes: the per-axis rule gives each axis' friction force (exactly +-F_s
            # while sliding), which then acts through the full M^-1 on both axes.
            minv, v_free = self._arm_free_velocity(q, v, drive - load)
            h_inv_diag = np.stack((minv[0], minv[2]), axis=-1)
            impulse = (
                np.minimum(np.maximum(v_free, -h_inv_diag * fs_neg), h_inv_diag * fs_pos)
                / h_inv_diag
            )
            v_new = np.copy(v_free)
            v_new[:, 0] -= minv[0] * impulse[:, 0] + minv[1] * impulse[:, 1]
            v_new[:, 1] -= minv[1] * impulse[:, 0] + minv[2] * impulse[:, 1]
        self._q = q + h * v_new
        self._v = v_new
        if self._any_compliant:
            self._theta = np.where(self._compliant, self._theta + h * self._v_m, self._q)
            self._v_m = np.where(self._compliant, self._v_m, v_new)
        else:
            self._theta = self._q
            self._v_m = v_new

    def _arm_free_velocity(
        self, q: FloatArray, v: FloatArray, force: FloatArray
    ) -> tuple[tuple[FloatArray, ...], FloatArray]:
        """h M^-1 as its entries (h m11^-1, h m12^-1, h m22^-1), and v + h M^-1 force (arm)."""
        p1, p2, p3 = self._arm_p
        c2 = np.cos(q[:, 1])
        m11 = p1 + p2 + 2.0 * p3 * c2 + self._b_rigid[:, 0]
        m12 = p2 + p3 * c2
        m22 = p2 + self._b_rigid[:, 1]
        h_det = self.h / (m11 * m22 - m12 * m12)
        minv = (h_det * m22, -h_det * m12, h_det * m11)
        v_free = np.copy(v)
        v_free[:, 0] += minv[0] * force[:, 0] + minv[1] * force[:, 1]
        v_free[:, 1] += minv[1] * force[:, 0] + minv[2] * force[:, 1]
        return minv, v_free

    def validate_faults(self, t_final: float) -> None:
        """Refuse faults that leave a parameter's physical range, or make the sub-step
        unstable, before `t_final` [s].

        Both are checked at the schedule's breakpoints (t_start, t_end, t_final): wear is
        monotone and abrupt or intermittent faults are piecewise constant, so the extremes
        lie there; the simulator then need not re-check the step while it runs.
        """
        self._schedule.validate(self._base, t_final)
        if self._schedule.empty or not self._schedule.fields_touched & self._STEP_FIELDS:
            self._checked_until = max(self._checked_until, t_final)
            return
        current = self._fields
        for t in self._schedule.breakpoints(self.t, t_final):
            self._set_fields(self._schedule.apply(self._base, t))
            self._check_step()
        self._set_fields(current)
        self._checked_until = max(self._checked_until, t_final)

    # -- state access for tests ---------------------------------------------------------
    @property
    def state(self) -> dict[str, FloatArray]:
        """Copies of the load and motor state, each (n_runs, n_dof)."""
        return {
            "q": np.copy(self._q),
            "dq": np.copy(self._v),
            "q_motor": np.copy(self._theta),
            "dq_motor": np.copy(self._v_m),
        }


@dataclass(frozen=True, eq=False, kw_only=True)
class SimResult:
    """Logged signals of a batch simulation.

    Shapes: t (n_samples,); q, v, f, q_ref (n_runs, n_samples, n_dof); theta_hat
    (n_runs, n_samples, n_params) or None. q and v are what the controller measured
    (encoder side), f the commanded force after saturation [N], q_ref the desired
    position q_d.
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    f: FloatArray
    q_ref: FloatArray
    dq_ref: FloatArray
    ddq_ref: FloatArray
    theta_hat: FloatArray | None
    axis_names: tuple[str, ...]
    params: tuple[PlantParams, ...]
    faults: tuple[tuple[Fault, ...], ...]
    dt: float
    extra: dict[str, FloatArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n_runs, n_samples, n_dof = self.q.shape
        for name in ("v", "f", "q_ref", "dq_ref", "ddq_ref"):
            arr = getattr(self, name)
            if arr.shape != (n_runs, n_samples, n_dof):
                msg = f"{name} must have shape {(n_runs, n_samples, n_dof)}, got {arr.shape}"
                raise ValueError(msg)
        if self.t.shape != (n_samples,):
            msg = f"t must have shape ({n_samples},), got {self.t.shape}"
            raise ValueError(msg)
        for name in ("t", "q", "v", "f", "q_ref", "dq_ref", "ddq_ref"):
            getattr(self, name).setflags(write=False)
        if self.theta_hat is not None:
            self.theta_hat.setflags(write=False)

    @property
    def n_runs(self) -> int:
        """Number of runs in the batch."""
        return int(self.q.shape[0])

    def error(self) -> FloatArray:
        """Tracking error e = q_d - q, shape (n_runs, n_samples, n_dof) [m]."""
        return self.q_ref - self.q

    def true_values(self, run: int, parameter: str, axis: str) -> FloatArray:
        """The true value of a plant field or symmetric alias at every logged time, (n_samples,).

        An alias (``coulomb``) gives the ``_pos`` field's value.
        """
        from .model import resolve_parameter

        name = resolve_parameter(parameter)[0]
        base = getattr(self.params[run].axis(axis), name)
        factor = np.ones_like(self.t)
        delta = np.zeros_like(self.t)
        for fault in self.faults[run]:
            if fault.axis == axis and name in resolve_parameter(fault.parameter):
                factor = factor * fault.factor_at(self.t)
                delta = delta + fault.delta_at(self.t)
        return base * factor + delta

    def truth_fields(self, run: int) -> list[tuple[str, str]]:
        """(axis, name) of the plant parameters logged as ``theta_true_<name>_<axis>``.

        The friction and periodic coefficients, by their symmetric alias (``coulomb``)
        when _pos and _neg agree over the run, else both fields; plus every field a
        fault of the run touches.
        """
        from .model import resolve_parameter

        out: list[tuple[str, str]] = []
        for axis in self.axis_names:
            names = ["coulomb", "stribeck", "sqrt", "viscous", "periodic_sin", "periodic_cos"]
            names += [f.parameter for f in self.faults[run] if f.axis == axis]
            for alias in dict.fromkeys(names):
                fields = resolve_parameter(alias)
                values = [self.true_values(run, name, axis) for name in fields]
                if len(fields) == 2 and np.array_equal(values[0], values[1]):
                    entry = [(axis, alias)]
                else:
                    entry = [(axis, name) for name in fields]
                for item in entry:
                    if item not in out:
                        out.append(item)
        return out

    def to_samples(self, run: int = 0, theta_labels: Sequence[str] | None = None) -> Samples:
        """One run in the recording format, with estimates and truth as extra columns.

        Extras: ``theta_hat_<label>`` for each estimated parameter (labels from the
        estimator's model, in the order of theta_hat) and ``theta_true_<name>_<axis>``
        for the plant parameters of :meth:`truth_fields`.
        """
        if not 0 <= run < self.n_runs:
            msg = f"run must be in [0, {self.n_runs}), got {run}"
            raise ValueError(msg)
        extra: dict[str, FloatArray] = {}
        if self.theta_hat is not None:
            labels = list(theta_labels or [])
            if len(labels) != self.theta_hat.shape[-1]:
                n_params = self.theta_hat.shape[-1]
                msg = (
                    f"theta_labels must name the {n_params} estimated parameters, got {len(labels)}"
                )
                raise ValueError(msg)
            for i, label in enumerate(labels):
                extra[f"theta_hat_{label}"] = np.array(self.theta_hat[run, :, i])
        for axis, name in self.truth_fields(run):
            extra[f"theta_true_{name}_{axis}"] = self.true_values(run, name, axis)
        units = tuple(
            "rad" if self.params[run].mechanism == "two_link_arm" else "m" for _ in self.axis_names
        )
        return Samples(
            t=np.array(self.t),
            q=np.array(self.q[run]),
            v=np.array(self.v[run]),
            f=np.array(self.f[run]),
            q_ref=np.array(self.q_ref[run]),
            axis_names=self.axis_names,
            axis_units=units,
            extra=extra,
            source=f"simulation run {run}",
        )


def simulate(
    sim: PlantSim,
    controller: Controller,
    trajectory: Trajectory,
    duration: float,
    *,
    log_every: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> SimResult:
    """Run the closed loop for `duration` [s] and log every `log_every`-th period.

    The controller is called once per control period with the measurement and the
    desired trajectory at that time (q_d etc. of shape (n_dof,), broadcast over runs);
    its result's ``.f`` (n_runs, n_dof) is applied with zero-order hold, and its
    ``.theta_hat`` (n_runs, n_params), if present, is logged. `progress(k, n)` is called
    every 1 % of the periods.

    Examples
    --------
    >>> from plant.model import xy_table
    >>> from plant.trajectories import Circle
    >>> class PD:
    ...     def step(self, t, q, dq, q_d, dq_d, ddq_d):
    ...         return type("S", (), {"f": 3000.0 * (q_d - q) + 200.0 * (dq_d - dq)})()
    >>> circle = Circle()
    >>> sim = PlantSim(xy_table(), n_runs=2, q0=circle.sample(np.zeros(1))[0][0])
    >>> res = simulate(sim, PD(), circle, 2.0, log_every=10)
    >>> res.q.shape, bool(np.abs(res.error()[:, -50:]).max() < 0.01)
    ((2, 200, 2), True)
    """
    if not (math.isfinite(duration) and duration > 0):
        msg = f"duration must be > 0 [s], got {duration!r}"
        raise ValueError(msg)
    if not (isinstance(log_every, int) and log_every >= 1):
        msg = f"log_every must be an integer >= 1, got {log_every!r}"
        raise ValueError(msg)
    if trajectory.n_dof != sim.n_dof:
        msg = f"trajectory has {trajectory.n_dof} axes, the plant {sim.n_dof}"
        raise ValueError(msg)
    n_steps = int(round(duration / sim.dt))
    t0 = sim.t
    sim.validate_faults(t0 + duration)
    t_grid = t0 + np.arange(n_steps) * sim.dt
    q_d, dq_d, ddq_d = trajectory.sample(t_grid)
    log_idx = np.arange(0, n_steps, log_every)
    n_log = log_idx.size
    shape = (sim.n_runs, n_log, sim.n_dof)
    q_log, v_log, f_log = np.empty(shape), np.empty(shape), np.empty(shape)
    theta_log: FloatArray | None = None
    every = max(1, n_steps // 100)
    j = 0
    for k in range(n_steps):
        m = sim.measure()
        out = controller.step(m.t, m.q, m.dq, q_d[k], dq_d[k], ddq_d[k])
        f = np.asarray(out.f, dtype=float)  # type: ignore[attr-defined]
        if k % log_every == 0:
            q_log[:, j] = m.q
            v_log[:, j] = m.dq
            f_log[:, j] = f
            theta = getattr(out, "theta_hat", None)
            if theta is not None:
                if theta_log is None:
                    theta_log = np.empty((sim.n_runs, n_log, np.shape(theta)[-1]))
                theta_log[:, j] = theta
            j += 1
        sim.advance(f)
        if progress is not None and (k % every == 0 or k == n_steps - 1):
            progress(k + 1, n_steps)
    if sim._has["limit"]:
        lim = sim._p["force_limit"][:, None, :]
        f_log = np.clip(f_log, -lim, lim)
    # every run follows the same trajectory: one copy, seen by each run (read-only view)
    rep = lambda a: np.broadcast_to(a[log_idx][None], shape)  # noqa: E731
    return SimResult(
        t=t_grid[log_idx].copy(),
        q=q_log,
        v=v_log,
        f=f_log,
        q_ref=rep(q_d),
        dq_ref=rep(dq_d),
        ddq_ref=rep(ddq_d),
        theta_hat=theta_log,
        axis_names=sim.axis_names,
        params=sim.params,
        faults=sim.faults,
        dt=sim.dt * log_every,
    )
