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

PERIODIC_NAMES: tuple[str, ...] = ("periodic_sin", "periodic_cos")
PERIODIC_NAMES_DIRECTIONAL: tuple[str, ...] = (
    "periodic_sin_pos",
    "periodic_sin_neg",
    "periodic_cos_pos",
    "periodic_cos_neg",
)


def periodic_columns(
    q: FloatArray,
    dq: FloatArray,
    spatial_frequency: float,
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
    spatial_frequency : float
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
    phase = spatial_frequency * q
    s = np.sin(phase)
    c = np.cos(phase)
    if not directional:
        return np.stack((s, c), axis=-1)
    w_pos = 0.5 * (1.0 + np.tanh(dq / v_eps))
    w_neg = 1.0 - w_pos
    return np.stack((w_pos * s, w_neg * s, w_pos * c, w_neg * c), axis=-1)
