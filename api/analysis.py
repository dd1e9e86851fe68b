"""Batch analysis of recordings: identify every run, monitor the history, report.

``analyze(paths)`` is what ``torquewatch analyze PATH...`` runs:

1. **Find the recordings** (:func:`find_recordings`). A path may be

   * a file in the recording format (``.csv``, ``.parquet``, ``.pq``; see
     :mod:`plant.recording`); a ``.csv`` without a ``t`` column whose header has the
     Cranfield actuator columns (``set_point``, ``position_error``, ``current``, ...)
     is read as a Cranfield file;
   * a MATLAB ``.mat`` file, told apart by its variables: ``qm``, ``qg``, ``vir`` and
     ``gtau`` make an EMPS record, a struct ``rec`` a KUKA KR300 recording;
   * a Schunk measurement folder (``trajectory.csv``, ``input.csv``, ``time.csv``);
   * a folder: every file in it with one of the suffixes above and every Schunk
     ``measurement_<k>`` subfolder (not recursive; hidden files skipped). The Schunk
     root folder is such a folder.

   The same file given twice counts once.

2. **Order them into one history.** All recordings of one call are one machine (the
   same axes, refused otherwise). The order is

   a. the recording's own start time t[0], when every recording is on UNIX time
      (t[0] >= 1e8 s, i.e. after 1973-03-03);
   b. else the first value of an extra column ``date`` (ISO 8601 text, or UNIX
      seconds), when every recording has one;
   c. else the first value of an extra column ``run`` (numbers numerically, text in
      natural order), when every recording has one;
   d. else the path, in natural order (``run_2`` before ``run_10``);

   ties broken by the path. On UNIX time the history's time base is the recordings'
   own (they must not overlap); otherwise runs are laid end to end in that order:
   run 0 keeps its own times and each later run starts 3 identification windows
   after the previous one ends (so the monitor restarts its noise predictor between
   runs; slopes and remaining life then count recorded time plus these gaps). Every
   time in the report is given in the recording's own time base, with the run it
   falls in.

3. **Identify each run** (:mod:`estimator.identify`, read in chunks, memory flat in
   the length): the batch estimate of the whole run and one estimate per window of
   ``window`` seconds (default 5 s). A run too short for one window contributes its
   batch estimate instead; a run too short for any fit (fewer samples than the
   filters' edge margins and one sample per parameter) is left out of the history
   with a warning (an error if every run is). Runs are identified in parallel:
   worker processes on the local cores by default (``workers``), or tasks on a Dask
   distributed cluster (``scheduler``); the result does not depend on either (each
   run's arithmetic is the same wherever it runs, and results are put in history
   order).

   Excitation: every estimate's excitation is relative to the motion of the first
   run, its first ``reference_duration`` seconds (default 300 s): the reference
   m_i = u_i / n is that stretch's unique information per sample of each parameter
   (:mod:`estimator.excitation`), so 1 means "as informative as the reference run".
   It is measured in a short first pass.

4. **Monitor the history** (:func:`monitor.replay_monitor`, one monitored sample per
   estimate, the estimate's variance as its weight). The baseline is the first
   stretch of the history: at least ``baseline_fraction`` (default 25 %) of the
   estimates and at least ``baseline_min_samples`` (default 20, the monitor's
   minimum for a noise model), extended to whole runs when there are several runs.
   A history too short for that has its whole length as baseline and reports its
   parameters as insufficient_excitation (nothing could be tested).

5. **Report** (:class:`AnalysisReport`): per axis the health and the trends, every
   alarm with its determination, per run the batch estimate; with ``out_dir`` the
   folder of files (``report.json``, ``estimates.csv``, ``estimates.parquet``, one
   ``trend_<axis>.png`` per axis). Every file is first written to a temporary folder
   and moved into place only when all of them are complete, so an error leaves
   nothing half-done.

Model defaults, without a machine config: a ``cartesian`` mechanism (independent
axes) with the recording's axes and units, fitted parameters ``inertia``, ``coulomb``
and ``viscous`` per axis (v_eps = 1e-3 m/s). Left out by default: the periodic
disturbance, whose spatial frequency is machine specific (it is fitted when
``spatial_frequency`` is given), and the ``sqrt`` term, which on ordinary motion is so
collinear with Coulomb and viscous friction that fitting it multiplies their standard
deviations by 3 to 4 (measured on the simulated XY-table; its physics is then
absorbed by the two); add ``"sqrt"`` to ``parameters`` to fit the paper's full
merged model. The monitor watches coulomb, viscous and the periodic amplitude (when
fitted) with the settings of :class:`monitor.MonitorSettings`.

The machine config (:func:`load_machine_config`), every table and key optional::

    [model]
    mechanism = "cartesian"          # cartesian | two_link_arm
    axes = ["x", "y"]                # axes to analyse (default: all of the recording)
    axis_units = "m"                 # "m" | "rad", or a table {x = "m"}; recording
                                     # format only, default from the file (else "m")
    parameters = ["inertia", "coulomb", "viscous"]   # also "sqrt", "periodic"
    spatial_frequency = 52.36        # w_p [rad/m or rad/rad]: one value, a list per
                                     # axis or a table {x = 52.36}; turns "periodic" on
    direction_dependent = false      # _pos / _neg coefficients
    v_eps = 0.001                    # smooth-sign velocity [m/s or rad/s]
    terms = ["offset"]               # extra columns from estimator.terms.CATALOG

    [filters]                        # estimator.identify.FilterSettings
    cutoff = 100.0                   # position filter [Hz] (default 1 / (10 dt))
    order = 4
    decimation = 10
    parallel_cutoff = 0.8
    zero_order_hold = false

    [identification]
    window = 5.0                     # [s]
    chunk_rows = 100000              # rows read at a time
    reference_duration = 300.0       # [s] of the first run for the excitation reference

    [baseline]
    fraction = 0.25                  # of the history's estimates
    min_samples = 20

    [monitor]                        # monitor.MonitorSettings
    parameters = ["coulomb", "viscous", "periodic"]
    excitation_threshold = 0.05      # [-]
    min_change = 0.1                 # smallest change worth detecting [relative]
    min_change_abs = { coulomb = 0.5 }        # [parameter unit]
    false_alarm_hours = 100.0        # one false alarm per this many hours [h]
    baseline_confidence = 0.9
    confidence = 0.95
    limits = { viscous_x = 30.0 }    # remaining-life limits [parameter unit]
    relative_limit = 0.5             # default limit: 50 % change from baseline

    [causes.coulomb.up]              # extends the monitor's determination table
    part = "linear guide"
    causes = ["damaged carriage"]

Errors name the file, the table and the key.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from types import MappingProxyType

import numpy as np

from estimator.identify import FilterSettings, IdentificationStream, RegressorSpec
from estimator.regressor import MECHANISMS, ModelStructure
from estimator.terms import CATALOG, term
from monitor import CauseTable, MonitorSettings, replay_monitor
from plant.recording import SUFFIXES, Samples, iter_recording

from ._json import json_clean
from ._toml import load_toml
from ._toml import table as toml_table
from ._types import FloatArray

#: Start times at or after this are taken as UNIX time [s] (1973-03-03).
UNIX_TIME_MIN = 1e8
#: Model parameters a config may list (``periodic``: the sine and cosine pair).
MODEL_PARAMETERS: tuple[str, ...] = ("inertia", "coulomb", "sqrt", "viscous", "periodic")
DEFAULT_MODEL_PARAMETERS: tuple[str, ...] = ("inertia", "coulomb", "viscous")
#: Gap between consecutive runs on relative time, in identification windows.
RUN_GAP_WINDOWS = 3.0
#: Files of the report folder (plus one trend_<axis>.png per axis).
REPORT_FILES: tuple[str, ...] = ("report.json", "estimates.csv", "estimates.parquet")
#: Kinds of recording :func:`find_recordings` tells apart.
SOURCE_KINDS: tuple[str, ...] = ("recording", "emps", "kuka", "schunk", "cranfield")

_MAT_SUFFIX = ".mat"
_SCHUNK_FILES = ("trajectory.csv", "input.csv", "time.csv")
_CRANFIELD_HEADER = ("set_point", "position_error", "current", "group", "time")
_MONITOR_FIXED = {
    "sample_period": "set by the analysis: one monitored sample per estimate",
    "baseline_duration": "set by the analysis from the [baseline] table",
}


# -- machine config ----------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class ModelConfig:
    """The axes' model: which regressor the identification fits (see module doc).

    Parameters
    ----------
    mechanism : str
        ``"cartesian"`` or ``"two_link_arm"`` (estimator.regressor).
    axes : tuple of str, optional
        Axes to analyse, in this order; None: all axes of the recording.
    axis_units : str or mapping of str to str, optional
        ``"m"`` or ``"rad"`` (all axes, or per axis) for recording-format files;
        None: from the file's units, else ``"m"``.
    parameters : tuple of str, optional
        Subset of :data:`MODEL_PARAMETERS`; None: inertia, coulomb, viscous, plus
        periodic when a spatial frequency is given.
    spatial_frequency : float, tuple or mapping, optional
        w_p [rad/m or rad/rad] for all axes, per axis in ``axes`` order, or by axis
        name; None: no periodic terms.
    direction_dependent : bool
    v_eps : float
        Smooth-sign velocity scale [m/s or rad/s], > 0.
    terms : tuple of str
        Names from :data:`estimator.terms.CATALOG` (``"offset"``).

    Examples
    --------
    >>> m = ModelConfig(spatial_frequency=52.36)
    >>> m.fitted_parameters
    ('inertia', 'coulomb', 'viscous', 'periodic')
    """

    mechanism: str = "cartesian"
    axes: tuple[str, ...] | None = None
    axis_units: str | Mapping[str, str] | None = None
    parameters: tuple[str, ...] | None = None
    spatial_frequency: float | tuple[float, ...] | Mapping[str, float] | None = None
    direction_dependent: bool = False
    v_eps: float = 1e-3
    terms: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.mechanism not in MECHANISMS:
            msg = f"mechanism must be one of {MECHANISMS}, got {self.mechanism!r}"
            raise ValueError(msg)
        if self.axes is not None:
            axes = tuple(self.axes)
            if not axes or any(not isinstance(a, str) or not a for a in axes):
                msg = f"axes must be non-empty axis names, got {self.axes!r}"
                raise ValueError(msg)
            if len(set(axes)) != len(axes):
                msg = f"axes must be unique, got {self.axes!r}"
                raise ValueError(msg)
            object.__setattr__(self, "axes", axes)
        units = self.axis_units
        if isinstance(units, str):
            _check_unit(units, "axis_units")
        elif isinstance(units, Mapping):
            for k, u in units.items():
                _check_unit(u, f"axis_units[{k!r}]")
            object.__setattr__(self, "axis_units", MappingProxyType(dict(units)))
        elif units is not None:
            msg = f"axis_units must be 'm', 'rad' or a table of them, got {units!r}"
            raise ValueError(msg)
        if self.parameters is not None:
            params = (self.parameters,) if isinstance(self.parameters, str) else tuple(
                self.parameters
            )
            unknown = [p for p in params if p not in MODEL_PARAMETERS]
            if unknown or not params:
                msg = f"parameters must be a non-empty subset of {MODEL_PARAMETERS}, got {params!r}"
                raise ValueError(msg)
            if len(set(params)) != len(params):
                msg = f"parameters must be unique, got {params!r}"
                raise ValueError(msg)
            object.__setattr__(self, "parameters", params)
        sf = self.spatial_frequency
        if isinstance(sf, Mapping):
            values = list(sf.values())
            object.__setattr__(self, "spatial_frequency", MappingProxyType(
                {str(k): _positive_float(w, f"spatial_frequency[{k!r}]", "[rad/m or rad/rad]")
                 for k, w in sf.items()}))
        elif isinstance(sf, list | tuple):
            values = [_positive_float(w, "spatial_frequency", "[rad/m or rad/rad]") for w in sf]
            if not values:
                msg = "spatial_frequency must hold at least one value [rad/m or rad/rad]"
                raise ValueError(msg)
            object.__setattr__(self, "spatial_frequency", tuple(values))
        elif sf is not None:
            object.__setattr__(self, "spatial_frequency", _positive_float(
                sf, "spatial_frequency", "[rad/m or rad/rad]"))
        if "periodic" in self.fitted_parameters and self.spatial_frequency is None:
            msg = "parameters lists 'periodic' but no spatial_frequency [rad/m or rad/rad] is given"
            raise ValueError(msg)
        if self.mechanism == "two_link_arm" and "inertia" in (self.parameters or ()):
            msg = ("parameters: 'inertia' is not a per-axis parameter of a two_link_arm "
                   "(its inertias are the link_* parameters, always fitted)")
            raise ValueError(msg)
        if not isinstance(self.direction_dependent, bool):
            msg = f"direction_dependent must be true or false, got {self.direction_dependent!r}"
            raise ValueError(msg)
        _positive_float(self.v_eps, "v_eps", "[m/s or rad/s]")
        names = (self.terms,) if isinstance(self.terms, str) else tuple(self.terms)
        for name in names:
            if name not in CATALOG:
                msg = f"terms: unknown term {name!r}; the catalog has {sorted(CATALOG)}"
                raise ValueError(msg)
        object.__setattr__(self, "terms", names)

    @property
    def fitted_parameters(self) -> tuple[str, ...]:
        """Per-axis parameter names the identification fits."""
        if self.parameters is not None:
            return self.parameters
        base = DEFAULT_MODEL_PARAMETERS
        if self.mechanism == "two_link_arm":
            base = tuple(p for p in base if p != "inertia")
        return base + (("periodic",) if self.spatial_frequency is not None else ())

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        out: dict[str, object] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = dict(value) if isinstance(value, Mapping) else (
                list(value) if isinstance(value, tuple) else value)
        out["fitted_parameters"] = list(self.fitted_parameters)
        return out


def _default_monitor_settings() -> MonitorSettings:
    return MonitorSettings(sample_period=None)


@dataclass(frozen=True, slots=True, kw_only=True)
class MachineConfig:
    """Everything the analysis of one machine's history needs (see the module doc).

    Parameters
    ----------
    model : ModelConfig
    filters : FilterSettings
        Data preparation of the identification.
    window : float
        Identification window [s], > 0; default 5 s.
    chunk_rows : int
        Rows read at a time, >= 1000; default 100 000.
    reference_duration : float
        Length of the first run used for the excitation reference [s]; default 300.
    baseline_fraction : float
        Least fraction of the estimates in the baseline, in (0, 1); default 0.25.
    baseline_min_samples : int
        Least number of estimates in the baseline, >= 2; default 20.
    monitor : MonitorSettings
        Monitor settings; ``sample_period`` must be None (one sample per estimate).
    causes : CauseTable, optional
        Determination table; None: the monitor's default.
    source : str
        Where the config comes from (a file path, or "defaults").

    Examples
    --------
    >>> c = MachineConfig()
    >>> c.window, c.monitor.sample_period, c.model.fitted_parameters
    (5.0, None, ('inertia', 'coulomb', 'viscous'))
    """

    model: ModelConfig = field(default_factory=ModelConfig)
    filters: FilterSettings = field(default_factory=FilterSettings)
    window: float = 5.0
    chunk_rows: int = 100_000
    reference_duration: float = 300.0
    baseline_fraction: float = 0.25
    baseline_min_samples: int = 20
    monitor: MonitorSettings = field(default_factory=_default_monitor_settings)
    causes: CauseTable | None = None
    source: str = "defaults"

    def __post_init__(self) -> None:
        _positive_float(self.window, "window", "[s]")
        _positive_float(self.reference_duration, "reference_duration", "[s]")
        if isinstance(self.chunk_rows, bool) or not isinstance(self.chunk_rows, int) or (
            self.chunk_rows < 1000
        ):
            msg = f"chunk_rows must be an integer >= 1000 [rows], got {self.chunk_rows!r}"
            raise ValueError(msg)
        frac = _as_float(self.baseline_fraction, "baseline_fraction")
        if not 0.0 < frac < 1.0:
            msg = f"baseline_fraction must be in (0, 1), got {self.baseline_fraction!r}"
            raise ValueError(msg)
        n = self.baseline_min_samples
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            msg = f"baseline_min_samples must be an integer >= 2, got {n!r}"
            raise ValueError(msg)
        if not isinstance(self.monitor, MonitorSettings):
            msg = f"monitor must be a MonitorSettings, got {type(self.monitor).__name__}"
            raise TypeError(msg)
        if self.monitor.sample_period is not None:
            msg = (f"monitor.sample_period must be None (one monitored sample per estimate), "
                   f"got {self.monitor.sample_period!r}")
            raise ValueError(msg)
        monitored = set(self.monitor.parameters)
        fitted = set(self.model.fitted_parameters)
        if not monitored & fitted:
            msg = (f"monitor parameters {sorted(monitored)} include none of the fitted model "
                   f"parameters {sorted(fitted)}: nothing to monitor")
            raise ValueError(msg)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict (the settings the analysis ran with)."""
        return {
            "source": self.source,
            "model": self.model.to_dict(),
            "filters": {f.name: getattr(self.filters, f.name) for f in fields(self.filters)},
            "identification": {"window": self.window, "chunk_rows": self.chunk_rows,
                               "reference_duration": self.reference_duration},
            "baseline": {"fraction": self.baseline_fraction,
                         "min_samples": self.baseline_min_samples},
            "monitor": self.monitor.to_dict(),
        }


