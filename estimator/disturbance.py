"""Regressor columns of the position-periodic torque disturbance (seed section 3.2).

    g_d(q) = theta_d1 sin(w_p q) + theta_d2 cos(w_p q)

with parameters ``periodic_sin`` (theta_d1 [N]) and ``periodic_cos`` (theta_d2 [N])
and the spatial frequency w_p [rad/m] (prismatic axis; [rad/rad] revolute) of the
defect: one cycle per pulley or screw revolution for eccentricity, a bearing's ball
pass for a race defect. Sine and cosine (rather than one phase-shifted sine) keep the
model linear in the parameters, as the adaptive law needs. The amplitude
sqrt(theta_d1^2 + theta_d2^2) is what the monitor watches.

Direction dependence (backlash-type phenomena) splits each coefficient into ``_pos``
and ``_neg`` with the smooth weights of :mod:`estimator.friction`.
"""

from __future__ import annotations

import numpy as np

from ._types import FloatArray
from .friction import smooth_sign

PERIODIC_NAMES: tuple[str, ...] = ("periodic_sin", "periodic_cos")
PERIODIC_NAMES_DIRECTIONAL: tuple[str, ...] = (
    "periodic_sin_pos",
    "periodic_sin_neg",
    "periodic_cos_pos",
    "periodic_cos_neg",
)


def n_periodic_columns(directional: bool) -> int:
    """Number of periodic columns per axis."""
    return len(PERIODIC_NAMES_DIRECTIONAL if directional else PERIODIC_NAMES)


def periodic_columns_into(
    q: FloatArray,
    dq: FloatArray,
    spatial_frequency: FloatArray | float,
    v_eps: float,
    out: FloatArray,
    *,
    directional: bool = False,
) -> None:
    """Write the periodic columns feature-first: out[k] (shape of `q`) is column k."""
    phase = spatial_frequency * q
    if not directional:
        np.sin(phase, out=out[0])
        np.cos(phase, out=out[1])
        return
    s = np.sin(phase)
    c = np.cos(phase)
    w_pos = 0.5 * (1.0 + smooth_sign(dq, v_eps))
    w_neg = 1.0 - w_pos
    np.multiply(w_pos, s, out=out[0])
    np.multiply(w_neg, s, out=out[1])
    np.multiply(w_pos, c, out=out[2])
    np.multiply(w_neg, c, out=out[3])


def periodic_columns(
    q: FloatArray,
    dq: FloatArray,
    spatial_frequency: FloatArray | float,
    v_eps: float,
    *,
    directional: bool = False,
) -> FloatArray:
    """Periodic-disturbance regressor columns, shape (..., n_columns).

    Parameters
    ----------
    q, dq : ndarray, shape (...)
        Axis position [m or rad] and velocity [m/s or rad/s] (velocity is used only
        by the direction-dependent variant).
    spatial_frequency : float or ndarray broadcastable to q
        w_p [rad/m or rad/rad].
    v_eps : float
        Smooth-sign velocity scale [m/s or rad/s].
    directional : bool
        False: (periodic_sin, periodic_cos). True: PERIODIC_NAMES_DIRECTIONAL.

    Examples
    --------
    >>> import numpy as np
    >>> np.abs(periodic_columns(np.array([0.0, np.pi / 100]), np.zeros(2), 50.0, 1e-3)).round(6)
    array([[0., 1.],
           [1., 0.]])
    """
    q, dq = np.broadcast_arrays(np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64))
    out = np.empty((n_periodic_columns(directional), *q.shape))
    periodic_columns_into(q, dq, spatial_frequency, v_eps, out, directional=directional)
    return np.moveaxis(out, 0, -1)
