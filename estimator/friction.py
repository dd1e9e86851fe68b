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

    Evaluated as sgn(x) (1 - exp(-2|x|)) / (1 + exp(-2|x|)), which is tanh exactly
    (to rounding) and about twice as fast as np.tanh; the layout of `dq` is kept.

    Examples
    --------
    >>> import numpy as np
    >>> np.round(smooth_sign(np.array([-1.0, 0.0, 1e-3, 1.0]), 1e-3), 3)
    array([-1.   ,  0.   ,  0.762,  1.   ])
    """
    x = dq * (1.0 / v_eps)
    # |x| is capped at 20 (tanh(20) = 1 to double precision) so exp never underflows:
    # numpy's SIMD exp falls back to a slow path on underflow.
    decay = np.exp(-2.0 * np.minimum(np.abs(x), 20.0))
    out = 1.0 - decay
    out /= 1.0 + decay
    return np.copysign(out, x, out=out)


def n_friction_columns(directional: bool) -> int:
    """Number of friction columns per axis."""
    return len(FRICTION_NAMES_DIRECTIONAL if directional else FRICTION_NAMES)


def friction_columns_into(
    dq: FloatArray, v_eps: float, out: FloatArray, *, directional: bool = False
) -> None:
    """Write the friction columns feature-first: out[k] (shape of `dq`) is column k.

    The kernel behind :func:`friction_columns`, used directly by the controller with a
    preallocated buffer (no stacking per control period).
    """
    sgn = smooth_sign(dq, v_eps)
    root = np.sqrt(np.abs(dq))
    if not directional:
        # (sgn, sqrt|dq| sgn, dq): |dq| sgn(dq) = dq exactly, no smoothing needed.
        out[0] = sgn
        np.multiply(root, sgn, out=out[1])
        out[2] = dq
        return
    w_pos = 0.5 * (1.0 + sgn)
    w_neg = 1.0 - w_pos
    out[0] = w_pos
    np.negative(w_neg, out=out[1])
    np.multiply(w_pos, root, out=out[2])
    np.multiply(w_neg, root, out=out[3])
    np.negative(out[3], out=out[3])
    np.multiply(w_pos, dq, out=out[4])
    np.multiply(w_neg, dq, out=out[5])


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
    dq = np.asarray(dq, dtype=np.float64)
    out = np.empty((n_friction_columns(directional), *dq.shape))
    friction_columns_into(dq, v_eps, out, directional=directional)
    return np.moveaxis(out, 0, -1)