def _check_unit(unit: object, name: str) -> None:
    if unit not in ("m", "rad"):
        msg = f"{name} must be 'm' or 'rad', got {unit!r}"
        raise ValueError(msg)


def _as_float(x: object, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float | np.floating | np.integer):
        msg = f"{name} must be a number, got {x!r}"
        raise ValueError(msg)
    return float(x)


def _positive_float(x: object, name: str, unit: str) -> float:
    value = _as_float(x, name)
    if not (math.isfinite(value) and value > 0):
        msg = f"{name} must be > 0 {unit}, got {x!r}"
        raise ValueError(msg)
    return value


_TABLES = ("model", "filters", "identification", "baseline", "monitor", "causes")


def _build(cls: type, values: dict[str, object], where: str, table: str) -> object:
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        msg = f"{where}: [{table}] unknown key(s) {unknown}; known: {sorted(known)}"
        raise ValueError(msg)
    kwargs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        msg = f"{where}: [{table}] {exc}"
        raise ValueError(msg) from None


def machine_config_from_mapping(data: Mapping[str, object], *,
                                where: str = "machine config") -> MachineConfig:
    """A MachineConfig from a parsed TOML document; errors name `where`, table and key.

    Examples
    --------
    >>> c = machine_config_from_mapping({"model": {"spatial_frequency": 52.36},
    ...                                  "monitor": {"false_alarm_hours": 1000.0}})
    >>> c.model.fitted_parameters[-1], c.monitor.false_alarm_hours
    ('periodic', 1000.0)
    >>> machine_config_from_mapping({"model": {"colomb": 1}}, where="m.toml")
    Traceback (most recent call last):
    ...
    ValueError: m.toml: [model] unknown key(s) ['colomb']; known: ['axes', 'axis_units', \
'direction_dependent', 'mechanism', 'parameters', 'spatial_frequency', 'terms', 'v_eps']
    """
    if not isinstance(data, Mapping):
        msg = f"{where}: expected a TOML document of tables, got {type(data).__name__}"
        raise ValueError(msg)
    unknown = sorted(set(data) - set(_TABLES))
    if unknown:
        msg = f"{where}: unknown table(s) {unknown}; known: {sorted(_TABLES)}"
        raise ValueError(msg)
    model_t = toml_table(data, "model", where)
    for key in ("axis_units", "spatial_frequency"):
        if isinstance(model_t.get(key), list):
            model_t[key] = tuple(model_t[key])
    model = _build(ModelConfig, model_t, where, "model")
    filters = _build(FilterSettings, toml_table(data, "filters", where), where, "filters")
    ident = toml_table(data, "identification", where)
    base = toml_table(data, "baseline", where)
    for table, values, known in (("identification", ident,
                                  ("window", "chunk_rows", "reference_duration")),
                                 ("baseline", base, ("fraction", "min_samples"))):
        extra = sorted(set(values) - set(known))
        if extra:
            msg = f"{where}: [{table}] unknown key(s) {extra}; known: {sorted(known)}"
            raise ValueError(msg)
    mon_t = toml_table(data, "monitor", where)
    for key, why in _MONITOR_FIXED.items():
        if key in mon_t:
            msg = f"{where}: [monitor] key {key!r} cannot be set: {why}"
            raise ValueError(msg)
    known_mon = {f.name for f in fields(MonitorSettings)} - set(_MONITOR_FIXED)
    unknown_mon = sorted(set(mon_t) - known_mon)
    if unknown_mon:
        msg = f"{where}: [monitor] unknown key(s) {unknown_mon}; known: {sorted(known_mon)}"
        raise ValueError(msg)
    try:
        monitor = MonitorSettings(sample_period=None, **{
            k: tuple(v) if isinstance(v, list) else v for k, v in mon_t.items()})
    except (TypeError, ValueError) as exc:
        msg = f"{where}: [monitor] {exc}"
        raise ValueError(msg) from None
    causes_t = toml_table(data, "causes", where)
    causes = None
    if causes_t:
        try:
            causes = CauseTable.default().extended(causes_t)
        except (TypeError, ValueError) as exc:
            msg = f"{where}: [causes] {exc}"
            raise ValueError(msg) from None
    values: dict[str, object] = {"model": model, "filters": filters, "monitor": monitor,
                                 "causes": causes, "source": where}
    for key in ("window", "chunk_rows", "reference_duration"):
        if key in ident:
            values[key] = ident[key]
    if "fraction" in base:
        values["baseline_fraction"] = base["fraction"]
    if "min_samples" in base:
        values["baseline_min_samples"] = base["min_samples"]
    try:
        return MachineConfig(**values)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        table = "monitor" if "monitor" in str(exc) else (
            "baseline" if "baseline" in str(exc) else "identification")
        msg = f"{where}: [{table}] {exc}"
        raise ValueError(msg) from None


