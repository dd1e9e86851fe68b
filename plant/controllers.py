"""Conventional servo controllers, as industrial drives run them (not torquewatch's own).

A recording made on a real machine seldom comes from the adaptive controller of seed
section 3.4: drives run a PID position loop, often with a feed-forward of the nominal
dynamics. These controllers make such recordings in simulation. Both are vectorized
over runs like :class:`estimator.slotine_li.SlotineLiController`: q, dq of shape
(n_runs, n_dof) (or (n_dof,)), the desired trajectory (n_dof,) broadcast over runs,
and they follow the controller protocol of :mod:`plant.sim` (``step`` returns an
object with ``.f``).

With e = q_d - q and de = dq_d - dq (seed section 3.4 sign convention), per axis

    f = f_ff(q_d, dq_d, ddq_d) + K_p e + K_i I + K_d de,     dI/dt = e       (PID)
    f = f_ff(q_d, dq_d, ddq_d) + K_p e + K_d de                             (PD)

where the feed-forward f_ff = M(q_d) ddq_d + C(q_d, dq_d) dq_d + g(q_d, dq_d) is the
inverse dynamics of the desired motion with the nominal parameters (mass, friction,
periodic disturbance of a :class:`~plant.model.PlantParams`); without parameters
f_ff = 0. The nominal friction is taken at the desired velocity, so it is zero while
the trajectory dwells (dq_d = 0), as a drive's friction feed-forward is.

Anti-windup (PID): the integral force K_i I is clamped to +-`integral_limit` per
axis, and while the commanded force is saturated at `force_limit` the integral is
not advanced in the direction that deepens the saturation (conditional integration).
The integral uses the forward-Euler rule I += dt e after each period.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._types import FloatArray
from .model import (
    PlantParams,
    _coriolis_gravity,
    _disturbance,
    _mass_matrix,
    _sliding_friction,
    _static_friction,
    field_dict,
)


@dataclass(frozen=True, slots=True, eq=False)
class ServoStep:
    """One control period: f (..., n_dof) [N] and the feed-forward part f_ff (n_dof,) [N]."""

    f: FloatArray
    f_ff: FloatArray


def _per_axis(value: float | Sequence[float], name: str, *, allow_inf: bool = False) -> FloatArray:
    """A gain (float or one value per axis) as a 1-d array, checked >= 0 and finite."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        msg = f"{name} must be a float or one value per axis, got {value!r}"
        raise ValueError(msg)
    if np.any(np.isnan(arr)) or np.any(arr < 0) or (not allow_inf and np.any(np.isinf(arr))):
        bound = "in [0, inf]" if allow_inf else "finite and >= 0"
        msg = f"{name} must be {bound}, got {value!r}"
        raise ValueError(msg)
    return arr.copy()


class _NominalFeedForward:
    """f_ff = M(q_d) ddq_d + C(q_d, dq_d) dq_d + g(q_d, dq_d) with nominal parameters.

    Called once per control period on (n_dof,) arrays, where numpy's per-call overhead
    dominates: for the diagonal mechanisms (XY-table, independent axes) M is constant
    and the friction terms a model lacks are skipped, which keeps a call near 20 us
    (the general path of :func:`plant.model.inverse_dynamics` takes about 5 times as
    long); the arm takes the general kernels.
    """

    def __init__(self, params: PlantParams) -> None:
        if not isinstance(params, PlantParams):
            msg = f"params must be PlantParams or None, got {type(params).__name__}"
            raise TypeError(msg)
        self.params = params
        self.n_dof = params.n_dof
        p = self._p = field_dict(params)  # once: the nominal fields do not change
        self._diagonal = params.mechanism != "two_link_arm"
        if self._diagonal:
            q0 = np.zeros(self.n_dof)
            self._m_diag = np.diagonal(_mass_matrix(params.mechanism, p, q0, 0.0)).copy()
        self._uses = {
            name: bool(np.any(p[name + "_pos"] != 0) or np.any(p[name + "_neg"] != 0))
            for name in ("stribeck", "saturating", "sqrt", "periodic_sin", "periodic_cos")
        }
        self._uses["extra"] = bool(
            np.any(p["offset"] != 0)
            or np.any(p["periodic2_sin"] != 0)
            or np.any(p["periodic2_cos"] != 0)
        )

    def __call__(self, q_d: FloatArray, dq_d: FloatArray, ddq_d: FloatArray) -> FloatArray:
        p, params = self._p, self.params
        if not self._diagonal or q_d.ndim != 1:
            m = _mass_matrix(params.mechanism, p, q_d, params.gravity)
            static = np.where(
                dq_d > 0, _static_friction(p, dq_d, True), _static_friction(p, dq_d, False)
            )
            return (
                np.einsum("...ij,...j->...i", m, ddq_d)
                + _coriolis_gravity(params.mechanism, p, q_d, dq_d, params.gravity)
                + np.sign(dq_d) * static
                + _sliding_friction(p, dq_d)
                + _disturbance(p, q_d, dq_d)
            )
        # diagonal mechanism, one desired state (n_dof,): the same terms, fewer calls
        uses = self._uses
        pos = dq_d > 0
        side = lambda name: np.where(pos, p[name + "_pos"], p[name + "_neg"])  # noqa: E731
        speed = np.abs(dq_d)
        magnitude = side("coulomb") + side("viscous") * speed
        if uses["stribeck"]:
            magnitude += side("stribeck") * np.exp(-speed / p["stribeck_velocity"])
        if uses["saturating"]:
            magnitude += side("saturating") * -np.expm1(-speed / p["saturating_velocity"])
        if uses["sqrt"]:
            magnitude += side("sqrt") * np.sqrt(speed)
        f = self._m_diag * ddq_d + np.sign(dq_d) * magnitude
        if uses["periodic_sin"] or uses["periodic_cos"]:
            moving_up = dq_d >= 0
            phase = p["spatial_frequency"] * q_d
            f += np.where(moving_up, p["periodic_sin_pos"], p["periodic_sin_neg"]) * np.sin(phase)
            f += np.where(moving_up, p["periodic_cos_pos"], p["periodic_cos_neg"]) * np.cos(phase)
        if uses["extra"]:
            phase2 = p["spatial_frequency_2"] * q_d
            f += p["periodic2_sin"] * np.sin(phase2) + p["periodic2_cos"] * np.cos(phase2)
            f += p["offset"]
        return f


