"""Finding and reading recordings of any supported kind, and ordering them into a history.

Shared by ``torquewatch analyze``, ``explain`` and the service's uploads. A path may be

* a file in the recording format (``.csv``, ``.parquet``, ``.pq``; see
  :mod:`plant.recording`); a ``.csv`` without a ``t`` column whose header has the
  Cranfield actuator columns (``set_point``, ``position_error``, ``current``, ...) is
  read as a Cranfield file;
* a MATLAB ``.mat`` file, told apart by its variables: ``qm``, ``qg``, ``vir`` and
  ``gtau`` make an EMPS record, a struct ``rec`` a KUKA KR300 recording;
* a Schunk measurement folder (``trajectory.csv``, ``input.csv``, ``time.csv``);
* a folder: every file in it with one of the suffixes above and every Schunk
  ``measurement_<k>`` subfolder (not recursive; hidden files skipped).

The same file given twice counts once. :func:`history_order` orders recordings of one
machine: by UNIX start time (t[0] >= :data:`UNIX_TIME_MIN`), else a ``date`` column,
else a ``run`` column, else the path in natural order (``run_2`` before ``run_10``).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .datasets import read_cranfield, read_emps, read_kuka, read_schunk
from .recording import SUFFIXES, Samples, iter_recording, read_recording

#: Start times at or after this are taken as UNIX time [s] (1973-03-03).
UNIX_TIME_MIN = 1e8
#: Kinds of recording :func:`find_recordings` tells apart.
SOURCE_KINDS: tuple[str, ...] = ("recording", "emps", "kuka", "schunk", "cranfield")

_MAT_SUFFIX = ".mat"
_SCHUNK_FILES = ("trajectory.csv", "input.csv", "time.csv")
_CRANFIELD_HEADER = ("set_point", "position_error", "current", "group", "time")


# -- finding recordings ------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class RecordingSource:
    """One recording to analyse: its path and how to read it (:data:`SOURCE_KINDS`)."""

    path: str
    kind: str

    @property
    def name(self) -> str:
        """The file or folder name."""
        return Path(self.path).name


def _csv_header(path: Path) -> list[str]:
    try:
        with path.open("r", encoding="utf-8", newline="") as fh:
            line = fh.readline()
            if line.startswith("#"):
                line = fh.readline()
    except UnicodeDecodeError:
        msg = f"{path}: not a readable CSV text file"
        raise ValueError(msg) from None
    return [c.strip().strip('"') for c in line.strip().split(",")]


def _classify_file(path: Path) -> RecordingSource:
    suffix = path.suffix.lower()
    if suffix == _MAT_SUFFIX:
        import scipy.io

        try:
            names = {name for name, _, _ in scipy.io.whosmat(path)}
        except Exception:  # whosmat fails on some valid struct files: load them
            try:
                names = {k for k in scipy.io.loadmat(path) if not k.startswith("__")}
            except Exception as exc:  # scipy raises several types for a broken file
                msg = f"{path}: not a readable MATLAB file: {exc}"
                raise ValueError(msg) from exc
        if "rec" in names:
            return RecordingSource(str(path), "kuka")
        if {"qm", "qg", "vir", "gtau"} <= names:
            return RecordingSource(str(path), "emps")
        msg = (f"{path}: a .mat file that is neither an EMPS record (variables qm, qg, vir, "
               f"gtau) nor a KUKA recording (struct rec); found {sorted(names)}")
        raise ValueError(msg)
    if suffix == ".csv":
        header = _csv_header(path)
        if "t" not in header and all(c in header for c in _CRANFIELD_HEADER):
            return RecordingSource(str(path), "cranfield")
        return RecordingSource(str(path), "recording")
    if suffix in SUFFIXES:
        return RecordingSource(str(path), "recording")
    msg = (f"{path}: unknown recording format {path.suffix!r}; use one of "
           f"{(*SUFFIXES, _MAT_SUFFIX)} or a Schunk measurement folder")
    raise ValueError(msg)


def _is_schunk_measurement(folder: Path) -> bool:
    return all((folder / n).is_file() for n in _SCHUNK_FILES)


def find_recordings(paths: Sequence[str | os.PathLike[str]]) -> tuple[RecordingSource, ...]:
    """The recordings named by `paths` (files and folders; see the module doc).

    Raises
    ------
    FileNotFoundError
        A path does not exist.
    ValueError
        No path given, a file of unknown format, or a folder without recordings.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> for name in ("run_10.csv", "run_2.parquet", "notes.txt"):
    ...     _ = (root / name).write_text("t,q_x,f_x\\n")
    >>> [(s.name, s.kind) for s in find_recordings([root])]
    [('run_2.parquet', 'recording'), ('run_10.csv', 'recording')]
    """
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    if not paths:
        msg = "no recording given: name at least one file or folder"
        raise ValueError(msg)
    found: list[RecordingSource] = []
    seen: set[str] = set()

    def add(src: RecordingSource) -> None:
        key = os.path.realpath(src.path)
        if key not in seen:
            seen.add(key)
            found.append(src)

    for raw in paths:
        path = Path(raw)
        if not path.exists():
            msg = f"{path}: no such file or folder"
            raise FileNotFoundError(msg)
        if path.is_file():
            add(_classify_file(path))
            continue
        if _is_schunk_measurement(path):
            add(RecordingSource(str(path), "schunk"))
            continue
        entries = sorted((p for p in path.iterdir() if not p.name.startswith(".")),
                         key=lambda p: natural_key(p.name))
        n_before = len(found)
        for p in entries:
            if p.is_dir() and re.fullmatch(r"measurement_\d+", p.name) and (
                _is_schunk_measurement(p)
            ):
                add(RecordingSource(str(p), "schunk"))
            elif p.is_file() and p.suffix.lower() in (*SUFFIXES, _MAT_SUFFIX):
                add(_classify_file(p))
        if len(found) == n_before:
            msg = (f"{path}: no recordings in this folder (looked for "
                   f"{', '.join('*' + s for s in (*SUFFIXES, _MAT_SUFFIX))} files and Schunk "
                   "measurement folders)")
            raise ValueError(msg)
    return tuple(found)


def natural_key(text: str) -> tuple:
    """Sort key ordering the digits of `text` numerically (``run_2`` before ``run_10``).

    Examples
    --------
    >>> sorted(["run_10", "run_2", "run_1b"], key=natural_key)
    ['run_1b', 'run_2', 'run_10']
    """
    parts = re.split(r"(\d+)", text)
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in parts)


# -- reading ----------------------------------------------------------------------------
def read_source(source: RecordingSource) -> Samples:
    """The whole of a recording as Samples (every kind; :func:`iter_source` reads a
    recording-format file in chunks instead)."""
    if source.kind == "recording":
        return read_recording(source.path)
    readers = {"emps": read_emps, "kuka": read_kuka, "schunk": read_schunk,
               "cranfield": read_cranfield}
    return readers[source.kind](source.path)


def iter_source(source: RecordingSource, chunk_rows: int,
                axis_units: str | Mapping[str, str] | None = None) -> Iterator[Samples]:
    """The recording in time-contiguous, validated chunks of at most `chunk_rows` rows.

    `axis_units` (``"m"``, ``"rad"`` or per axis) applies to recording-format files
    without units; errors name the file.
    """
    if source.kind == "recording":
        units = dict(axis_units) if isinstance(axis_units, Mapping) else axis_units
        try:
            yield from iter_recording(source.path, chunk_rows=chunk_rows, axis_units=units)
        except FileNotFoundError:
            raise
        except (ValueError, OSError) as exc:  # pyarrow's errors do not name the file
            if source.path in str(exc):
                raise
            kind = "Parquet" if Path(source.path).suffix.lower() != ".csv" else "CSV"
            msg = f"{source.path}: not a readable {kind} recording: {exc}"
            raise ValueError(msg) from exc
        return
    whole = read_source(source)
    for k in range(0, whole.n_samples, chunk_rows):
        yield whole.rows(k, min(whole.n_samples, k + chunk_rows))


@dataclass(frozen=True, slots=True, kw_only=True)
class RecordingProbe:
    """What the first rows of a recording tell: start time, axes, ordering keys."""

    t0: float
    axis_names: tuple[str, ...]
    axis_units: tuple[str, ...]
    date: object
    run: object


def _first_value(samples: Samples, name: str) -> object:
    if name not in samples.extra or samples.n_samples == 0:
        return None
    value = samples.extra[name][0]
    return value.item() if isinstance(value, np.generic) else value


def count_rows(source: RecordingSource) -> int | None:
    """Data rows of a recording-format file (Parquet metadata, CSV line count)."""
    path = Path(source.path)
    if source.kind != "recording":
        return None
    if path.suffix.lower() == ".csv":
        n = 0
        with path.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                n += block.count(b"\n")
        with path.open("r", encoding="utf-8") as fh:
            header_lines = 2 if fh.readline().startswith("#") else 1
        return max(0, n - header_lines + 1)
    try:
        import pyarrow.parquet as pq

        return int(pq.ParquetFile(path).metadata.num_rows)
    except Exception:  # a broken file is reported by the reader
        return None


def probe_source(source: RecordingSource,
                 axis_units: str | Mapping[str, str] | None = None) -> RecordingProbe:
    """Start time, axes and ordering keys of a recording (reads its first rows)."""
    first: Samples | None = None
    for chunk in iter_source(source, 64, axis_units):
        first = chunk
        break
    if first is None:  # pragma: no cover - the readers refuse empty files
        msg = f"{source.path}: no data rows"
        raise ValueError(msg)
    return RecordingProbe(
        t0=float(first.t[0]),
        axis_names=first.axis_names,
        axis_units=first.axis_units,
        date=_first_value(first, "date"),
        run=_first_value(first, "run"),
    )


def _date_seconds(value: object, source: RecordingSource) -> float:
    import pandas as pd

    try:
        numeric = isinstance(value, int | float | np.integer | np.floating)
        if numeric and not isinstance(value, bool):
            return float(value)
        stamp = pd.Timestamp(str(value))
    except (ValueError, TypeError) as exc:
        msg = (f"{source.path}: column 'date', data row 1: {value!r} is not a date "
               f"(ISO 8601 text or UNIX seconds): {exc}")
        raise ValueError(msg) from None
    if stamp is pd.NaT:
        msg = f"{source.path}: column 'date', data row 1: missing date"
        raise ValueError(msg)
    if stamp.tzinfo is not None:
        stamp = stamp.tz_convert("UTC").tz_localize(None)
    return float(stamp.value) / 1e9


def history_order(sources: Sequence[RecordingSource],
                  probes: Sequence[RecordingProbe]) -> tuple[list[int], str]:
    """Indices of `sources` in history order, and the rule used (see the module doc):
    ``unix_start_time``, ``date_column``, ``run_column`` or ``file_name``; ties broken
    by the path."""
    idx = list(range(len(sources)))
    path_key = {i: natural_key(sources[i].path) for i in idx}
    if all(p.t0 >= UNIX_TIME_MIN for p in probes):
        return sorted(idx, key=lambda i: (probes[i].t0, path_key[i])), "unix_start_time"
    if all(p.date is not None for p in probes):
        secs = {i: _date_seconds(probes[i].date, sources[i]) for i in idx}
        return sorted(idx, key=lambda i: (secs[i], path_key[i])), "date_column"
    if all(p.run is not None for p in probes):
        def run_key(i: int) -> tuple:
            r = probes[i].run
            if isinstance(r, int | float) and not isinstance(r, bool):
                return (0, float(r), (), path_key[i])
            return (1, 0.0, natural_key(str(r)), path_key[i])

        return sorted(idx, key=run_key), "run_column"
    return sorted(idx, key=lambda i: path_key[i]), "file_name"


__all__ = [
    "SOURCE_KINDS",
    "UNIX_TIME_MIN",
    "RecordingProbe",
    "RecordingSource",
    "count_rows",
    "find_recordings",
    "history_order",
    "iter_source",
    "natural_key",
    "probe_source",
    "read_source",
]