def load_machine_config(path: str | os.PathLike[str]) -> MachineConfig:
    """Read a machine-config TOML file (see the module doc for its keys).

    Raises
    ------
    ValueError
        The file is missing or not TOML, or a table or key is unknown or has a bad
        value; the message names the file, the table and the key.
    """
    data = load_toml(path, what="machine-config file")
    return machine_config_from_mapping(data, where=str(path))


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
                         key=lambda p: _natural_key(p.name))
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


def _natural_key(text: str) -> tuple:
    parts = re.split(r"(\d+)", text)
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in parts)


# -- reading ----------------------------------------------------------------------------
def _read_whole(source: RecordingSource) -> Samples:
    from plant.datasets import read_cranfield, read_emps, read_kuka, read_schunk

    readers = {"emps": read_emps, "kuka": read_kuka, "schunk": read_schunk,
               "cranfield": read_cranfield}
    return readers[source.kind](source.path)


def _chunks(source: RecordingSource, chunk_rows: int,
            axis_units: str | Mapping[str, str] | None) -> Iterator[Samples]:
    """The recording in time-contiguous, validated chunks of at most `chunk_rows` rows."""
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
    whole = _read_whole(source)
    for k in range(0, whole.n_samples, chunk_rows):
        yield whole.rows(k, min(whole.n_samples, k + chunk_rows))


@dataclass(frozen=True, slots=True, kw_only=True)
class _Probe:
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


def _count_rows(source: RecordingSource) -> int | None:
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


