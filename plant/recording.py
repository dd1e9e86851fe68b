"""Recordings: the in-memory form (:class:`Samples`) and the file format.

A recording is a table, CSV or Parquet (chosen by the file suffix), with

* ``t``: time [s], strictly increasing in regular steps; relative or UNIX time;
* per axis A: ``q_A`` measured position [m or rad] and ``f_A`` applied force
  [N or N m] (an axis exists when both are present); optionally ``v_A`` measured
  velocity [m/s or rad/s] and ``q_ref_A`` reference position [m or rad];
* any other column, kept as an *extra* (temperature, load, a run id, estimates
  ``theta_hat_<label>`` and truth ``theta_true_<label>`` from the simulator, ...).

The prefixes ``q_``, ``f_``, ``v_`` and ``q_ref_`` are reserved for axis columns
(axis names must not start with ``ref_``); ``theta_*`` columns are always extras.
Units: a Parquet file keeps ``df.attrs["units"]`` (column -> unit); a CSV file may
start with one comment line ``# units: t=s; q_x=m; f_x=N; ...`` (written by
:func:`write_recording`, optional on reading). Without units, axes are taken as
prismatic ("m") unless ``axis_units`` says otherwise.

Reading validates and refuses, with the file, column and 1-based data row (the
header is not counted) in the message: a missing ``t`` or no axis, non-numeric
values, NaN or infinite values (or, with ``max_gap`` [s], interpolates short gaps
linearly in time and flags the rows in the boolean extra ``interpolated``),
non-increasing or duplicated timestamps, and irregular sampling (or, with
``resample_dt`` [s], resamples every column onto a regular grid: numeric columns by
linear interpolation, others by holding the previous value). :func:`check_sampling`
refuses a sampling period too coarse for an analysis of a given bandwidth.

CSV keeps every float64 exactly (shortest round-trip repr) but re-infers the dtype of
extras on reading: a string extra that looks numeric ("007") comes back as a number;
Parquet keeps dtypes.

Writing is atomic: the file is written next to its destination under a temporary
name and moved into place with ``os.replace``, so an existing recording is never
lost or left half-written.
"""

from __future__ import annotations

import csv
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pandas as pd

from ._types import FloatArray

