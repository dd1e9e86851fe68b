"""The machine config: the axes' model and the analysis settings of one machine.

Shared by ``torquewatch analyze``, ``explain`` and ``serve`` (a machine registered with
the service carries the same tables). Every table and key is optional::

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
    window = 5.0                     # [s] (default: chosen from the data by analyze)
    window_step = 5.0                # [s] estimate spacing (default: window, or chosen)
    chunk_rows = 100000              # rows read at a time
    reference_duration = 300.0       # [s] of the first run for the excitation reference
                                     # (or [baseline] duration, where shorter)

    [baseline]                       # default: chosen from the data by analyze
    fraction = 0.25                  # of the history's estimates
    min_samples = 20                 # (with fraction: the rule "at least this many")
    duration = 30.0                  # [s] of excited operation that calibrate the
                                     # monitor (streams: the service; analyze: the
                                     # baseline stretch of the history)

    [controller]                     # the machine's own controller, for the
    kind = "cascade_pp"              # simulation check of ``explain``; kept as a
    kp = 50.0                        # read-only mapping, validated by its consumer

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
    motion_correction = true         # compare like with like (monitor.motion)

    [causes.coulomb.up]              # extends the monitor's determination table
    part = "linear guide"
    causes = ["damaged carriage"]

Model defaults, without a machine config: a ``cartesian`` mechanism (independent
axes) with the recording's axes and units, fitted parameters ``inertia``, ``coulomb``
and ``viscous`` per axis (v_eps = 1e-3 m/s). Left out by default: the periodic
disturbance, whose spatial frequency is machine specific (it is fitted when
``spatial_frequency`` is given), and the ``sqrt`` term, which on ordinary motion is so
collinear with Coulomb and viscous friction that fitting it multiplies their standard
deviations by 3 to 4 (measured on the simulated XY-table; its physics is then
absorbed by the two); add ``"sqrt"`` to ``parameters`` to fit the paper's full
merged model.

Errors name the file, the table and the key.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from types import MappingProxyType

import numpy as np

from estimator.identify import FilterSettings, RegressorSpec
from estimator.regressor import MECHANISMS, ModelStructure
from estimator.terms import CATALOG, term
from monitor import CauseTable, MonitorSettings

from ._toml import load_toml
from ._toml import table as toml_table

#: Model parameters a config may list (``periodic``: the sine and cosine pair).
MODEL_PARAMETERS: tuple[str, ...] = ("inertia", "coulomb", "sqrt", "viscous", "periodic")
DEFAULT_MODEL_PARAMETERS: tuple[str, ...] = ("inertia", "coulomb", "viscous")

_MONITOR_FIXED = {
    "sample_period": "set by the analysis: one monitored sample per estimate",
    "baseline_duration": "set by the analysis; give [baseline] duration instead",
}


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
    window : float, optional
        Identification window [s], > 0; None (default): chosen by ``analyze`` from the
        data (:func:`api.analysis.choose_window`).
    window_step : float, optional
        Spacing of the windowed estimates [s], > 0, `window` a whole number of it
        (overlapping windows); None (default): `window` when that is configured (no
        overlap), else chosen with the window by ``analyze``.
    chunk_rows : int
        Rows read at a time, >= 1000; default 100 000.
    reference_duration : float
        Length of the first run used for the excitation reference [s]; default 300.
        A configured ``[baseline] duration`` shorter than it is used instead (the
        service's reference: the baseline's motion).
    baseline_fraction : float, optional
        Least fraction of the estimates in the baseline, in (0, 1); None (default):
        the baseline is chosen from the data (see :mod:`api.analysis`). Giving it or
        `baseline_min_samples` selects the fixed rule "at least this fraction and at
        least this many estimates" (0.25 and 20 for the one not given).
    baseline_min_samples : int, optional
        Least number of estimates in the baseline, >= 2.
    baseline_duration : float, optional
        Seconds of excited operation that calibrate the monitor [s], > 0: for a stream
        (the service) the first `baseline_duration` seconds of excited operation, for
        ``analyze`` the baseline stretch of the history; None: chosen by the consumer.
    monitor : MonitorSettings
        Monitor settings; ``sample_period`` must be None (one sample per estimate).
    controller : mapping, optional
        The ``[controller]`` table as a read-only mapping (nested tables read-only too,
        arrays as tuples); its content is validated by its consumer (``explain``'s
        simulation check). None: no table.
    causes : CauseTable, optional
        Determination table; None: the monitor's default.
    source : str
        Where the config comes from (a file path, or "defaults").

    Examples
    --------
    >>> c = MachineConfig()
    >>> c.window, c.monitor.sample_period, c.model.fitted_parameters
    (None, None, ('inertia', 'coulomb', 'viscous'))
    >>> c = MachineConfig(baseline_duration=30.0, controller={"kind": "pid", "kp": [1, 2]})
    >>> c.baseline_duration, c.controller["kp"], c.controller is not None
    (30.0, (1, 2), True)
    """

    model: ModelConfig = field(default_factory=ModelConfig)
    filters: FilterSettings = field(default_factory=FilterSettings)
    window: float | None = None
    window_step: float | None = None
    chunk_rows: int = 100_000
    reference_duration: float = 300.0
    baseline_fraction: float | None = None
    baseline_min_samples: int | None = None
    baseline_duration: float | None = None
    monitor: MonitorSettings = field(default_factory=_default_monitor_settings)
    controller: Mapping[str, object] | None = None
    causes: CauseTable | None = None
    source: str = "defaults"

    def __post_init__(self) -> None:
        if self.window is not None:
            object.__setattr__(self, "window", _positive_float(self.window, "window", "[s]"))
        if self.window_step is not None:
            step = _positive_float(self.window_step, "window_step", "[s]")
            object.__setattr__(self, "window_step", step)
            blocks = None if self.window is None else round(self.window / step)
            if blocks is None or blocks < 1 or abs(blocks * step - self.window) > (
                    1e-6 * self.window):
                msg = (f"window_step needs a window that is a whole number of it [s], got "
                       f"window = {self.window!r} and window_step = {step!r}")
                raise ValueError(msg)
        _positive_float(self.reference_duration, "reference_duration", "[s]")
        if isinstance(self.chunk_rows, bool) or not isinstance(self.chunk_rows, int) or (
            self.chunk_rows < 1000
        ):
            msg = f"chunk_rows must be an integer >= 1000 [rows], got {self.chunk_rows!r}"
            raise ValueError(msg)
        if self.baseline_fraction is not None:
            frac = _as_float(self.baseline_fraction, "baseline_fraction")
            if not 0.0 < frac < 1.0:
                msg = f"baseline_fraction must be in (0, 1), got {self.baseline_fraction!r}"
                raise ValueError(msg)
        n = self.baseline_min_samples
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 2):
            msg = f"baseline_min_samples must be an integer >= 2, got {n!r}"
            raise ValueError(msg)
        if self.baseline_duration is not None:
            object.__setattr__(self, "baseline_duration", _positive_float(
                self.baseline_duration, "baseline_duration", "[s]"))
        if self.controller is not None:
            if not isinstance(self.controller, Mapping):
                msg = f"controller must be a table, got {type(self.controller).__name__}"
                raise ValueError(msg)
            object.__setattr__(self, "controller", _frozen(self.controller, "controller"))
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
            "identification": {"window": self.window, "window_step": self.window_step,
                               "chunk_rows": self.chunk_rows,
                               "reference_duration": self.reference_duration},
            "baseline": {"fraction": self.baseline_fraction,
                         "min_samples": self.baseline_min_samples,
                         "duration": self.baseline_duration},
            "monitor": self.monitor.to_dict(),
            "controller": None if self.controller is None else _thawed(self.controller),
        }