def _probe(source: RecordingSource, config: MachineConfig) -> _Probe:
    """Start time, axes and ordering keys of a recording (reads its first rows)."""
    first: Samples | None = None
    for chunk in _chunks(source, 64, config.model.axis_units):
        first = chunk
        break
    if first is None:  # pragma: no cover - the readers refuse empty files
        msg = f"{source.path}: no data rows"
        raise ValueError(msg)
    return _Probe(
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


def _history_order(sources: Sequence[RecordingSource],
                   probes: Sequence[_Probe]) -> tuple[list[int], str]:
    """Indices of `sources` in history order, and the rule used (module doc, step 2)."""
    idx = list(range(len(sources)))
    path_key = {i: _natural_key(sources[i].path) for i in idx}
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
            return (1, 0.0, _natural_key(str(r)), path_key[i])

        return sorted(idx, key=run_key), "run_column"
    return sorted(idx, key=lambda i: path_key[i]), "file_name"


# -- identification of one run (runs in a worker) ------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class _ModelPlan:
    """Plain description of the regressor, rebuilt in each worker."""

    mechanism: str
    axis_names: tuple[str, ...]
    axis_units: tuple[str, ...]
    spatial_frequency: tuple[float, ...]
    periodic: bool
    direction_dependent: bool
    v_eps: float
    parameters: tuple[str, ...]
    terms: tuple[str, ...]

    def spec(self) -> RegressorSpec:
        structure = ModelStructure(
            mechanism=self.mechanism,
            axis_names=self.axis_names,
            spatial_frequency=self.spatial_frequency,
            direction_dependent=self.direction_dependent,
            periodic=self.periodic,
            v_eps=self.v_eps,
        )
        keep = set(self.parameters)
        labels = tuple(
            label for label, name, axis in zip(
                structure.param_labels, structure.param_names, structure.param_axes, strict=True)
            if axis is None or _base_name(name) in keep
        )
        return RegressorSpec(structure=structure, labels=labels,
                             terms=tuple(term(n) for n in self.terms),
                             axis_units=self.axis_units)


def _base_name(name: str) -> str:
    """Model parameter of a structure name: periodic_sin_pos -> periodic, coulomb_neg -> coulomb."""
    name = name.removesuffix("_pos").removesuffix("_neg")
    return "periodic" if name.startswith("periodic_") else name


def _model_plan(config: MachineConfig, probe: _Probe, source: RecordingSource) -> _ModelPlan:
    model = config.model
    names = probe.axis_names if model.axes is None else model.axes
    missing = [a for a in names if a not in probe.axis_names]
    if missing:
        msg = (f"{source.path}: [model] axes: {missing} not in the recording; it has axes "
               f"{list(probe.axis_names)}")
        raise ValueError(msg)
    units = tuple(probe.axis_units[probe.axis_names.index(a)] for a in names)
    if model.mechanism == "two_link_arm" and len(names) != 2:
        msg = (f"{source.path}: [model] mechanism 'two_link_arm' needs 2 axes, the analysis "
               f"has {list(names)} (choose them with [model] axes)")
        raise ValueError(msg)
    sf = model.spatial_frequency
    if sf is None:
        freq = (1.0,) * len(names)  # unused: periodic columns off
    elif isinstance(sf, float):
        freq = (sf,) * len(names)
    elif isinstance(sf, tuple):
        if len(sf) != len(names):
            msg = (f"{source.path}: [model] spatial_frequency has {len(sf)} values for the "
                   f"{len(names)} axes {list(names)}")
            raise ValueError(msg)
        freq = sf
    else:
        missing = [a for a in names if a not in sf]
        if missing:
            msg = f"{source.path}: [model] spatial_frequency has no value for axes {missing}"
            raise ValueError(msg)
        freq = tuple(sf[a] for a in names)
    return _ModelPlan(
        mechanism=model.mechanism,
        axis_names=tuple(names),
        axis_units=units,
        spatial_frequency=tuple(float(w) for w in freq),
        periodic="periodic" in model.fitted_parameters,
        direction_dependent=model.direction_dependent,
        v_eps=float(model.v_eps),
        parameters=model.fitted_parameters,
        terms=model.terms,
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class _Task:
    """One identification job (picklable: plain values only)."""

    source: RecordingSource
    plan: _ModelPlan
    filters: FilterSettings
    window: float | None
    chunk_rows: int
    axis_units: str | tuple[tuple[str, str], ...] | None
    reference: tuple[float, ...] | None
    span: float | None


@dataclass(frozen=True, eq=False, kw_only=True)
class RunEstimates:
    """What the identification of one run gives (own time base of the recording).

    Attributes
    ----------
    source : RecordingSource
    labels, units : tuple of str
        Parameter labels and units, in theta order.
    axis_names, axis_units : tuple of str
    t_first, t_last : float
        First and last time of the recording [s].
    n_samples : int
        Rows read.
    dt : float
        Sampling period [s].
    theta, std, excitation : ndarray, shape (n_params,)
        Batch estimate of the whole run [parameter units], its standard deviation and
        excitation.
    relative_error : float
        ||f - Y theta|| / ||f|| of the batch fit.
    t_start, t_end : float
        First and last sample the batch fit used [s].
    window_t_start, window_t_end : ndarray, shape (n_windows,)
        Window bounds [s].
    window_theta, window_std, window_excitation : ndarray, shape (n_windows, n_params)
    window_relative_error : ndarray, shape (n_windows,)
    column_mean_square : ndarray, shape (n_params,)
    """

    source: RecordingSource
    labels: tuple[str, ...]
    units: tuple[str, ...]
    axis_names: tuple[str, ...]
    axis_units: tuple[str, ...]
    t_first: float
    t_last: float
    n_samples: int
    dt: float
    theta: FloatArray
    std: FloatArray
    excitation: FloatArray
    relative_error: float
    t_start: float
    t_end: float
    column_mean_square: FloatArray
    window_t_start: FloatArray
    window_t_end: FloatArray
    window_theta: FloatArray
    window_std: FloatArray
    window_excitation: FloatArray
    window_relative_error: FloatArray

    @property
    def n_windows(self) -> int:
        """Number of windowed estimates."""
        return int(self.window_t_start.shape[0])

    @property
    def reference(self) -> FloatArray:
        """Unique information per sample of each parameter, u_i / n (excitation reference)."""
        return self.excitation * self.column_mean_square

    def theta_dict(self) -> dict[str, float]:
        """The batch estimate as {label: value}."""
        return {k: float(v) for k, v in zip(self.labels, self.theta, strict=True)}


def _identify_task(task: _Task,
                   progress: Callable[[int], None] | None = None) -> RunEstimates | SkippedRun:
    """Read one recording in chunks and identify it (module-level: runs in workers)."""
    source = task.source
    try:
        return _identify(task, progress)
    except ValueError as exc:
        text = str(exc)
        if source.path in text:
            raise
        msg = f"{source.path}: {text}"
        raise ValueError(msg) from None


def _identify(task: _Task, progress: Callable[[int], None] | None) -> RunEstimates | SkippedRun:
    spec = task.plan.spec()
    units = dict(task.axis_units) if isinstance(task.axis_units, tuple) else task.axis_units
    stream: IdentificationStream | None = None
    index: list[int] | None = None
    t_first = t_last = math.nan
    n = 0
    dt = math.nan
    names: tuple[str, ...] = ()
    force_units: tuple[str, ...] = ()
    for chunk in _chunks(task.source, task.chunk_rows, units):
        if stream is None:
            names = chunk.axis_names
            missing = [a for a in task.plan.axis_names if a not in names]
            if missing:
                msg = (f"axes {missing} of the history are not in this recording; it has axes "
                       f"{list(names)} (analyse one machine per call)")
                raise ValueError(msg)
            index = [names.index(a) for a in task.plan.axis_names]
            got_units = tuple(chunk.axis_units[i] for i in index)
            if got_units != task.plan.axis_units:
                msg = (f"axis units {got_units} differ from the history's "
                       f"{task.plan.axis_units} (analyse one machine per call)")
                raise ValueError(msg)
            if chunk.n_samples < 2:
                return SkippedRun(source=task.source, n_samples=chunk.n_samples,
                                  reason="fewer than 2 samples: no sampling period")
            force_units = tuple(chunk.force_units[i] for i in index)
            dt = chunk.dt
            t_first = float(chunk.t[0])
            stream = IdentificationStream(
                spec, dt=dt, filters=task.filters, window=task.window, forgetting_time=None,
                excitation_reference=None if task.reference is None else np.array(task.reference),
            )
        elif chunk.axis_names != names:  # pragma: no cover - readers keep the columns
            msg = "the axes change within the recording"
            raise ValueError(msg)
        t, q, f = chunk.t, chunk.q[:, index], chunk.f[:, index]
        if task.span is not None:
            keep = t < t_first + task.span
            t, q, f = t[keep], q[keep], f[keep]
        if t.size:
            stream.update(t, q, f)
            t_last = float(t[-1])
            n += int(t.size)
        if progress is not None:
            progress(chunk.n_samples)
        if task.span is not None and t.size < chunk.n_samples:
            break
    try:
        result = stream.finish()
    except ValueError as exc:  # finish() refuses only a record too short for one fit
        return SkippedRun(source=task.source, n_samples=n, reason=str(exc))
    b = result.batch
    w = result.windows
    empty = np.zeros((0, spec.n_params))
    return RunEstimates(
        source=task.source,
        labels=b.labels,
        units=_force_units(b.units, spec, force_units),
        axis_names=spec.axis_names,
        axis_units=task.plan.axis_units,
        t_first=t_first,
        t_last=t_last,
        n_samples=n,
        dt=float(dt),
        theta=b.theta.copy(),
        std=_std(b.covariance),
        excitation=b.excitation.copy(),
        relative_error=float(b.relative_error),
        t_start=float(b.t_start),
        t_end=float(b.t_end),
        column_mean_square=b.column_mean_square.copy(),
        window_t_start=np.zeros(0) if w is None else w.t_start.copy(),
        window_t_end=np.zeros(0) if w is None else w.t_end.copy(),
        window_theta=empty if w is None else w.theta.copy(),
        window_std=empty if w is None else _std(w.covariance),
        window_excitation=empty if w is None else w.excitation.copy(),
        window_relative_error=np.zeros(0) if w is None else w.relative_error.copy(),
    )


_STANDARD_FORCE = {"m": "N", "rad": "N m"}


def _force_units(units: tuple[str, ...], spec: RegressorSpec,
                 force_units: tuple[str, ...]) -> tuple[str, ...]:
    """Parameter units when a recording's force is not in N / N m (e.g. a current in A):
    the force unit replaces N (N m) in each unit; inertias become <unit> s^2/m (s^2/rad)."""
    axis_units = dict(zip(spec.axis_names, spec.axis_units, strict=True))
    force = dict(zip(spec.axis_names, force_units, strict=True))
    if all(force[a] == _STANDARD_FORCE[u] for a, u in axis_units.items()):
        return units
    out = []
    for label, unit in zip(spec.param_labels, units, strict=True):
        axis = next((a for a in spec.axis_names if label.endswith("_" + a)), None)
        if axis is None or force[axis] == _STANDARD_FORCE[axis_units[axis]]:
            out.append(unit)
            continue
        std, fu = _STANDARD_FORCE[axis_units[axis]], force[axis]
        if unit.startswith("kg"):
            out.append(f"{fu} s^2/{axis_units[axis]}")
        else:
            out.append(unit.replace(std, fu, 1))
    return tuple(out)


@dataclass(frozen=True, slots=True, kw_only=True)
class SkippedRun:
    """A recording left out of the history: too short to identify."""

    source: RecordingSource
    n_samples: int
    reason: str


def _std(covariance: FloatArray) -> FloatArray:
    """Standard deviations from covariances (..., p, p); a negative diagonal (round-off
    in a nearly singular window) means no information: inf."""
    diag = np.diagonal(covariance, axis1=-2, axis2=-1)
    return np.where(diag >= 0.0, np.sqrt(np.abs(diag)), np.inf)


# -- running tasks ----------------------------------------------------------------------
def _default_workers() -> int:
    from .service import default_workers

    return default_workers()


def _run_tasks(tasks: Sequence[_Task], *, scheduler: object, workers: int | None,
               progress: Callable[[float], None] | None,
               rows: Sequence[int | None] | None = None) -> list[RunEstimates | SkippedRun]:
    """Identify every task; results in task order, whatever ran them."""
    if scheduler is not None:
        return _run_dask(tasks, scheduler, progress)
    n_workers = _default_workers() if workers is None else int(workers)
    if n_workers < 1:
        msg = f"workers must be >= 1 [processes], got {workers!r}"
        raise ValueError(msg)
    if n_workers == 1 or len(tasks) == 1:
        out = []
        for k, task in enumerate(tasks):
            total = None if rows is None else rows[k]
            done = [0]

            def step(n: int, k: int = k, total: int | None = total, done: list = done) -> None:
                done[0] += n
                if progress is not None and total:
                    progress(k + min(done[0] / total, 0.999))

            out.append(_identify_task(task, step))
            if progress is not None:
                progress(k + 1.0)
        return out
    from concurrent.futures import ProcessPoolExecutor, as_completed

    results: list[RunEstimates | SkippedRun | None] = [None] * len(tasks)
    with ProcessPoolExecutor(max_workers=min(n_workers, len(tasks))) as pool:
        futures = {pool.submit(_identify_task, task): k for k, task in enumerate(tasks)}
        n_done = 0
        try:
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                n_done += 1
                if progress is not None:
                    progress(float(n_done))
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return [r for r in results if r is not None]


def _run_dask(tasks: Sequence[_Task], scheduler: object,
              progress: Callable[[float], None] | None) -> list[RunEstimates | SkippedRun]:
    try:
        from dask.distributed import Client
    except ImportError as exc:
        msg = ("scheduler: running on a Dask cluster needs the optional dependency "
               "dask[distributed] (pip install 'torquewatch[dask]')")
        raise ImportError(msg) from exc
    own = not isinstance(scheduler, Client)
    if own:
        try:
            client = Client(str(scheduler), timeout="10s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            msg = f"scheduler {scheduler!r}: cannot connect to the Dask scheduler: {exc}"
            raise ValueError(msg) from None
    else:
        client = scheduler
    try:
        futures = client.map(_identify_task, list(tasks), pure=False)
        results: list[RunEstimates | SkippedRun] = []
        try:
            for fut in futures:  # in task order (the cluster runs them in parallel)
                results.append(fut.result())
                if progress is not None:
                    progress(float(len(results)))
        except BaseException:
            client.cancel(futures)
            raise
        return results
    finally:
        if own:
            client.close()


# -- the report -------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, kw_only=True)
class EstimateTable:
    """The monitored estimates, one row per window (or per run without a window).

    Arrays have shape (n_rows,) or (n_rows, n_params); times in the recording's own
    time base [s] except ``t_history``.
    """

    labels: tuple[str, ...]
    units: tuple[str, ...]
    run: np.ndarray
    kind: tuple[str, ...]
    t: FloatArray
    t_start: FloatArray
    t_end: FloatArray
    t_history: FloatArray
    theta: FloatArray
    std: FloatArray
    excitation: FloatArray
    relative_error: FloatArray
    baseline: np.ndarray
    sources: tuple[str, ...]

    def __post_init__(self) -> None:
        for name in ("run", "t", "t_start", "t_end", "t_history", "theta", "std",
                     "excitation", "relative_error", "baseline"):
            getattr(self, name).setflags(write=False)

    @property
    def n_rows(self) -> int:
        """Number of estimates."""
        return int(self.t.shape[0])

    def to_frame(self):  # noqa: ANN201 (pandas.DataFrame)
        """pandas DataFrame: run, source, kind, t, t_start, t_end, t_history, then per
        label theta_hat_<label>, theta_std_<label>, excitation_<label>, and
        relative_error, baseline; ``attrs["units"]`` names the units."""
        import pandas as pd

        cols: dict[str, object] = {
            "run": self.run,
            "source": np.array([self.sources[r] for r in self.run], dtype=object),
            "kind": np.array(self.kind, dtype=object),
            "t": self.t,
            "t_start": self.t_start,
            "t_end": self.t_end,
            "t_history": self.t_history,
        }
        units = {"t": "s", "t_start": "s", "t_end": "s", "t_history": "s"}
        for i, (label, unit) in enumerate(zip(self.labels, self.units, strict=True)):
            cols[f"theta_hat_{label}"] = self.theta[:, i]
            cols[f"theta_std_{label}"] = self.std[:, i]
            cols[f"excitation_{label}"] = self.excitation[:, i]
            units[f"theta_hat_{label}"] = unit
            units[f"theta_std_{label}"] = unit
            units[f"excitation_{label}"] = "1"
        cols["relative_error"] = self.relative_error
        cols["baseline"] = self.baseline
        units["relative_error"] = "1"
        df = pd.DataFrame({k: np.asarray(v) for k, v in cols.items()})
        df.attrs["units"] = units
        return df


@dataclass(frozen=True, eq=False, kw_only=True)
class AnalysisReport:
    """What :func:`analyze` found.

    Attributes
    ----------
    runs : tuple of RunEstimates
        In history order.
    ordering : str
        Rule that ordered the history: unix_start_time, date_column, run_column or
        file_name.
    time_base : str
        ``"unix"`` (the recordings' own) or ``"consecutive"`` (runs laid end to end).
    offsets : ndarray, shape (n_runs,)
        History time = own time + offset [s].
    estimates : EstimateTable
    health : mapping
        {axis: {"status", "ready", "open_alarms", "parameters": {...}}}.
    alarms : tuple of dict
        Alarm dicts (monitor.Alarm.to_dict) with times in the own time base of the
        run named by ``run`` (``onset_history`` in history time).
    trends : mapping
        {axis: {parameter: {"baseline", "level", "slope", "slope_std",
        "relative_change", "unit"}}}.
    baseline : mapping
        The baseline stretch: estimates, runs, end time, calibration notes.
    monitor_result : monitor.MonitorResult or None
        The monitor's per-sample series (None when too few estimates).
    config : MachineConfig
    warnings : tuple of str
        Non-fatal trouble met on the way (skipped runs, skipped non-finite estimates,
        a baseline too short for the smallest change, ...).
    skipped : tuple of SkippedRun
        Recordings too short to identify, left out of the history.
    files : tuple of Path
        Files written (empty without ``out_dir``).
    """

    runs: tuple[RunEstimates, ...]
    ordering: str
    time_base: str
    offsets: FloatArray
    estimates: EstimateTable
    health: Mapping[str, Mapping[str, object]]
    alarms: tuple[Mapping[str, object], ...]
    trends: Mapping[str, Mapping[str, Mapping[str, object]]]
    baseline: Mapping[str, object]
    monitor_result: object
    config: MachineConfig
    warnings: tuple[str, ...] = ()
    skipped: tuple[SkippedRun, ...] = ()
    files: tuple[Path, ...] = ()
    out_dir: Path | None = None

    @property
    def labels(self) -> tuple[str, ...]:
        """Parameter labels of the fitted model."""
        return self.estimates.labels

    @property
    def axis_names(self) -> tuple[str, ...]:
        """The analysed axes."""
        return self.runs[0].axis_names

    @property
    def status(self) -> dict[str, str]:
        """{axis: status}."""
        return {a: str(h["status"]) for a, h in self.health.items()}

    def to_json_dict(self) -> dict[str, object]:
        """The ``--json`` document: health, alarms, runs, trends, history, model, ...

        Finite floats only (non-finite become None).
        """
        first = self.runs[0]
        doc = {
            "health": json_clean(self.health),
            "alarms": json_clean(list(self.alarms)),
            "runs": json_clean([self._run_dict(k) for k in range(len(self.runs))]),
            "trends": json_clean(self.trends),
            "history": json_clean({
                "n_runs": len(self.runs),
                "n_estimates": self.estimates.n_rows,
                "ordering": self.ordering,
                "time_base": self.time_base,
                "t_start": first.t_first,
                "t_end": self.runs[-1].t_last,
                "baseline": dict(self.baseline),
            }),
            "model": {
                "labels": list(self.labels),
                "units": dict(zip(self.labels, self.estimates.units, strict=True)),
                "axes": list(first.axis_names),
                "axis_units": list(first.axis_units),
            },
            "settings": json_clean(self.config.to_dict()),
            "skipped_runs": [{"source": r.source.path, "n_samples": r.n_samples,
                              "reason": r.reason} for r in self.skipped],
            "warnings": list(self.warnings),
            "files": [str(p) for p in self.files],
        }
        return doc

    def _run_dict(self, k: int) -> dict[str, object]:
        r = self.runs[k]
        return {
            "index": k,
            "source": r.source.path,
            "format": r.source.kind,
            "t_start": r.t_first,
            "t_end": r.t_last,
            "duration": r.t_last - r.t_first,
            "n_samples": r.n_samples,
            "dt": r.dt,
            "history_offset": float(self.offsets[k]),
            "n_windows": r.n_windows,
            "relative_error": r.relative_error,
            "theta": r.theta_dict(),
            "std": {k2: float(v) for k2, v in zip(r.labels, r.std, strict=True)},
            "excitation": {k2: float(v) for k2, v in zip(r.labels, r.excitation, strict=True)},
        }


# -- analyze ------------------------------------------------------------------------------
def analyze(
    paths: Sequence[str | os.PathLike[str]] | str | os.PathLike[str],
    *,
    machine_config: MachineConfig | str | os.PathLike[str] | None = None,
    scheduler: object = None,
    workers: int | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    plots: bool = True,
    progress: Callable[[float, float], None] | None = None,
) -> AnalysisReport:
    """Identify every recording, monitor the history, report (see the module doc).

    Parameters
    ----------
    paths : path or sequence of paths
        Recordings and folders of recordings of one machine.
    machine_config : MachineConfig or path, optional
        The axes' model and the monitor settings (TOML path or object); default
        :class:`MachineConfig` ().
    scheduler : str or dask.distributed.Client, optional
        Address of a Dask scheduler (``tcp://host:8786``) or a client: identify the
        runs there (optional dependency ``dask[distributed]``; the files must be
        readable by the workers at the same paths).
    workers : int, optional
        Local worker processes; default the usable cores (1: this process).
    out_dir : path, optional
        Report folder (created); None writes nothing.
    plots : bool
        Write the trend_<axis>.png plots into `out_dir`.
    progress : callable, optional
        ``progress(done, total)`` in runs (fractions within a run when known).

    Returns
    -------
    AnalysisReport

    Raises
    ------
    FileNotFoundError
        A path does not exist.
    ValueError
        Unreadable or invalid recordings, a bad machine config, recordings of
        different machines, overlapping UNIX-timed recordings; the message names the
        file (and column, row or config key).
    ImportError
        `scheduler` given without dask.distributed installed.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from plant.recording import Samples, write_recording
    >>> t = np.arange(0.0, 30.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    >>> dq = np.gradient(q, t, axis=0)
    >>> f = 4.0 * np.gradient(dq, t, axis=0) + 5.0 * np.tanh(dq / 1e-3) + 20.0 * dq
    >>> f = f + np.random.default_rng(0).normal(0.0, 0.2, f.shape)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.parquet"
    >>> write_recording(Samples(t=t, q=q, f=f, axis_names=("x",)), path)
    >>> report = analyze([path], workers=1, machine_config=MachineConfig(window=1.0))
    >>> report.labels, report.estimates.n_rows, report.status
    (('inertia_x', 'coulomb_x', 'viscous_x'), 30, {'x': 'healthy'})
    >>> {k: round(v, 1) for k, v in report.runs[0].theta_dict().items()}
    {'inertia_x': 4.0, 'coulomb_x': 5.0, 'viscous_x': 20.0}
    """
    if machine_config is None:
        config = MachineConfig()
    elif isinstance(machine_config, MachineConfig):
        config = machine_config
    elif isinstance(machine_config, str | os.PathLike):
        config = load_machine_config(machine_config)
    else:
        msg = (f"machine_config must be a MachineConfig or a path, "
               f"got {type(machine_config).__name__}")
        raise TypeError(msg)
    out_path = None if out_dir is None else Path(out_dir)
    if out_path is not None and out_path.exists() and not out_path.is_dir():
        msg = f"{out_path}: exists and is not a folder (the report folder)"
        raise ValueError(msg)
    sources = find_recordings(paths if not isinstance(paths, str | os.PathLike) else [paths])
    probes = [_probe(s, config) for s in sources]
    order, ordering = _history_order(sources, probes)
    sources = [sources[i] for i in order]
    probes = [probes[i] for i in order]
    plan = _model_plan(config, probes[0], sources[0])
    for s, p in zip(sources[1:], probes[1:], strict=True):
        missing = [a for a in plan.axis_names if a not in p.axis_names]
        if missing or (config.model.axes is None and p.axis_names != probes[0].axis_names):
            msg = (f"{s.path}: axes {list(p.axis_names)} differ from the history's "
                   f"{list(probes[0].axis_names)} (first run {sources[0].path}); analyse one "
                   "machine per call")
            raise ValueError(msg)
    units = config.model.axis_units
    axis_units = tuple(sorted(units.items())) if isinstance(units, Mapping) else units
    n_runs = len(sources)
    if progress is not None:
        progress(0.0, float(n_runs))

    def task(source: RecordingSource, *, reference: FloatArray | None,
             span: float | None, window: float | None) -> _Task:
        return _Task(source=source, plan=plan, filters=config.filters, window=window,
                     chunk_rows=config.chunk_rows, axis_units=axis_units,
                     reference=None if reference is None else tuple(float(x) for x in reference),
                     span=span)

    # pass 1: excitation reference from the start of the first run (long enough to fit)
    reference = None
    for source in sources:
        ref_run = _run_tasks([task(source, reference=None, span=config.reference_duration,
                                   window=None)], scheduler=scheduler, workers=1,
                             progress=None)[0]
        if isinstance(ref_run, RunEstimates):
            reference = ref_run.reference
            break
    if reference is None:
        msg = (f"no recording is long enough for identification; {sources[0].path}: "
               f"{ref_run.reason}")
        raise ValueError(msg)
    # pass 2: every run, windows and batch, against that reference
    rows = None
    local = scheduler is None and (n_runs == 1 or workers == 1)
    if local and progress is not None:
        rows = [_count_rows(s) for s in sources]
    results = _run_tasks(
        [task(s, reference=reference, span=None, window=config.window) for s in sources],
        scheduler=scheduler, workers=workers, rows=rows,
        progress=None if progress is None else (lambda d: progress(d, float(n_runs))),
    )
    runs = [r for r in results if isinstance(r, RunEstimates)]
    skipped = tuple(r for r in results if isinstance(r, SkippedRun))
    time_base, offsets = _place_runs(runs, config.window, ordering)
    table = _estimate_table(runs, offsets)
    baseline_n = _baseline_rows(table, runs, config)
    table = replace(table, baseline=np.arange(table.n_rows) < baseline_n)
    health, alarms, trends, base_info, result, notes = _monitor(table, runs, offsets, config,
                                                               baseline_n)
    report = AnalysisReport(
        runs=tuple(runs), ordering=ordering, time_base=time_base, offsets=offsets,
        estimates=table, health=MappingProxyType(health), alarms=tuple(alarms),
        trends=MappingProxyType(trends), baseline=MappingProxyType(base_info),
        monitor_result=result, config=config,
        warnings=tuple(f"skipped {r.source.path}: {r.reason}" for r in skipped) + tuple(notes),
        skipped=skipped,
    )
    if out_path is not None:
        files = _write_report(report, out_path, plots=plots)
        report = replace(report, files=files, out_dir=out_path)
    return report


def _place_runs(runs: Sequence[RunEstimates], window: float,
                ordering: str) -> tuple[str, FloatArray]:
    """Time base of the history and each run's offset (module doc, step 2)."""
    offsets = np.zeros(len(runs))
    if ordering == "unix_start_time":
        for prev, cur in zip(runs[:-1], runs[1:], strict=True):
            if cur.t_first <= prev.t_last:
                msg = (f"{cur.source.path}: starts at t = {cur.t_first!r} s, before "
                       f"{prev.source.path} ends (t = {prev.t_last!r} s): recordings of one "
                       "machine must not overlap in time")
                raise ValueError(msg)
        return "unix", offsets
    end = runs[0].t_last
    for k in range(1, len(runs)):
        offsets[k] = end + RUN_GAP_WINDOWS * window - runs[k].t_first
        end = runs[k].t_last + offsets[k]
    return "consecutive", offsets


def _estimate_table(runs: Sequence[RunEstimates], offsets: FloatArray) -> EstimateTable:
    parts: dict[str, list] = {k: [] for k in (
        "run", "kind", "t_start", "t_end", "theta", "std", "exc", "rel")}
    for k, r in enumerate(runs):
        if r.n_windows:
            m = r.n_windows
            parts["t_start"].append(r.window_t_start)
            parts["t_end"].append(r.window_t_end)
            parts["theta"].append(r.window_theta)
            parts["std"].append(r.window_std)
            parts["exc"].append(r.window_excitation)
            parts["rel"].append(r.window_relative_error)
            parts["kind"] += ["window"] * m
        else:
            m = 1
            parts["t_start"].append(np.array([r.t_start]))
            parts["t_end"].append(np.array([r.t_end]))
            parts["theta"].append(r.theta[None])
            parts["std"].append(r.std[None])
            parts["exc"].append(r.excitation[None])
            parts["rel"].append(np.array([r.relative_error]))
            parts["kind"].append("run")
        parts["run"].append(np.full(m, k, dtype=np.int64))
    run = np.concatenate(parts["run"])
    t_start = np.concatenate(parts["t_start"])
    t_end = np.concatenate(parts["t_end"])
    t = 0.5 * (t_start + t_end)
    return EstimateTable(
        labels=runs[0].labels, units=runs[0].units, run=run, kind=tuple(parts["kind"]),
        t=t, t_start=t_start, t_end=t_end, t_history=t + offsets[run],
        theta=np.concatenate(parts["theta"]), std=np.concatenate(parts["std"]),
        excitation=np.concatenate(parts["exc"]), relative_error=np.concatenate(parts["rel"]),
        baseline=np.zeros(run.size, dtype=bool), sources=tuple(r.source.path for r in runs),
    )


def _baseline_rows(table: EstimateTable, runs: Sequence[RunEstimates],
                   config: MachineConfig) -> int:
    """Estimates in the baseline stretch (module doc, step 4)."""
    n = table.n_rows
    target = min(n, max(math.ceil(config.baseline_fraction * n), config.baseline_min_samples))
    if len(runs) == 1 or target >= n:
        return target
    # whole runs: up to the end of the run holding estimate number `target`
    last_run = int(table.run[target - 1])
    return int(np.count_nonzero(table.run <= last_run))


def _monitor(table: EstimateTable, runs: Sequence[RunEstimates], offsets: FloatArray,
             config: MachineConfig, baseline_n: int) -> tuple:
    """Feed the estimates to the monitor; health, alarms (own time), trends, notes."""
    labels = table.labels
    axes = runs[0].axis_names
    std = table.std
    # a parameter without information in a window (infinite std) counts as not excited
    bad = ~np.isfinite(std)
    excitation = np.where(bad, 0.0, table.excitation)
    variance = np.where(bad, 0.0, std * std)
    base_end_t = float(table.t_history[baseline_n - 1])
    info: dict[str, object] = {
        "n_estimates": baseline_n,
        "runs": sorted({table.sources[r] for r in table.run[:baseline_n]},
                       key=lambda s: table.sources.index(s)),
        "t_end": float(table.t[baseline_n - 1]),
        "run_end": table.sources[int(table.run[baseline_n - 1])],
        "rule": (f"first {config.baseline_fraction:.0%} of the estimates, at least "
                 f"{config.baseline_min_samples}" + (", whole runs" if len(runs) > 1 else "")),
    }
    notes: list[str] = []
    if 2 * baseline_n > table.n_rows and baseline_n < table.n_rows:
        notes.append(f"the baseline takes {baseline_n} of the {table.n_rows} estimates: a change "
                     "in it cannot be detected (a shorter [identification] window gives more "
                     "estimates)")
    if baseline_n >= table.n_rows:
        notes.append(f"the baseline takes all {table.n_rows} estimates: nothing is left to test "
                     f"(need more than {config.baseline_min_samples}; record longer or more "
                     "runs, or lower [baseline] min_samples or [identification] window)")
    if table.n_rows < 2:
        health = {a: {"status": "insufficient_excitation", "ready": False, "open_alarms": [],
                      "parameters": {}, "reason": "fewer than 2 estimates"} for a in axes}
        info["calibrated"] = []
        info["uncalibrated"] = {}
        return health, [], {a: {} for a in axes}, info, None, notes
    duration = base_end_t - float(table.t_history[0])
    settings = replace(config.monitor, baseline_duration=duration if duration > 0 else 1e-9)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = replay_monitor(
            table.t_history, table.theta, labels, excitation=excitation, variance=variance,
            settings=settings, causes=config.causes, axes=axes,
        )
    notes += [str(w.message) for w in caught]
    base = result.baseline
    info["calibrated"] = [] if base is None else list(base.keys)
    info["uncalibrated"] = {} if base is None else dict(base.uncalibrated)
    info["n_monitor_baseline"] = int(result.n_baseline_bins)
    health_doc = result.health.to_dict()
    health = {a: dict(h) for a, h in health_doc["health"].items()}
    for a, h in health.items():
        if not h.get("ready", True):
            h["reason"] = "baseline not calibrated: " + "; ".join(
                f"{k}: {why}" for k, why in info["uncalibrated"].items() if k.endswith("_" + a)
            ) if info["uncalibrated"] else "baseline not complete"
    alarms = [_alarm_in_own_time(a.to_dict(), table, runs, offsets) for a in result.alarms]
    unit_of = dict(zip(labels, table.units, strict=True))
    trends: dict[str, dict[str, dict[str, object]]] = {}
    for a, h in health.items():
        out = {}
        for p, ph in h.get("parameters", {}).items():
            b, level = ph.get("baseline"), ph.get("level")
            rel = None if b in (None, 0.0) or level is None else (level - b) / abs(b)
            out[p] = {"baseline": b, "level": level, "slope": ph.get("slope"),
                      "slope_std": ph.get("slope_std"), "relative_change": rel,
                      "unit": _channel_unit(p, a, unit_of)}
        trends[a] = out
    return health, alarms, trends, info, result, notes


def _channel_unit(parameter: str, axis: str, unit_of: Mapping[str, str]) -> str | None:
    if parameter.startswith("periodic"):
        side = parameter.removeprefix("periodic")
        label = f"periodic_sin{side}_{axis}"
    else:
        label = f"{parameter}_{axis}"
    return unit_of.get(label)


_TIME_KEYS = ("onset", "onset_cusum", "detected_at", "last_detection", "acknowledged_at",
              "cleared_at")


def _run_at(t_hist: float, table: EstimateTable, runs: Sequence[RunEstimates],
            offsets: FloatArray) -> int:
    """The run a history time falls in (the last run starting at or before it)."""
    starts = np.array([r.t_first for r in runs]) + offsets
    k = int(np.searchsorted(starts, t_hist, side="right")) - 1
    return max(0, k)


def _alarm_in_own_time(d: dict[str, object], table: EstimateTable,
                       runs: Sequence[RunEstimates], offsets: FloatArray) -> dict[str, object]:
    """An alarm dict with its times in the own time base of the run of its onset."""
    out = dict(d)
    onset = d.get("onset")
    k = _run_at(float(onset), table, runs, offsets) if onset is not None else 0
    if onset is not None and k + 1 < len(runs) and float(onset) > runs[k].t_last + offsets[k]:
        # between two runs (the step's change time is the midpoint between the last
        # sample before and the first after): the change is first seen in the next run
        out["onset_between_runs"] = [runs[k].source.path, runs[k + 1].source.path]
        k += 1
    out["run"] = runs[k].source.path
    out["run_index"] = k
    out["onset_history"] = onset
    for key in _TIME_KEYS:
        value = d.get(key)
        if value is not None:
            j = k if key == "onset" else _run_at(float(value), table, runs, offsets)
            out[key] = float(value) - float(offsets[j])
            if key != "onset":
                out[key + "_run"] = runs[j].source.path
    interval = d.get("onset_interval")
    if interval is not None:
        out["onset_interval"] = [None if x is None else float(x) - float(offsets[k])
                                 for x in interval]
    return out


# -- files ------------------------------------------------------------------------------
def _write_report(report: AnalysisReport, out_dir: Path, *, plots: bool) -> tuple[Path, ...]:
    """Write every file to a temporary folder, then move them into `out_dir`."""
    import json

    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
    try:
        frame = report.estimates.to_frame()
        frame.to_csv(tmp / "estimates.csv", index=False, lineterminator="\n")
        frame.to_parquet(tmp / "estimates.parquet", index=False)
        names = list(REPORT_FILES)
        if plots and report.monitor_result is not None:
            for axis in report.axis_names:
                name = f"trend_{axis}.png"
                _plot_trends(report, axis, tmp / name)
                names.append(name)
        final = tuple(out_dir / n for n in names)
        doc = report.to_json_dict()
        doc["files"] = [str(p) for p in final]
        (tmp / "report.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n",
                                         encoding="utf-8")
        if not out_dir.exists():
            os.replace(tmp, out_dir)
            return final
        for old in out_dir.glob("trend_*.png"):  # plots of a previous analysis
            if old.name not in names:
                old.unlink()
        for n in names:
            os.replace(tmp / n, out_dir / n)
        return final
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _channel_series(table: EstimateTable, parameter: str,
                    axis: str) -> tuple[FloatArray, FloatArray]:
    """Value and std of a monitored channel at every estimate (all rows, gated too)."""
    labels = table.labels
    if parameter.startswith("periodic"):
        side = parameter.removeprefix("periodic")
        i = labels.index(f"periodic_sin{side}_{axis}")
        j = labels.index(f"periodic_cos{side}_{axis}")
        a, b = table.theta[:, i], table.theta[:, j]
        amp = np.hypot(a, b)
        # delta method: Var A ~ (a^2 Var a + b^2 Var b) / A^2
        with np.errstate(invalid="ignore", divide="ignore"):
            var = (a * a * table.std[:, i] ** 2 + b * b * table.std[:, j] ** 2) / (amp * amp)
        return amp, np.sqrt(var)
    i = labels.index(f"{parameter}_{axis}")
    return table.theta[:, i], table.std[:, i]


def _plot_trends(report: AnalysisReport, axis: str, path: Path) -> Path:
    """PNG of one axis: per monitored parameter the estimates with 95 % intervals, the
    Kalman trend, the baseline and the alarms (onset and its interval)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    result = report.monitor_result
    table = report.estimates
    params = list(report.health[axis].get("parameters", {}))
    t0 = float(table.t_history[0])
    x = table.t_history - t0
    fig, axes = plt.subplots(max(1, len(params)), 1, figsize=(9, 2.6 * max(1, len(params))),
                             sharex=True, squeeze=False)
    n_base = int(np.count_nonzero(table.baseline))
    starts = [float(r.t_first + report.offsets[k]) - t0 for k, r in enumerate(report.runs)]
    colors = {"break": "tab:red", "wear": "tab:orange"}
    for ax, parameter in zip(axes[:, 0], params, strict=False):
        key = f"{parameter}_{axis}"
        c = result.keys.index(key)
        value, std = _channel_series(table, parameter, axis)
        ok = np.asarray(result.valid[:, c], dtype=bool)
        unit = report.trends[axis].get(parameter, {}).get("unit") or ""
        ax.errorbar(x[ok], value[ok], yerr=1.96 * np.nan_to_num(std[ok], posinf=0.0),
                    fmt=".", ms=3, lw=0.6, color="tab:blue", label="estimate +/- 95 %")
        if (~ok).any():
            ax.plot(x[~ok], value[~ok], "x", ms=3, color="0.6", label="not excited")
        ax.plot(x, result.level[:, c], color="k", lw=0.9, label="Kalman trend")
        base = report.health[axis]["parameters"][parameter].get("baseline")
        if base is not None:
            ax.axhline(base, color="tab:green", lw=0.8, ls="--", label="baseline mean")
        if n_base:
            ax.axvspan(x[0], x[n_base - 1], color="tab:green", alpha=0.08, label="baseline")
        if 1 < len(starts) <= 100:
            for s0 in starts[1:]:
                ax.axvline(s0, color="0.85", lw=0.5, zorder=0)
        for alarm in result.alarms:
            if alarm.axis != axis or alarm.parameter != parameter:
                continue
            color = colors.get(str(alarm.kind), "tab:purple")
            lo, hi = alarm.onset_interval
            if math.isfinite(lo) and math.isfinite(hi) and hi > lo:
                ax.axvspan(lo - t0, hi - t0, color=color, alpha=0.15)
            ax.axvline(alarm.onset - t0, color=color, lw=1.2,
                       label=f"{alarm.kind} ({alarm.direction}) onset")
        ax.set_ylabel(f"{parameter} [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best", ncol=3)
    status = report.health[axis]["status"]
    axes[0, 0].set_title(f"axis {axis}: {status} ({len(report.runs)} run(s), "
                         f"{table.n_rows} estimates)")
    label = "history time since the first estimate [s]"
    if report.time_base == "unix":
        import datetime

        stamp = datetime.datetime.fromtimestamp(t0, tz=datetime.UTC).isoformat(timespec="seconds")
        label += f" (first estimate at {stamp})"
    axes[-1, 0].set_xlabel(label)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


__all__ = [
    "DEFAULT_MODEL_PARAMETERS",
    "MODEL_PARAMETERS",
    "REPORT_FILES",
    "SOURCE_KINDS",
    "UNIX_TIME_MIN",
    "AnalysisReport",
    "EstimateTable",
    "MachineConfig",
    "ModelConfig",
    "RecordingSource",
    "RunEstimates",
    "SkippedRun",
    "analyze",
    "find_recordings",
    "load_machine_config",
    "machine_config_from_mapping",
]
