"""What the estimates should converge to: the plant's truth in the estimator's terms.

Only tests and campaign scoring use this module (the estimator never sees the plant's
parameters). The plant's friction is the "more elaborate" model of seed section 3.3,
so the estimator's coefficients have no one-to-one true value in general. The nominal
parameter vector is therefore defined as the least-squares projection of the plant's
rigid inverse dynamics onto the estimator's regressor along a task:

    theta_nom = argmin_theta sum_k || Y(q_k, dq_k, dq_k, ddq_k) theta - f_true(...)_k ||^2

over the states (q_d, dq_d, ddq_d) of the desired trajectory. For a plant whose
friction is exactly the estimator's model (Stribeck and saturating terms zero) this
returns the true coefficients (up to the smooth sign of the estimator, see the tests);
otherwise it is the best the model can do on that task, which is what an adaptive
estimator that tracks the task converges to under persistent excitation.
"""

from __future__ import annotations

import numpy as np

from estimator.regressor import ModelStructure
from plant.model import PlantParams, friction_force, inverse_dynamics
from plant.sim import Trajectory

from ._types import FloatArray


def task_states(
    trajectory: Trajectory, duration: float, dt: float = 1e-3
) -> tuple[FloatArray, ...]:
    """(t, q_d, dq_d, ddq_d) of `trajectory` sampled every `dt` over `duration` [s]."""
    t = np.arange(0.0, duration, dt)
    q, dq, ddq = trajectory.sample(t)
    return t, q, dq, ddq


def nominal_theta(
    params: PlantParams, structure: ModelStructure, trajectory: Trajectory, duration: float = 10.0
) -> tuple[FloatArray, float]:
    """Nominal theta (n_params,) and the relative force residual of the projection.

    Examples
    --------
    >>> from plant.model import xy_table
    >>> from plant.trajectories import Circle
    >>> s = ModelStructure(spatial_frequency=(2 * np.pi / 0.12,) * 2)
    >>> theta, residual = nominal_theta(xy_table(), s, Circle())
    >>> round(float(theta[s.index("coulomb", "y")]), 1), residual < 0.02
    (4.0, True)
    """
    _, q, dq, ddq = task_states(trajectory, duration)
    f = inverse_dynamics(params, q, dq, ddq)
    y = structure.regressor(q, dq, dq, ddq)
    a = y.reshape(-1, structure.n_params)
    b = f.reshape(-1)
    theta, *_ = np.linalg.lstsq(a, b, rcond=None)
    residual = float(np.linalg.norm(a @ theta - b) / np.linalg.norm(b))
    return theta, residual


def friction_curve_error(
    params: PlantParams, structure: ModelStructure, theta: FloatArray, v_max: FloatArray
) -> dict[str, float]:
    """Relative RMS error of the estimated friction curve g_f(v) per axis.

    The curve is compared with the plant's true friction on 200 speeds in
    [-v_max, v_max] (excluding |v| < 2 v_eps where the smooth sign differs by design).
    The individual coefficients of a collinear model can be off while the curve,
    which is what compensation needs, is right.
    """
    out: dict[str, float] = {}
    v_max = np.broadcast_to(np.asarray(v_max, dtype=float), (structure.n_dof,))
    for i, axis in enumerate(structure.axis_names):
        v = np.linspace(-v_max[i], v_max[i], 200)
        v = v[np.abs(v) > 2 * structure.v_eps]
        dq = np.zeros((v.size, structure.n_dof))
        dq[:, i] = v
        true = friction_force(params, dq)[:, i]
        cols = structure.axis_columns(np.zeros_like(dq), dq, np.zeros_like(dq))[:, i, :]
        names = structure.axis_param_names
        keep = [k for k, n in enumerate(names) if n.startswith(("coulomb", "sqrt", "viscous"))]
        coef = np.array([theta[structure.index(names[k], axis)] for k in keep])
        est = cols[:, keep] @ coef
        out[axis] = float(np.sqrt(np.mean((est - true) ** 2)) / np.sqrt(np.mean(true**2)))
    return out