def _frozen(value: object, name: str) -> object:
    """Read-only copy of a TOML value: tables as MappingProxyType, arrays as tuples."""
    if isinstance(value, Mapping):
        out = {}
        for k, x in value.items():
            if not isinstance(k, str):
                msg = f"{name}: keys must be text, got {k!r}"
                raise ValueError(msg)
            out[k] = _frozen(x, f"{name}.{k}")
        return MappingProxyType(out)
    if isinstance(value, list | tuple):
        return tuple(_frozen(x, f"{name}[{i}]") for i, x in enumerate(value))
    return value


def _thawed(value: object) -> object:
    """Plain dicts and lists of a value made by :func:`_frozen` (for JSON)."""
    if isinstance(value, Mapping):
        return {k: _thawed(x) for k, x in value.items()}
    if isinstance(value, tuple):
        return [_thawed(x) for x in value]
    return value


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


_TABLES = ("model", "filters", "identification", "baseline", "monitor", "controller",
           "causes")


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
                                  ("window", "window_step", "chunk_rows",
                                   "reference_duration")),
                                 ("baseline", base, ("fraction", "min_samples", "duration"))):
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
    controller_t = data.get("controller")
    if controller_t is not None and not isinstance(controller_t, Mapping):
        msg = f"{where}: [controller] must be a table"
        raise ValueError(msg)
    values: dict[str, object] = {"model": model, "filters": filters, "monitor": monitor,
                                 "causes": causes, "source": where,
                                 "controller": controller_t}
    for key in ("window", "window_step", "chunk_rows", "reference_duration"):
        if key in ident:
            values[key] = ident[key]
    if "fraction" in base:
        values["baseline_fraction"] = base["fraction"]
    if "min_samples" in base:
        values["baseline_min_samples"] = base["min_samples"]
    if "duration" in base:
        values["baseline_duration"] = base["duration"]
    try:
        return MachineConfig(**values)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        table = "monitor" if "monitor" in str(exc) else (
            "baseline" if "baseline" in str(exc) else (
                "controller" if "controller" in str(exc) else "identification"))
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


