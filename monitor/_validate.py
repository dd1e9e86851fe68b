"""Input checks for the monitor package (messages name the argument and the unit)."""

from __future__ import annotations

import math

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
        where = tuple(int(i) for i in bad)
        msg = f"{name} must be finite, got {arr[tuple(bad)]!r} at index {where}"
        raise ValueError(msg)
    return arr


def as_vector(x: object, n: int, name: str, *, finite: bool = True) -> FloatArray:
    """Return `x` as a float64 vector of shape (n,) (finite unless told otherwise)."""
    arr = as_array(x, name, ndim=1, finite=finite)
    if arr.shape != (n,):
        msg = f"{name} must have shape ({n},), got {arr.shape}"
        raise ValueError(msg)
    return arr


def as_float(x: object, name: str) -> float:
    """Return `x` as a finite Python float."""
    try:
        value = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        msg = f"{name} must be a number, got {type(x).__name__}"
        raise TypeError(msg) from exc
    if not math.isfinite(value):
        msg = f"{name} must be finite, got {value!r}"
        raise ValueError(msg)
    return value


def positive(x: object, name: str, unit: str = "") -> float:
    """Return `x` as a float > 0, else raise ValueError naming `name` and `unit`."""
    value = as_float(x, name)
    if not value > 0:
        msg = f"{name} must be > 0{_unit(unit)}, got {value!r}"
        raise ValueError(msg)
    return value


def non_negative(x: object, name: str, unit: str = "") -> float:
    """Return `x` as a float >= 0."""
    value = as_float(x, name)
    if not value >= 0:
        msg = f"{name} must be >= 0{_unit(unit)}, got {value!r}"
        raise ValueError(msg)
    return value


def open_unit(x: object, name: str) -> float:
    """Return `x` as a float strictly inside (0, 1)."""
    value = as_float(x, name)
    if not 0.0 < value < 1.0:
        msg = f"{name} must be in (0, 1), got {value!r}"
        raise ValueError(msg)
    return value


def integer(x: object, name: str, *, minimum: int, maximum: int | None = None) -> int:
    """Return `x` as an int in [minimum, maximum]."""
    if isinstance(x, bool) or not isinstance(x, int | np.integer):
        msg = f"{name} must be an integer, got {type(x).__name__}"
        raise TypeError(msg)
    value = int(x)
    if value < minimum or (maximum is not None and value > maximum):
        upper = "" if maximum is None else f" and <= {maximum}"
        msg = f"{name} must be >= {minimum}{upper}, got {value}"
        raise ValueError(msg)
    return value


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""