class PDController:
    """PD position loop with optional nominal feed-forward: f = f_ff + K_p e + K_d de.

    Parameters
    ----------
    kp : float or sequence of float
        Position gain K_p per axis [N/m] (>= 0).
    kd : float or sequence of float
        Velocity gain K_d per axis [N s/m] (>= 0).
    params : PlantParams, optional
        Nominal machine for the feed-forward f_ff (see the module docstring); None
        (default): no feed-forward.

    Examples
    --------
    >>> ctl = PDController(kp=1000.0, kd=50.0)
    >>> z = np.zeros((2, 1))                     # two runs of a one-axis machine
    >>> out = ctl.step(0.0, z, z, np.array([0.01]), np.array([0.1]), np.zeros(1))
    >>> out.f.round(6).tolist()                  # 1000 * 0.01 + 50 * 0.1
    [[15.0], [15.0]]
    >>> from plant.model import xy_table
    >>> ff = PDController(kp=0.0, kd=0.0, params=xy_table())  # feed-forward only
    >>> z2 = np.zeros(2)
    >>> ff.step(0.0, z2, z2, z2, np.array([0.25, 0.0]), np.array([1.0, 1.0])).f.round(3)
    array([29.3 ,  2.53])

    x: 13.8 kg * 1 m/s^2 + friction 8 + 4 sqrt(0.25) + 20 * 0.25 + periodic 0.5 cos(0);
    y: 3.33 kg * 1 m/s^2 - 0.8 cos(0) (no friction at dq_d = 0).
    """

    def __init__(
        self,
        *,
        kp: float | Sequence[float],
        kd: float | Sequence[float],
        params: PlantParams | None = None,
    ) -> None:
        self.kp = _per_axis(kp, "kp")
        self.kd = _per_axis(kd, "kd")
        self.params = params
        self._ff = None if params is None else _NominalFeedForward(params)
        self._check_axes(self.kp, self.kd)

    def _check_axes(self, *gains: FloatArray) -> None:
        sizes = {g.size for g in gains} - {1}
        if self._ff is not None:
            sizes.add(self._ff.n_dof)
        if len(sizes) > 1:
            msg = (
                "gains and params disagree on the number of axes: "
                f"sizes {sorted({g.size for g in gains})}"
                + ("" if self._ff is None else f", params has {self._ff.n_dof} axes")
            )
            raise ValueError(msg)

    def feed_forward(self, q_d: FloatArray, dq_d: FloatArray, ddq_d: FloatArray) -> FloatArray:
        """f_ff of the desired motion, (..., n_dof) [N]; zeros without nominal params."""
        if self._ff is None:
            return np.zeros(np.shape(q_d))
        if not (np.shape(q_d) == np.shape(dq_d) == np.shape(ddq_d)):
            q_d, dq_d, ddq_d = np.broadcast_arrays(q_d, dq_d, ddq_d)
        q_d, dq_d, ddq_d = (np.asarray(a, dtype=float) for a in (q_d, dq_d, ddq_d))
        if q_d.shape[-1:] != (self._ff.n_dof,):
            msg = f"q_d must have shape (..., {self._ff.n_dof}), got {q_d.shape}"
            raise ValueError(msg)
        return self._ff(q_d, dq_d, ddq_d)

    def reset(self) -> None:
        """Forget the controller state (PD has none)."""

    def step(
        self,
        t: float,
        q: FloatArray,
        dq: FloatArray,
        q_d: FloatArray,
        dq_d: FloatArray,
        ddq_d: FloatArray,
    ) -> ServoStep:
        """One control period.

        Parameters
        ----------
        t : float
            Time [s] (unused; part of the controller signature).
        q, dq : ndarray, shape (n_runs, n_dof) or (n_dof,)
            Measured position [m] and velocity [m/s].
        q_d, dq_d, ddq_d : ndarray, shape (n_dof,)
            Desired position, velocity and acceleration (the same for every run).
        """
        f_ff = self.feed_forward(q_d, dq_d, ddq_d)
        f = f_ff + self.kp * (q_d - q) + self.kd * (dq_d - dq)
        return ServoStep(f=f, f_ff=f_ff)