AXIS_UNITS: tuple[str, ...] = ("m", "rad")
SUFFIXES: tuple[str, ...] = (".csv", ".parquet", ".pq")
_FORCE_UNIT = {"m": "N", "rad": "N m"}
_VELOCITY_UNIT = {"m": "m/s", "rad": "rad/s"}
_RESERVED = ("q_ref_", "q_", "f_", "v_")
_UNITS_PREFIX = "# units:"
INTERPOLATED = "interpolated"
"""Name of the boolean extra that flags rows filled by ``max_gap`` interpolation."""
# Default relative tolerance on the sampling period.
RTOL_DT = 0.01
# Samples per period of the highest frequency an analysis needs (check_sampling).
SAMPLES_PER_PERIOD = 10.0


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False, kw_only=True)
class Samples:
    """A recording in memory: time-major arrays with named axes (SI units).

    Parameters
    ----------
    t : ndarray, shape (n_samples,)
        Time [s], strictly increasing.
    q : ndarray, shape (n_samples, n_dof)
        Measured position [m or rad].
    f : ndarray, shape (n_samples, n_dof)
        Applied generalized force [N or N m] (or the unit in ``force_units``).
    v : ndarray, shape (n_samples, n_dof), optional
        Measured velocity [m/s or rad/s].
    q_ref : ndarray, shape (n_samples, n_dof), optional
        Reference position [m or rad].
    axis_names : tuple of str
        One name per axis (columns ``q_<name>``, ...).
    axis_units : tuple of str, optional
        ``"m"`` (prismatic) or ``"rad"`` (revolute) per axis; default all ``"m"``.
    force_units : tuple of str, optional
        Unit of f per axis; default ``"N"`` for "m", ``"N m"`` for "rad" (a reader
        of a current-only data set may say ``"A"``).
    extra : mapping of str to ndarray, shape (n_samples,)
        Other columns, any dtype, kept as they are.
    extra_units : mapping of str to str
        Unit of each extra column that has one.
    source : str
        Where the samples come from (file path or a description), used in errors.

    Examples
    --------
    >>> import numpy as np
    >>> s = Samples(t=np.arange(3) * 0.001, q=np.zeros((3, 1)), f=np.ones((3, 1)),
    ...             axis_names=("x",), extra={"run": np.array(["a", "a", "b"])})
    >>> s.n_samples, s.n_dof, s.dt
    (3, 1, 0.001)
    >>> list(s.to_frame().columns)
    ['t', 'q_x', 'f_x', 'run']
    >>> s.to_frame().attrs["units"]["f_x"]
    'N'
    """

    t: FloatArray
    q: FloatArray
    f: FloatArray
    v: FloatArray | None = None
    q_ref: FloatArray | None = None
    axis_names: tuple[str, ...]
    axis_units: tuple[str, ...] | None = None
    force_units: tuple[str, ...] | None = None
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)
    extra_units: Mapping[str, str] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=np.float64)
        if t.ndim != 1:
            msg = f"t must have shape (n_samples,), got {t.shape}"
            raise ValueError(msg)
        n = t.shape[0]
        names = tuple(self.axis_names)
        if not names or any(not isinstance(a, str) or not a for a in names):
            msg = f"axis_names must be non-empty strings, got {self.axis_names!r}"
            raise ValueError(msg)
        if len(set(names)) != len(names):
            msg = f"axis_names must be unique, got {self.axis_names!r}"
            raise ValueError(msg)
        n_dof = len(names)
        if not np.all(np.isfinite(t)):
            k = int(np.flatnonzero(~np.isfinite(t))[0])
            msg = f"t must be finite, got {float(t[k])!r} at index {k}"
            raise ValueError(msg)
        if n > 1 and not np.all(np.diff(t) > 0):
            k = int(np.flatnonzero(~(np.diff(t) > 0))[0])
            msg = (
                f"t must be strictly increasing, got t[{k}] = {float(t[k])!r}, "
                f"t[{k + 1}] = {float(t[k + 1])!r}"
            )
            raise ValueError(msg)
        object.__setattr__(self, "t", _frozen(t))
        for name in ("q", "f", "v", "q_ref"):
            value = getattr(self, name)
            if value is None:
                if name in ("q", "f"):
                    msg = f"{name} is required, shape (n_samples, n_dof) = ({n}, {n_dof})"
                    raise ValueError(msg)
                continue
            arr = np.array(value, dtype=np.float64)
            if arr.shape != (n, n_dof):
                msg = f"{name} must have shape (n_samples, n_dof) = ({n}, {n_dof}), got {arr.shape}"
                raise ValueError(msg)
            if not np.all(np.isfinite(arr)):
                i, j = (int(x) for x in np.argwhere(~np.isfinite(arr))[0])
                msg = (
                    f"{name} must be finite, got {float(arr[i, j])!r} at index ({i}, {j}) "
                    f"(axis {names[j]!r})"
                )
                raise ValueError(msg)
            object.__setattr__(self, name, _frozen(arr))
        units = ("m",) * n_dof if self.axis_units is None else tuple(self.axis_units)
        if len(units) != n_dof or any(u not in AXIS_UNITS for u in units):
            msg = (
                f"axis_units must be one of {AXIS_UNITS} per axis ({n_dof}), "
                f"got {self.axis_units!r}"
            )
            raise ValueError(msg)
        if self.force_units is None:
            f_units = tuple(_FORCE_UNIT[u] for u in units)
        else:
            f_units = tuple(self.force_units)
            if len(f_units) != n_dof or any(not isinstance(u, str) for u in f_units):
                msg = (
                    f"force_units must hold one string per axis ({n_dof}), got {self.force_units!r}"
                )
                raise ValueError(msg)
        core = set(_core_columns(names))
        extra = {}
        for key, value in dict(self.extra).items():
            if not isinstance(key, str) or not key:
                msg = f"extra column names must be non-empty strings, got {key!r}"
                raise ValueError(msg)
            if key in core:
                msg = f"extra column {key!r} clashes with an axis or time column"
                raise ValueError(msg)
            arr = np.array(value)
            if arr.shape != (n,):
                msg = f"extra column {key!r} must have shape ({n},), got {arr.shape}"
                raise ValueError(msg)
            extra[key] = _frozen(arr)
        extra_units = {str(k): str(v) for k, v in dict(self.extra_units).items() if k in extra}
        object.__setattr__(self, "axis_names", names)
        object.__setattr__(self, "axis_units", units)
        object.__setattr__(self, "force_units", f_units)
        object.__setattr__(self, "extra", MappingProxyType(extra))
        object.__setattr__(self, "extra_units", MappingProxyType(extra_units))
        object.__setattr__(self, "source", str(self.source))

    # -- sizes ---------------------------------------------------------------------
    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def n_dof(self) -> int:
        """Number of axes."""
        return len(self.axis_names)

    @property
    def dt(self) -> float:
        """Median sampling period [s] (nan for fewer than 2 samples)."""
        if self.n_samples < 2:
            return math.nan
        return float(np.median(np.diff(self.t)))

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0]) if self.n_samples else 0.0

    def rows(self, start: int, stop: int) -> Samples:
        """The samples with index start <= k < stop, as new Samples (e.g. a window).

        Examples
        --------
        >>> import numpy as np
        >>> s = Samples(t=np.arange(5.0), q=np.zeros((5, 1)), f=np.zeros((5, 1)), axis_names=("x",))
        >>> s.rows(1, 3).t
        array([1., 2.])
        """
        sl = slice(start, stop)

        def cut(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[sl].copy()

        return Samples(
            t=self.t[sl].copy(),
            q=self.q[sl].copy(),
            f=self.f[sl].copy(),
            v=cut(self.v),
            q_ref=cut(self.q_ref),
            axis_names=self.axis_names,
            axis_units=self.axis_units,
            force_units=self.force_units,
            extra={k: v[sl].copy() for k, v in self.extra.items()},
            extra_units=dict(self.extra_units),
            source=self.source,
        )

    # -- frames --------------------------------------------------------------------
    def units(self) -> dict[str, str]:
        """Unit of every column of :meth:`to_frame` ("" for an extra without one)."""
        out = {"t": "s"}
        for i, a in enumerate(self.axis_names):
            u = self.axis_units[i]
            out[f"q_{a}"] = u
            if self.v is not None:
                out[f"v_{a}"] = _VELOCITY_UNIT[u]
            out[f"f_{a}"] = self.force_units[i]
            if self.q_ref is not None:
                out[f"q_ref_{a}"] = u
        for k in self.extra:
            out[k] = self.extra_units.get(k, "")
        return out

    def to_frame(self) -> pd.DataFrame:
        """The recording-format DataFrame: t, per axis q_A, v_A, f_A, q_ref_A, extras;
        ``attrs["units"]`` maps each column to its unit."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for i, a in enumerate(self.axis_names):
            cols[f"q_{a}"] = self.q[:, i]
            if self.v is not None:
                cols[f"v_{a}"] = self.v[:, i]
            cols[f"f_{a}"] = self.f[:, i]
            if self.q_ref is not None:
                cols[f"q_ref_{a}"] = self.q_ref[:, i]
        cols.update(self.extra)
        df = pd.DataFrame({k: np.array(v) for k, v in cols.items()})
        df.attrs["units"] = self.units()
        return df

    @classmethod
    def from_frame(
        cls,
        frame: pd.DataFrame,
        *,
        source: str = "DataFrame",
        axis_units: Mapping[str, str] | str | None = None,
        max_gap: float | None = None,
        resample_dt: float | None = None,
        rtol_dt: float = RTOL_DT,
    ) -> Samples:
        """Validate a recording-format DataFrame and convert it (see the module doc).

        Parameters
        ----------
        frame : DataFrame
            Columns ``t``, ``q_A``, ``f_A``, optional ``v_A``, ``q_ref_A``, extras;
            ``frame.attrs["units"]`` is used when present.
        source : str
            Name used in error messages (a file path).
        axis_units : str or mapping of axis name to str, optional
            ``"m"`` or ``"rad"`` for every axis, or per axis; overrides the units of
            ``attrs``; default from ``attrs``, else ``"m"``.
        max_gap : float, optional
            Longest run of missing (NaN / inf) values to interpolate [s], measured
            between the valid samples around it; default None refuses any.
        resample_dt : float, optional
            Resample onto t[0] + k resample_dt [s]; default None refuses irregular
            sampling.
        rtol_dt : float
            Relative tolerance on the sampling period, default 0.01.

        Examples
        --------
        >>> import pandas as pd
        >>> df = pd.DataFrame({"t": [0.0, 0.1, 0.2], "q_x": [0.0, 1.0, 2.0],
        ...                    "f_x": [1.0, float("nan"), 3.0]})
        >>> Samples.from_frame(df, max_gap=0.25).f[:, 0]
        array([1., 2., 3.])
        >>> Samples.from_frame(df)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: DataFrame: column 'f_x', data row 2 (1-based): missing value nan; ...
        """
        return _frame_to_samples(
            frame,
            source=source,
            axis_units=axis_units,
            max_gap=max_gap,
            resample_dt=resample_dt,
            rtol_dt=rtol_dt,
        )


def _core_columns(names: tuple[str, ...]) -> list[str]:
    out = ["t"]
    for a in names:
        out += [f"q_{a}", f"v_{a}", f"f_{a}", f"q_ref_{a}"]
    return out


# -- validation ----------------------------------------------------------------------
class _Where:
    """Formats locations for error messages: file, column (and its origin), row."""

    def __init__(self, source: str, origins: Mapping[str, str] | None, row_offset: int) -> None:
        self.source = source
        self.origins = dict(origins or {})
        self.row_offset = row_offset

    def col(self, name: str) -> str:
        origin = self.origins.get(name)
        return f"column {name!r}" + (f" ({origin})" if origin else "")

    def row(self, k: int) -> str:
        return f"data row {self.row_offset + k + 1} (1-based)"

    def error(self, text: str) -> ValueError:
        return ValueError(f"{self.source}: {text}")


def _axes_of(columns: list[str], where: _Where) -> tuple[str, ...]:
    """Axis names from the column names; refuses orphan axis columns."""
    axes = [c[2:] for c in columns if c.startswith("q_") and not c.startswith("q_ref_")]
    for a in axes:
        if not a:
            raise where.error("column 'q_' has no axis name after the prefix")
        if f"f_{a}" not in columns:
            raise where.error(
                f"{where.col('q_' + a)} has no matching force column 'f_{a}' "
                f"(an axis needs both q_<axis> and f_<axis>)"
            )
    for c in columns:
        if c.startswith("theta_"):
            continue
        for prefix in ("f_", "v_", "q_ref_"):
            if c.startswith(prefix) and c[len(prefix) :] not in axes:
                raise where.error(
                    f"{where.col(c)} has no matching position column 'q_{c[len(prefix) :]}' "
                    f"(the prefixes q_, f_, v_, q_ref_ are reserved for axis columns)"
                )
    if not axes:
        raise where.error(
            f"no axis: expected columns q_<axis> and f_<axis> (with t); found {columns}"
        )
    return tuple(axes)


def _numeric(series: pd.Series, name: str, where: _Where) -> FloatArray:
    """The column as float64, refusing non-numeric values with their row."""
    dtype = series.dtype
    if pd.api.types.is_bool_dtype(dtype):
        raise where.error(f"{where.col(name)}: expected numbers, got a boolean column")
    if pd.api.types.is_numeric_dtype(dtype):
        return series.to_numpy(dtype=np.float64, na_value=np.nan)
    coerced = pd.to_numeric(series, errors="coerce")
    bad = coerced.isna().to_numpy() & series.notna().to_numpy()
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise where.error(
            f"{where.col(name)}, {where.row(k)}: non-numeric value {series.iloc[k]!r}"
        )
    return coerced.to_numpy(dtype=np.float64, na_value=np.nan)


def _check_time(t: FloatArray, where: _Where) -> None:
    bad = ~np.isfinite(t)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise where.error(
            f"{where.col('t')}, {where.row(k)}: missing or infinite time {float(t[k])!r}"
        )
    d = np.diff(t)
    bad = ~(d > 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        if d[k] == 0:
            raise where.error(
                f"{where.col('t')}, {where.row(k + 1)}: duplicated timestamp {float(t[k + 1])!r} "
                f"(same as {where.row(k)})"
            )
        raise where.error(
            f"{where.col('t')}, {where.row(k + 1)}: timestamps must increase, got "
            f"{float(t[k + 1])!r} after {float(t[k])!r}"
        )


def _fill_gaps(
    t: FloatArray, x: FloatArray, name: str, where: _Where, max_gap: float | None
) -> FloatArray | None:
    """Refuse NaN / inf, or interpolate runs no longer than max_gap [s].

    Returns the mask of filled rows (None when nothing was missing).
    """
    bad = ~np.isfinite(x)
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[0])
    if max_gap is None:
        raise where.error(
            f"{where.col(name)}, {where.row(k)}: missing value {float(x[k])!r}; "
            f"pass max_gap= [s] to interpolate short gaps"
        )
    # runs of bad samples: [start, stop)
    edges = np.diff(np.concatenate(([0], bad.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    for s0, s1 in zip(starts, stops, strict=True):  # loop over gaps, not samples
        if s0 == 0 or s1 == len(x):
            raise where.error(
                f"{where.col(name)}, {where.row(int(s0))}: missing value {float(x[s0])!r} at the "
                f"{'start' if s0 == 0 else 'end'} of the recording cannot be interpolated"
            )
        length = t[s1] - t[s0 - 1]
        if length > max_gap:
            raise where.error(
                f"{where.col(name)}, {where.row(int(s0))}: gap of {s1 - s0} missing value(s) "
                f"spans {length:.6g} s, longer than max_gap = {max_gap:.6g} s"
            )
    good = ~bad
    x[bad] = np.interp(t[bad], t[good], x[good])  # x is the caller's own copy
    return bad


def _check_regular(t: FloatArray, where: _Where, rtol: float, dt: float | None = None) -> float:
    """The sampling period; refuses steps off it by more than rtol."""
    d = np.diff(t)
    if dt is None:
        if d.size == 0:
            return math.nan
        dt = float(np.median(d))
    bad = np.abs(d - dt) > rtol * dt
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise where.error(
            f"{where.col('t')}, {where.row(k + 1)}: irregular sampling, step {d[k]:.6g} s "
            f"after {where.row(k)} where the sampling period is {dt:.6g} s (tolerance "
            f"{rtol:.0%}); pass resample_dt= [s] to resample"
        )
    return dt


def _resample(
    t: FloatArray, core: dict[str, FloatArray], extra: dict[str, np.ndarray], dt: float
) -> tuple[FloatArray, dict[str, FloatArray], dict[str, np.ndarray]]:
    n = int(math.floor((t[-1] - t[0]) / dt * (1.0 + 1e-12))) + 1
    tg = t[0] + np.arange(n) * dt
    core_out = {k: np.interp(tg, t, v) for k, v in core.items()}
    hold = np.clip(np.searchsorted(t, tg, side="right") - 1, 0, len(t) - 1)
    extra_out = {}
    for k, v in extra.items():
        if v.dtype.kind == "f":
            extra_out[k] = np.interp(tg, t, v)
        else:
            extra_out[k] = v[hold]
    return tg, core_out, extra_out


def _axis_units(
    axes: tuple[str, ...],
    attrs_units: Mapping[str, str],
    axis_units: Mapping[str, str] | str | None,
    where: _Where,
) -> tuple[str, ...]:
    if isinstance(axis_units, str):
        given = dict.fromkeys(axes, axis_units)
    else:
        given = dict(axis_units or {})
        unknown = sorted(set(given) - set(axes))
        if unknown:
            raise where.error(f"axis_units names axes {unknown} that the recording lacks: {axes}")
    out = []
    for a in axes:
        u = given.get(a, attrs_units.get(f"q_{a}", "m"))
        if u not in AXIS_UNITS:
            raise where.error(f"{where.col('q_' + a)}: unit must be one of {AXIS_UNITS}, got {u!r}")
        out.append(u)
    return tuple(out)


def _frame_to_samples(
    frame: pd.DataFrame,
    *,
    source: str,
    axis_units: Mapping[str, str] | str | None = None,
    max_gap: float | None = None,
    resample_dt: float | None = None,
    rtol_dt: float = RTOL_DT,
    origins: Mapping[str, str] | None = None,
    row_offset: int = 0,
    expected_dt: float | None = None,
    t_before: float | None = None,
    force_units: tuple[str, ...] | None = None,
) -> Samples:
    """Validate a recording-format frame (the shared path of every reader)."""
    where = _Where(source, origins, row_offset)
    if not isinstance(frame, pd.DataFrame):
        msg = f"{source}: expected a pandas DataFrame, got {type(frame).__name__}"
        raise TypeError(msg)
    columns = [str(c) for c in frame.columns]
    if len(set(columns)) != len(columns):
        dup = sorted({c for c in columns if columns.count(c) > 1})
        raise where.error(f"duplicated column name(s) {dup}")
    attrs_units = dict(frame.attrs.get("units", {}) or {})
    frame = frame.set_axis(columns, axis=1)
    if max_gap is not None and not (math.isfinite(max_gap) and max_gap > 0):
        msg = f"max_gap must be > 0 [s] or None, got {max_gap!r}"
        raise ValueError(msg)
    if resample_dt is not None and not (math.isfinite(resample_dt) and resample_dt > 0):
        msg = f"resample_dt must be > 0 [s] or None, got {resample_dt!r}"
        raise ValueError(msg)
    if not (0 < rtol_dt < 1):
        msg = f"rtol_dt must be in (0, 1), got {rtol_dt!r}"
        raise ValueError(msg)
    if "t" not in columns:
        raise where.error(f"missing column 't' (time [s]); found {columns}")
    axes = _axes_of(columns, where)
    if len(frame) == 0:
        raise where.error("no data rows")
    t = _numeric(frame["t"], "t", where)
    _check_time(t, where)
    if t_before is not None and not t[0] > t_before:
        raise where.error(
            f"{where.col('t')}, {where.row(0)}: timestamps must increase, got {float(t[0])!r} "
            f"after {t_before!r}"
        )
    names = ["q", "v", "f", "q_ref"]
    core: dict[str, FloatArray] = {}
    filled = np.zeros(len(t), dtype=bool)
    for a in axes:
        for kind in names:
            col = f"{kind}_{a}"
            if col not in frame.columns:
                continue
            x = _numeric(frame[col], col, where)
            if max_gap is not None and not np.all(np.isfinite(x)):
                x = x.copy()  # pandas hands out read-only views
            mask = _fill_gaps(t, x, col, where, max_gap)
            if mask is not None:
                filled |= mask
            core[col] = x
    core_set = set(core) | {"t"}
    extra: dict[str, np.ndarray] = {}
    for c in columns:
        if c in core_set:
            continue
        series = frame[c]
        if pd.api.types.is_numeric_dtype(series.dtype) or pd.api.types.is_bool_dtype(series.dtype):
            extra[c] = series.to_numpy()
        else:
            extra[c] = series.to_numpy(dtype=object)
    if filled.any():
        prior = extra.get(INTERPOLATED)
        extra[INTERPOLATED] = filled if prior is None else (np.asarray(prior, dtype=bool) | filled)
    if resample_dt is None:
        if expected_dt is not None and t_before is not None:
            # the step from the previous chunk's last row counts too
            before = _Where(source, origins, row_offset - 1)
            _check_regular(np.concatenate(([t_before], t)), before, rtol_dt, expected_dt)
        else:
            _check_regular(t, where, rtol_dt, expected_dt)
    else:
        t, core, extra = _resample(t, core, extra, resample_dt)
    units = _axis_units(axes, attrs_units, axis_units, where)
    if force_units is None:
        force_units = tuple(
            attrs_units.get(f"f_{a}", _FORCE_UNIT[u]) for a, u in zip(axes, units, strict=True)
        )

    def stack(kind: str) -> FloatArray | None:
        cols = [f"{kind}_{a}" for a in axes]
        if not all(c in core for c in cols):
            missing = [c for c in cols if c not in core]
            present = [c for c in cols if c in core]
            if present:
                raise where.error(
                    f"columns {missing} are missing while {present} are present: "
                    f"give {kind}_<axis> for every axis or for none"
                )
            return None
        return np.stack([core[c] for c in cols], axis=1)

    return Samples(
        t=t,
        q=stack("q"),
        f=stack("f"),
        v=stack("v"),
        q_ref=stack("q_ref"),
        axis_names=axes,
        axis_units=units,
        force_units=force_units,
        extra=extra,
        extra_units={k: str(v) for k, v in attrs_units.items() if k in extra and v},
        source=source,
    )


def check_sampling(
    samples: Samples, bandwidth: float, *, samples_per_period: float = SAMPLES_PER_PERIOD
) -> None:
    """Refuse a recording sampled too coarsely for an analysis up to `bandwidth` [Hz].

    The analysis needs at least `samples_per_period` samples per period of its
    highest frequency: dt <= 1 / (samples_per_period * bandwidth). Offline
    identification asks for its position-filter cutoff (by default 1 / (10 dt)).

    Examples
    --------
    >>> import numpy as np
    >>> s = Samples(t=np.arange(10) * 0.04, q=np.zeros((10, 1)), f=np.zeros((10, 1)),
    ...             axis_names=("x",), source="slow.csv")
    >>> check_sampling(s, 2.5)
    >>> check_sampling(s, 20.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: slow.csv: column 't': sampling period 0.04 s ... it needs dt <= 0.005 s ...
    """
    if not (math.isfinite(bandwidth) and bandwidth > 0):
        msg = f"bandwidth must be > 0 [Hz], got {bandwidth!r}"
        raise ValueError(msg)
    if not (math.isfinite(samples_per_period) and samples_per_period >= 2):
        msg = f"samples_per_period must be >= 2 (Nyquist), got {samples_per_period!r}"
        raise ValueError(msg)
    if samples.n_samples < 2:
        msg = f"{samples.source}: column 't': fewer than 2 samples, no sampling period"
        raise ValueError(msg)
    dt = samples.dt
    limit = 1.0 / (samples_per_period * bandwidth)
    if dt > limit * (1.0 + 1e-9):
        msg = (
            f"{samples.source}: column 't': sampling period {dt:.6g} s (step between data "
            f"rows 1 and 2) is too coarse for an analysis up to {bandwidth:.6g} Hz: it needs "
            f"dt <= {limit:.6g} s ({samples_per_period:.6g} samples per period)"
        )
        raise ValueError(msg)


# -- files ---------------------------------------------------------------------------
def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        msg = f"{path}: unknown recording format {path.suffix!r}; use one of {SUFFIXES}"
        raise ValueError(msg)
    return suffix


def _read_units_line(path: Path) -> dict[str, str] | None:
    with path.open("r", encoding="utf-8") as fh:
        first = fh.readline()
    if not first.startswith("#"):
        return None
    if not first.startswith(_UNITS_PREFIX):
        msg = (
            f"{path}: line 1: a comment line must read '{_UNITS_PREFIX} column=unit; ...', "
            f"got {first.strip()!r}"
        )
        raise ValueError(msg)
    units = {}
    for item in first[len(_UNITS_PREFIX) :].split(";"):
        item = item.strip()
        if not item:
            continue
        key, sep, value = item.partition("=")
        if not sep:
            msg = f"{path}: line 1: units entry {item!r} must read column=unit"
            raise ValueError(msg)
        units[key.strip()] = value.strip()
    return units


def _check_header(path: Path, skip: int) -> None:
    """Refuse duplicated names in a CSV header (pandas would rename them 't.1')."""
    with path.open("r", encoding="utf-8", newline="") as fh:
        for _ in range(skip):
            fh.readline()
        header = next(csv.reader(fh), [])
    seen = set()
    for name in header:
        if name in seen:
            msg = f"{path}: duplicated column name {name!r} in the header"
            raise ValueError(msg)
        seen.add(name)


def _read_frame(path: Path) -> pd.DataFrame:
    suffix = _suffix(path)
    if not path.is_file():
        msg = f"{path}: no such recording file"
        raise FileNotFoundError(msg)
    if suffix == ".csv":
        units = _read_units_line(path)
        _check_header(path, 0 if units is None else 1)
        try:
            df = pd.read_csv(path, skiprows=1 if units is not None else 0)
        except pd.errors.EmptyDataError:
            msg = f"{path}: empty file, expected a header with t, q_<axis>, f_<axis>"
            raise ValueError(msg) from None
        except pd.errors.ParserError as exc:
            msg = f"{path}: not a readable CSV table: {exc}"
            raise ValueError(msg) from None
        if units is not None:
            df.attrs["units"] = units
        return df
    try:
        return pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several types for a broken file
        msg = f"{path}: not a readable Parquet file: {exc}"
        raise ValueError(msg) from exc


def read_recording(
    path: str | os.PathLike[str],
    *,
    axis_units: Mapping[str, str] | str | None = None,
    max_gap: float | None = None,
    resample_dt: float | None = None,
    rtol_dt: float = RTOL_DT,
) -> Samples:
    """Read and validate a recording (CSV or Parquet, by suffix) into Samples.

    Parameters
    ----------
    path : path-like
        ``.csv``, ``.parquet`` or ``.pq`` file.
    axis_units, max_gap, resample_dt, rtol_dt
        As for :meth:`Samples.from_frame`.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> s = Samples(t=np.arange(4) * 0.001, q=np.zeros((4, 1)), f=np.ones((4, 1)),
    ...             axis_names=("x",))
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.csv"
    >>> write_recording(s, path)
    >>> print(path.read_text().splitlines()[0])
    # units: t=s; q_x=m; f_x=N
    >>> read_recording(path).f[:, 0]
    array([1., 1., 1., 1.])
    """
    path = Path(path)
    frame = _read_frame(path)
    return _frame_to_samples(
        frame,
        source=str(path),
        axis_units=axis_units,
        max_gap=max_gap,
        resample_dt=resample_dt,
        rtol_dt=rtol_dt,
    )


def iter_recording(
    path: str | os.PathLike[str],
    *,
    chunk_rows: int = 100_000,
    axis_units: Mapping[str, str] | str | None = None,
    rtol_dt: float = RTOL_DT,
) -> Iterator[Samples]:
    """Read a long recording in chunks of `chunk_rows` rows, each validated as Samples.

    Memory stays bounded by one chunk. Validation is that of :func:`read_recording`
    with row numbers counted from the start of the file, continuity of t and of its
    sampling period checked across chunks; gaps and irregular sampling are refused
    (interpolation and resampling need the whole record: use read_recording).

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> s = Samples(t=np.arange(10) * 0.001, q=np.zeros((10, 1)), f=np.ones((10, 1)),
    ...             axis_names=("x",))
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.parquet"
    >>> write_recording(s, path)
    >>> [c.n_samples for c in iter_recording(path, chunk_rows=4)]
    [4, 4, 2]
    """
    path = Path(path)
    _suffix(path)
    if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, int) or chunk_rows < 2:
        msg = f"chunk_rows must be an integer >= 2, got {chunk_rows!r}"
        raise ValueError(msg)
    if not path.is_file():
        msg = f"{path}: no such recording file"
        raise FileNotFoundError(msg)
    offset = 0
    t_before: float | None = None
    dt: float | None = None
    for frame in _frames(path, chunk_rows):
        s = _frame_to_samples(
            frame,
            source=str(path),
            axis_units=axis_units,
            rtol_dt=rtol_dt,
            row_offset=offset,
            expected_dt=dt,
            t_before=t_before,
        )
        if dt is None and s.n_samples >= 2:
            dt = s.dt
        t_before = float(s.t[-1])
        offset += s.n_samples
        yield s


def _frames(path: Path, chunk_rows: int) -> Iterator[pd.DataFrame]:
    if _suffix(path) == ".csv":
        units = _read_units_line(path)
        _check_header(path, 0 if units is None else 1)
        reader = pd.read_csv(path, skiprows=1 if units is not None else 0, chunksize=chunk_rows)
        with reader:
            for df in reader:
                if units is not None:
                    df.attrs["units"] = units
                yield df
        return
    import pyarrow.parquet as pq

    pf = pq.ParquetFile(path)
    meta = pf.schema_arrow.metadata or {}
    units = {}
    if b"PANDAS_ATTRS" in meta:
        units = json.loads(meta[b"PANDAS_ATTRS"]).get("units", {})
    for batch in pf.iter_batches(batch_size=chunk_rows):
        df = batch.to_pandas()
        df.attrs["units"] = units
        yield df


def write_recording(data: Samples | pd.DataFrame, path: str | os.PathLike[str]) -> None:
    """Write Samples (or a recording-format DataFrame, validated first) atomically.

    The format follows the suffix (``.csv``: with a leading ``# units:`` comment line;
    ``.parquet`` / ``.pq``: units in the pandas attrs metadata). The file is written
    to a temporary file in the same folder and moved into place with os.replace.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> s = Samples(t=np.arange(3) * 0.01, q=np.zeros((3, 1)), f=np.ones((3, 1)),
    ...             axis_names=("y",), extra={"theta_hat_coulomb_y": np.full(3, 4.0)})
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "sim.parquet"
    >>> write_recording(s, path)
    >>> list(read_recording(path).extra)
    ['theta_hat_coulomb_y']
    """
    path = Path(path)
    suffix = _suffix(path)
    if isinstance(data, pd.DataFrame):
        data = _frame_to_samples(data, source="DataFrame to write")
    if not isinstance(data, Samples):
        msg = f"data must be Samples or a DataFrame, got {type(data).__name__}"
        raise TypeError(msg)
    if not path.parent.is_dir():
        msg = f"{path}: folder {path.parent} does not exist"
        raise FileNotFoundError(msg)
    frame = data.to_frame()
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w" if suffix == ".csv" else "wb") as fh:
            if suffix == ".csv":
                units = frame.attrs["units"]
                fh.write(
                    _UNITS_PREFIX + " " + "; ".join(f"{k}={v}" for k, v in units.items()) + "\n"
                )
                frame.to_csv(fh, index=False, lineterminator="\n")
            else:
                frame.to_parquet(fh, index=False)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


__all__ = [
    "AXIS_UNITS",
    "INTERPOLATED",
    "SUFFIXES",
    "Samples",
    "check_sampling",
    "iter_recording",
    "read_recording",
    "write_recording",
]