# -- the regressor a config fits ---------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class ModelPlan:
    """Plain description of the regressor for given axes (picklable: rebuilt in each worker).

    Built by :func:`model_plan`; :meth:`spec` gives the RegressorSpec the identification
    fits.
    """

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
        """The regressor (structure, fitted labels, extra terms, axis units)."""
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
            if axis is None or base_name(name) in keep
        )
        return RegressorSpec(structure=structure, labels=labels,
                             terms=tuple(term(n) for n in self.terms),
                             axis_units=self.axis_units)


def base_name(name: str) -> str:
    """Model parameter of a structure name: periodic_sin_pos -> periodic, coulomb_neg -> coulomb."""
    name = name.removesuffix("_pos").removesuffix("_neg")
    return "periodic" if name.startswith("periodic_") else name


def model_plan(config: MachineConfig, axis_names: Sequence[str], axis_units: Sequence[str], *,
               where: str = "recording") -> ModelPlan:
    """The regressor that `config` fits to a recording with these axes and units.

    Parameters
    ----------
    config : MachineConfig
    axis_names, axis_units : sequence of str
        The recording's axes and their units (``"m"`` / ``"rad"``).
    where : str
        Names the recording in errors.

    Raises
    ------
    ValueError
        A configured axis is not in the recording, the mechanism needs other axes, or
        the spatial frequencies do not match the axes.

    Examples
    --------
    >>> plan = model_plan(MachineConfig(), ("x", "y"), ("m", "m"))
    >>> plan.spec().labels[:3]
    ('inertia_x', 'coulomb_x', 'viscous_x')
    """
    axis_names, axis_units = tuple(axis_names), tuple(axis_units)
    model = config.model
    names = axis_names if model.axes is None else model.axes
    missing = [a for a in names if a not in axis_names]
    if missing:
        msg = (f"{where}: [model] axes: {missing} not in the recording; it has axes "
               f"{list(axis_names)}")
        raise ValueError(msg)
    units = tuple(axis_units[axis_names.index(a)] for a in names)
    if model.mechanism == "two_link_arm" and len(names) != 2:
        msg = (f"{where}: [model] mechanism 'two_link_arm' needs 2 axes, the analysis "
               f"has {list(names)} (choose them with [model] axes)")
        raise ValueError(msg)
    sf = model.spatial_frequency
    if sf is None:
        freq = (1.0,) * len(names)  # unused: periodic columns off
    elif isinstance(sf, float):
        freq = (sf,) * len(names)
    elif isinstance(sf, tuple):
        if len(sf) != len(names):
            msg = (f"{where}: [model] spatial_frequency has {len(sf)} values for the "
                   f"{len(names)} axes {list(names)}")
            raise ValueError(msg)
        freq = sf
    else:
        missing = [a for a in names if a not in sf]
        if missing:
            msg = f"{where}: [model] spatial_frequency has no value for axes {missing}"
            raise ValueError(msg)
        freq = tuple(sf[a] for a in names)
    return ModelPlan(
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


__all__ = [
    "DEFAULT_MODEL_PARAMETERS",
    "MODEL_PARAMETERS",
    "MachineConfig",
    "ModelConfig",
    "ModelPlan",
    "base_name",
    "load_machine_config",
    "machine_config_from_mapping",
    "model_plan",
]
