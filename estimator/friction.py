"""Regressor columns of the low-velocity friction model (seed section 3.3).

The estimator's friction model is the linear-in-parameters approximation

    g_f(dq) = (theta_f0 + theta_f1 sqrt|dq| + theta_f2 |dq|) sgn(dq)

with parameters ``coulomb`` (theta_f0 [N]), ``sqrt`` (theta_f1 [N (s/m)^0.5]) and
``viscous`` (theta_f2 [N s/m]); on a revolute axis read N m and rad for N and m.
The sign is smoothed, sgn(dq) ~ tanh(dq / v_eps), so that the regressor stays
continuous at zero velocity; ``v_eps`` [m/s or rad/s] is the velocity below which
Coulomb friction is taken to be fading in (a fraction of the velocities of interest).

Direction-dependent friction (asymmetric bearings, a load on one side) splits each
coefficient into ``_pos`` (acting while dq > 0) and ``_neg`` (while dq < 0), with the
smooth weights w_pos = (1 + tanh(dq/v_eps)) / 2 and w_neg = 1 - w_pos. All
coefficients are positive for a dissipative friction force: the ``_neg`` columns
carry the sign.
"""

from __future__ import annotations

import numpy as np

from ._types import FloatArray

FRICTION_NAMES: tuple[str, ...] = ("coulomb", "sqrt", "viscous")
FRICTION_NAMES_DIRECTIONAL: tuple[str, ...] = (
    "coulomb_pos",
    "coulomb_neg",
    "sqrt_pos",
    "sqrt_neg",
    "viscous_pos",
    "viscous_neg",
)


def smooth_sign(dq: FloatArray, v_eps: float) -> FloatArray:
    """Smooth sign tanh(dq / v_eps), shape of `dq`.

    Examples
    --------
    >>> import numpy as np
    >>> np.round(smooth_sign(np.array([-1.0, 0.0, 1e-3, 1.0]), 1e-3), 3)
    array([-1.   ,  0.   ,  0.762,  1.   ])
    """
    return np.tanh(dq / v_eps)


def friction_columns(dq: FloatArray, v_eps: float, *, directional: bool = False) -> FloatArray:
    """Friction regressor columns, shape (..., n_columns) for `dq` of shape (...).

    Parameters
    ----------
    dq : ndarray, shape (...)
        Axis velocity [m/s or rad/s].
    v_eps : float
        Smooth-sign velocity scale [m/s or rad/s].
    directional : bool
        False: columns (coulomb, sqrt, viscous). True: the six columns of
        FRICTION_NAMES_DIRECTIONAL.

    Examples
    --------
    >>> import numpy as np
    >>> friction_columns(np.array([0.04, -0.04]), 1e-4).round(3)
    array([[ 1.  ,  0.2 ,  0.04],
           [-1.  , -0.2 , -0.04]])
    """
    sgn = smooth_sign(dq, v_eps)
    root = np.sqrt(np.abs(dq))
    if not directional:
        # (sgn, sqrt|dq| sgn, dq): |dq| sgn(dq) = dq exactly, no smoothing needed.
        return np.stack((sgn, root * sgn, dq), axis=-1)
    w_pos = 0.5 * (1.0 + sgn)
    w_neg = 0.5 * (1.0 - sgn)
    return np.stack(
        (w_pos, -w_neg, w_pos * root, -w_neg * root, w_pos * dq, w_neg * dq), axis=-1
    )
