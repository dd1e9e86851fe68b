"""Persistence of excitation: how much a stretch of motion tells about each parameter.

A parameter can be estimated only from motion that moves its regressor column in a
way the other columns cannot imitate. With the exponentially windowed information
matrix

    R_k = a R_{k-1} + Y_k^T Y_k,      W_k = a W_{k-1} + 1,      a = exp(-dt / window)

(Y_k the (n_dof, n_params) regressor at sample k, W_k the effective number of
samples in the window), the energy of column i that is orthogonal to all other
columns is the Schur complement u_i = 1 / (R^-1)_ii. The excitation is its mean per
sample relative to a reference m_i,

    excitation_i = u_i(R_k) / (W_k m_i)          clipped to [0, 1].

By default m_i is the unique information per sample of the whole record given,
m_i = u_i(sum_k Y_k^T Y_k) / n_samples: excitation 1 means "this window tells as much
about theta_i as the record does on average", 0 means the window cannot separate
theta_i from the others (standing still for the friction terms; moving one way at one
speed, where Coulomb and viscous friction are collinear). Passing a fixed reference
(from a healthy, well-excited run of the same machine) makes excitation comparable
across records; passing m_i = the column mean square gives the absolute measure
1 / VIF_i (inverse variance-inflation factor), which also counts the collinearity
built into the model. That collinearity is large for the merged friction model: on
the paper's circle the Coulomb, sqrt and viscous columns have 1 / VIF of 0.014,
0.002 and 0.005 (their sum is well determined, their split is not), which is why the
relative measure is the default for gating the monitor.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from ._types import FloatArray

# Relative ridge added to the normalized information matrix so that exactly
# collinear columns give excitation ~0 instead of a singular solve.
_RIDGE = 1e-9


def information_matrix(
    y: FloatArray,
    dt: float,
    window: float,
    *,
    initial: tuple[FloatArray, float] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Exponentially windowed information matrix along the sample axis.

    Parameters
    ----------
    y : ndarray, shape (n_samples, n_dof, n_params)
        Regressor at each sample.
    dt : float
        Sample period [s], > 0.
    window : float
        Time constant of the exponential window [s], > 0.
    initial : (R0, W0), optional
        State after a previous chunk (R0 shape (n_params, n_params)), so that a long
        record can be processed in pieces with the same result.

    Returns
    -------
    r : ndarray, shape (n_samples, n_params, n_params)
    w : ndarray, shape (n_samples,)
        Effective number of samples in the window.

    Examples
    --------
    >>> import numpy as np
    >>> y = np.ones((4, 1, 1))
    >>> r, w = information_matrix(y, dt=1.0, window=1e9)
    >>> r[:, 0, 0].round(6), w.round(6)
    (array([1., 2., 3., 4.]), array([1., 2., 3., 4.]))
    """
    if not (dt > 0 and window > 0):
        msg = f"dt and window must be > 0 [s], got dt={dt!r}, window={window!r}"
        raise ValueError(msg)
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 3:
        msg = f"y must have shape (n_samples, n_dof, n_params), got {y.shape}"
        raise ValueError(msg)
    n, _, p = y.shape
    a = float(np.exp(-dt / window))
    # R_k = a R_{k-1} + Y_k^T Y_k  as a first-order IIR filter over samples.
    yty = np.einsum("nki,nkj->nij", y, y).reshape(n, p * p)
    w_in = np.ones(n)
    if initial is None:
        r = lfilter([1.0], [1.0, -a], yty, axis=0)
        w = lfilter([1.0], [1.0, -a], w_in)
    else:
        r0, w0 = initial
        r = lfilter([1.0], [1.0, -a], yty, axis=0, zi=a * np.reshape(r0, (1, p * p)))[0]
        w = lfilter([1.0], [1.0, -a], w_in, zi=np.array([a * float(w0)]))[0]
    return r.reshape(n, p, p), w


def unique_information(r: FloatArray) -> FloatArray:
    """Schur complements 1 / (R^-1)_ii, shape (..., n_params), for R (..., p, p).

    Examples
    --------
    >>> import numpy as np
    >>> unique_information(np.array([[2.0, 0.0], [0.0, 3.0]]))
    array([2., 3.])
    >>> float(unique_information(np.array([[1.0, 1.0], [1.0, 1.0]]))[0]) < 1e-6
    True
    """
    r = np.asarray(r, dtype=np.float64)
    diag = np.diagonal(r, axis1=-2, axis2=-1)
    scale = np.where(diag > 0, 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0)), 0.0)
    # C = D R D has a unit diagonal where the column is present; 1/(R^-1)_ii = R_ii/(C^-1)_ii.
    c = r * scale[..., :, None] * scale[..., None, :]
    p = r.shape[-1]
    eye = np.eye(p)
    c = c + _RIDGE * eye + np.where(diag > 0, 0.0, 1.0)[..., None, :] * eye
    c_inv_diag = np.diagonal(np.linalg.solve(c, np.broadcast_to(eye, c.shape)), axis1=-2, axis2=-1)
    return np.where(diag > 0, diag / c_inv_diag, 0.0)


def excitation_from_information(r: FloatArray, w: FloatArray, reference: FloatArray) -> FloatArray:
    """Excitation in [0, 1], shape (..., n_params), from R (..., p, p) and W (...).

    `reference` (n_params,) holds the reference mean square m_i of each column.
    """
    ref = np.asarray(reference, dtype=np.float64)
    denom = np.asarray(w, dtype=np.float64)[..., None] * np.where(ref > 0, ref, np.inf)
    return np.clip(unique_information(r) / denom, 0.0, 1.0)


def record_reference(y: FloatArray) -> FloatArray:
    """Unique information per sample of each parameter over a whole record, (n_params,).

    The default reference m_i of :func:`excitation`, for y (n_samples, n_dof, n_params).
    """
    y = np.asarray(y, dtype=np.float64)
    r = np.einsum("nki,nkj->ij", y, y)
    return unique_information(r) / max(1, y.shape[0])


def column_mean_square(y: FloatArray) -> FloatArray:
    """Mean square of each regressor column, shape (n_params,), for y (n, n_dof, p)."""
    return np.einsum("nki,nki->i", y, y) / max(1, y.shape[0])


def excitation(
    y: FloatArray,
    dt: float,
    window: float = 2.0,
    *,
    reference: FloatArray | None = None,
) -> FloatArray:
    """Excitation of each parameter at each sample, shape (n_samples, n_params).

    Parameters
    ----------
    y : ndarray, shape (n_samples, n_dof, n_params)
        Regressor along the motion.
    dt : float
        Sample period [s].
    window : float
        Memory of the estimator the excitation is reported for [s]; default 2 s.
    reference : ndarray, shape (n_params,), optional
        Reference unique information per sample m_i; default
        :func:`record_reference` of `y` itself.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 10, 0.01)
    >>> v = np.cos(t)
    >>> y = np.stack([np.tanh(v / 1e-3), v], axis=-1)[:, None, :]  # Coulomb, viscous
    >>> e = excitation(y, 0.01, 2.0)
    >>> bool(e[-1].min() > 0.5)     # moving both ways, as the record does on average
    True
    >>> y_one_way = np.stack([np.ones_like(t), np.full_like(t, 0.1)], axis=-1)[:, None, :]
    >>> ref = record_reference(y)    # judged against the two-way record
    >>> float(excitation(y_one_way, 0.01, 2.0, reference=ref)[-1].max()) < 1e-3   # collinear
    True
    """
    r, w = information_matrix(y, dt, window)
    ref = record_reference(y) if reference is None else reference
    return excitation_from_information(r, w, ref)
