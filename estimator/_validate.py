"""Input checks for the estimator package (messages name the argument)."""

from __future__ import annotations

import numpy as np

from ._types import FloatArray


def as_array(x: object, name: str, *, ndim: int | None = None, finite: bool = True) -> FloatArray:
    """Return `x` as a float64 array, refusing wrong ndim or non-finite values."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        msg = f"{name} must be numeric, got {type(x).__name__}"
        raise TypeError(msg) from exc
    if ndim is not None and arr.ndim != ndim:
        msg = f"{name} must have {ndim} dimension(s), got shape {arr.shape}"
        raise ValueError(msg)
    if finite and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        index = tuple(int(i) for i in bad)
        msg = f"{name} must be finite, got {float(arr[tuple(bad)])!r} at index {index}"
        raise ValueError(msg)
    return arr


def as_vector(x: object, n: int, name: str) -> FloatArray:
    """Return `x` as a finite float64 vector of shape (n,)."""
    arr = as_array(x, name, ndim=1)
    if arr.shape != (n,):
        msg = f"{name} must have shape ({n},), got {arr.shape}"
        raise ValueError(msg)
    return arr


def as_spd(x: object, n: int, name: str) -> FloatArray:
    """Return `x` as a symmetric positive definite (n, n) matrix.

    A scalar or a vector of length n is taken as a diagonal matrix.
    """
    arr = as_array(x, name)
    if arr.ndim == 0:
        arr = np.eye(n) * float(arr)
    elif arr.ndim == 1:
        if arr.shape != (n,):
            msg = f"{name} as a diagonal must have shape ({n},), got {arr.shape}"
            raise ValueError(msg)
        arr = np.diag(arr)
    if arr.shape != (n, n):
        msg = f"{name} must have shape ({n}, {n}), got {arr.shape}"
        raise ValueError(msg)
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(arr).max()))):
        asym = float(np.abs(arr - arr.T).max())
        msg = f"{name} must be symmetric, got max |{name} - {name}^T| = {asym:.3g}"
        raise ValueError(msg)
    smallest = float(np.linalg.eigvalsh(arr)[0])
    if not smallest > 0.0:
        msg = (
            f"{name} must be positive definite (seed section 3.5), "
            f"got smallest eigenvalue {smallest:.6g}"
        )
        raise ValueError(msg)
    return arr