class PIDController(PDController):
    """PID position loop with anti-windup and optional nominal feed-forward.

    f = f_ff + K_p e + K_i I + K_d de, dI/dt = e, I per run and axis (module docstring).

    Parameters
    ----------
    kp, ki, kd : float or sequence of float
        Gains per axis: K_p [N/m], K_i [N/(m s)], K_d [N s/m] (>= 0).
    params : PlantParams, optional
        Nominal machine for the feed-forward; None (default): no feed-forward.
    dt : float
        Control period [s] over which the integral advances, default 1e-3 (1 kHz).
    integral_limit : float or sequence of float
        Largest force the integral may supply, |K_i I| <= integral_limit [N], default
        50 N: several times the static friction of the XY-table's axes (<= 12 N) so the
        integral removes any friction or offset the feed-forward misses, yet bounded
        after a stall or a blocked axis.
    force_limit : float or sequence of float
        Actuator saturation |f| <= force_limit [N], default inf; while saturated the
        integral does not grow in the saturating direction.

    Examples
    --------
    >>> ctl = PIDController(kp=1000.0, ki=2000.0, kd=50.0, dt=0.5, integral_limit=1.5)
    >>> z = np.zeros(1)
    >>> e = np.array([0.001])
    >>> [float(ctl.step(0.0, z, z, e, z, z).f[0]) for _ in range(3)]  # I = 0, 5e-4, 7.5e-4
    [1.0, 2.0, 2.5]
    >>> float(ctl.integral[0]) * 2000.0                 # clamped to integral_limit
    1.5
    """

    def __init__(
        self,
        *,
        kp: float | Sequence[float],
        ki: float | Sequence[float],
        kd: float | Sequence[float],
        params: PlantParams | None = None,
        dt: float = 1e-3,
        integral_limit: float | Sequence[float] = 50.0,
        force_limit: float | Sequence[float] = math.inf,
    ) -> None:
        super().__init__(kp=kp, kd=kd, params=params)
        self.ki = _per_axis(ki, "ki")
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            msg = f"dt must be > 0 [s], got {dt!r}"
            raise ValueError(msg)
        self.dt = float(dt)
        self.integral_limit = _per_axis(integral_limit, "integral_limit", allow_inf=True)
        self.force_limit = _per_axis(force_limit, "force_limit", allow_inf=True)
        if np.any(self.force_limit == 0):
            msg = f"force_limit must be > 0 [N], got {force_limit!r}"
            raise ValueError(msg)
        self._check_axes(self.kp, self.kd, self.ki, self.integral_limit, self.force_limit)
        # bound on I itself: |I| <= integral_limit / K_i (no bound where K_i = 0)
        with np.errstate(divide="ignore"):
            self._i_max = np.where(self.ki > 0, self.integral_limit / self.ki, np.inf)
        self._limited = bool(np.any(np.isfinite(self.force_limit)))
        self._integral: FloatArray | None = None

    @property
    def integral(self) -> FloatArray:
        """Integral of the error I [m s], (n_runs, n_dof) or (n_dof,); a copy (zeros before
        the first step)."""
        if self._integral is None:
            return np.zeros(self.kp.size)
        return self._integral.copy()

    def reset(self) -> None:
        """Integral back to zero."""
        self._integral = None

    def step(
        self,
        t: float,
        q: FloatArray,
        dq: FloatArray,
        q_d: FloatArray,
        dq_d: FloatArray,
        ddq_d: FloatArray,
    ) -> ServoStep:
        """One control period: the force with the integral so far, then I += dt e.

        Shapes as :meth:`PDController.step`.
        """
        q = np.asarray(q, dtype=float)
        integral = self._integral
        if integral is None or integral.shape != q.shape:
            integral = self._integral = np.zeros(np.broadcast_shapes(q.shape, np.shape(q_d)))
        f_ff = self.feed_forward(q_d, dq_d, ddq_d)
        e = q_d - q
        f = f_ff + self.kp * e + self.ki * integral + self.kd * (dq_d - dq)
        step = self.dt * e
        if self._limited:
            limit = self.force_limit
            # conditional integration: no growth in the direction that deepens saturation
            deepening = ((f > limit) & (e > 0)) | ((f < -limit) & (e < 0))
            step = np.where(deepening, 0.0, step)
            f = np.minimum(np.maximum(f, -limit), limit)
        integral += step
        np.minimum(np.maximum(integral, -self._i_max, out=integral), self._i_max, out=integral)
        return ServoStep(f=f, f_ff=f_ff)
