"""Fault-injection campaigns: many simulated runs, monitored and scored against the truth.

A campaign (issue 3, "Campaigns from the CLI") simulates N runs per *scenario* of one
machine: healthy runs, and steps (breaks) and ramps (wear) of several sizes on the
Coulomb friction, the viscous friction and the periodic-disturbance amplitude of
each axis, with random onset times. Every run's parameter estimates (the Slotine-Li
controller's, seed section 3.4) go through the monitor (:mod:`monitor`), and the
alarms are scored against the injected fault.

Campaign file
-------------
A scenario file (:mod:`api.scenario`: ``[plant]``, ``[trajectory]``, ``[controller]``,
``[simulation]``) plus two tables; every key is optional, the defaults are the
built-in default campaign (:func:`default_campaign`)::

    [simulation]
    duration = 120.0          # length of every run [s]
    seed = 0                  # the campaign seed: layout, onsets and all noise
    log_every = 10            # estimates logged at 1 / (dt log_every) = 100 Hz

    [campaign]
    runs = 12                 # runs per fault scenario
    healthy_runs = 500        # healthy runs (false-alarm exposure)
    reference_runs = 20       # healthy reference runs per batch (the baseline)
    batches = 2               # simulation batches (fixed: results do not depend on workers)
    axes = ["x", "y"]         # faulted axes (default: all)
    parameters = ["coulomb", "viscous", "periodic"]   # also "sqrt"
    kinds = ["step", "ramp"]
    step_sizes = [0.1, 0.2, 0.5]     # relative change of the plant parameter
    ramp_sizes = [0.1, 0.2, 0.5]     # relative rise per ramp_duration
    ramp_duration = 60.0      # [s]; ramps continue to the end of the run (sustained wear)
    onset = [40.0, 70.0]      # onset times drawn uniformly in [low, high] [s]
    monitor_from = 20.0       # monitoring starts here [s] (the first stretch settles)
    converge_time = 60.0      # pre-run that converges the estimates [s]; 0: none
    force_noise = 0.5         # std of the white force disturbance, every axis [N]; 0: plant's
    plot_runs = 4             # example runs in traces.png

    [monitor]                 # monitor.MonitorSettings, keys and units as there
    sample_period = 2.0       # [s]: one circle of the paper's task per bin
    false_alarm_hours = 10.0  # one false alarm per 10 h stated (whole monitor)
    min_change = 0.1

Errors name the file, the table and the key.

Runs
----
Every run starts on the trajectory with the same converged estimate theta_0 and runs
for ``duration`` seconds. theta_0 comes from a pre-run (``converge_time``, 4 healthy
runs, the first half at 10 times the adaptation rate, then at the scenario's rate;
the mean of the last quarter): on the circle the Coulomb, sqrt and viscous columns
are nearly collinear and their split drifts for minutes from the nominal projection
(:func:`api.truth.nominal_theta`, measured: sqrt_x 3.8 -> 1.3 over 240 s), which a
monitor would rightly call wear. A machine that has worked for hours has long
converged; the campaign starts there. The first ``monitor_from`` seconds of every run
(the estimate noise building up from a common start) are not monitored.

Faults: a step multiplies the parameter by (1 + size) at the onset
(:class:`plant.faults.AbruptFault`); a ramp adds ``size * value / ramp_duration`` per
second from the onset to the end of the run (:class:`plant.faults.GradualWear`), the
value being the ``_pos`` field of the plant. The periodic amplitude
sqrt(sin^2 + cos^2) changes through both coefficients in proportion, so its phase is
kept and the amplitude follows the same law.

Runs are simulated in ``batches`` fixed batches, vectorized over runs
(:class:`plant.sim.PlantSim`, one seeded generator per batch); a worker process
simulates and monitors one batch at a time. The layout (which run holds which fault
and onset, which batch) and the seeds come from ``seed`` alone, so the same spec
gives the same result with any number of workers.

Baseline
--------
Each batch carries ``reference_runs`` healthy runs of its own, simulated with it (at
almost no cost: the batch is vectorized) and never scored. Their monitored stretches
(``monitor_from`` to the end) are pooled into the batch's baseline
(:func:`monitor.fit_baseline`): 20 runs x 100 s = 33.3 min by default, above the 30
minutes the monitor's false-alarm guarantee wants. Each batch is thereby one draw of
the baseline; the stated false-alarm rate holds with probability 0.9 over that draw
(:mod:`monitor.cusum`). Exposure for the false-alarm rate is the monitored time of
the healthy (non-reference) runs.

Monitoring
----------
The 100 Hz estimates are averaged over bins of the monitor's ``sample_period`` on a
grid from ``monitor_from`` (a trailing partial bin is dropped) and handed to
:func:`monitor.replay_monitor` with ``sample_period=None``: the bin means are exactly
the monitor's own (mean of the samples; the periodic amplitude of the mean sine and
cosine coefficients), computed once for all runs of a batch instead of per run
(replay_monitor's binning loops over the positions within a bin: 200 passes for 2 s
bins at 100 Hz, 70 % of its time). The excitation (:func:`estimator.excitation`,
2 s window, relative to the task itself) is computed once along the desired
trajectory, which every run tracks to within micrometres.

The campaign's ``[monitor]`` defaults differ from the monitor's in two places:

* ``sample_period = 2`` s, the circle's period, so that every bin averages whole
  cycles of the estimates' trajectory-periodic oscillation. Measured on the default
  campaign (same simulation, monitored three ways): with 0.5 s bins 56 % of the steps
  are called wear (the estimator's slow re-split of the collinear Coulomb / sqrt /
  viscous terms after a step looks like a ramp) and 81 % of the detections are
  determined right, with 2 false alarms in 13.9 h; 1 s bins: 18 % and 93 %, none;
  2 s bins: 1.4 % and 99.8 %, none.
* ``false_alarm_hours = 10``: a rate that the campaign's exposure (13.9 h) can test.

Scoring
-------
Per run (the results table, :meth:`CampaignResult.to_frame`):

* an alarm is announced when its bin closes, at the bin's last sample (the bin's
  mean time ``detected_at`` plus half its span): that is when a monitor fed in real
  time could raise it;
* a false alarm is an alarm announced before the onset (every alarm of a healthy run),
  and every alarm after the onset besides the one that determines the fault (below):
  one physical event is one alarm (the monitor lists the other parameters it moved as
  the alarm's ``side_effects``, which are not alarms), so a repeat alarm on the faulted
  parameter, or an alarm on another parameter or axis, is a false alarm
  (``pre_onset_alarms`` + ``extra_alarms`` = ``false_alarms``);
* detected: an alarm announced at or after the onset; ``delay`` = first such
  announcement - onset [s];
* determination: among the alarms raised after the onset, the one with the largest
  standardized change |value_after - value_before| / sigma_lr (sigma_lr the
  channel's baseline long-run std) names the axis and parameter (a change that moves
  several collinear estimates is most evident in its own); its kind is the detected
  kind, its onset estimate gives ``onset_error`` = estimate - true onset [s]. The
  first alarm's axis and parameter are kept too (``first_axis``, ``first_parameter``)
  to compare the rules;
* kind: healthy -> none, step -> break, ramp -> wear. A ramp whose separability at
  the alarm's last assessment (:meth:`monitor.Baseline.separability`, sustained ramp,
  rise = size x age / ramp_duration x baseline mean, age = last detection - onset) is
  below chi2_{1, confidence} counts as either break or wear (``either``).
"""

from __future__ import annotations

import math
import queue as queue_module
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from estimator.excitation import excitation as excitation_measure
from monitor import Alarm, Baseline, MonitorSettings, fit_baseline, replay_monitor
from plant.faults import AbruptFault, Fault, GradualWear
from plant.model import PlantParams
from plant.sim import PlantSim, simulate

from ._json import dumps, json_clean
from ._toml import load_toml
from ._types import FloatArray
from .scenario import Scenario, build_controller, initial_theta, scenario_from_mapping
from .service import default_workers

#: Parameters a campaign can fault, as monitored channels (``periodic``: the amplitude).
FAULT_PARAMETERS: tuple[str, ...] = ("coulomb", "sqrt", "viscous", "periodic")
#: Fault kinds and the monitor's name for them.
KINDS: dict[str, str] = {"step": "break", "ramp": "wear"}
#: Classes of the confusion matrix (true kind in rows, detected kind in columns).
CLASSES: tuple[str, ...] = ("none", "break", "wear")
#: Detected kinds: the classes and ``change`` (break or wear, not yet told apart).
DETECTED: tuple[str, ...] = (*CLASSES, "change")
#: The pre-run that converges the estimates: runs and adaptation speed-up of its first half.
CONVERGE_RUNS = 4
CONVERGE_SPEEDUP = 10.0
#: Simulation chunk [s]: bounds the memory of the 100 Hz logs of a large batch.
_CHUNK = 10.0
#: Monitoring counts as this fraction of a batch's simulation in the progress total.
_MONITOR_SHARE = 0.1

Progress = Callable[[float, float], None]


def _default_scenario() -> Scenario:
    return Scenario(duration=120.0, log_every=10, seed=0)


def _default_monitor() -> MonitorSettings:
    return MonitorSettings(sample_period=2.0, false_alarm_hours=10.0, min_change=0.1)


@dataclass(frozen=True, kw_only=True)
class FaultCase:
    """One scenario of a campaign: healthy, or a step or ramp on one channel.

    Parameters
    ----------
    kind : str
        ``healthy``, ``step`` or ``ramp``.
    axis, parameter : str or None
        Faulted axis and channel (``coulomb``, ``sqrt``, ``viscous``, ``periodic``);
        None for healthy.
    size : float
        Relative change of the plant parameter (step), or relative rise per
        ``ramp_duration`` (ramp); 0 for healthy.

    Examples
    --------
    >>> FaultCase(kind="step", axis="y", parameter="coulomb", size=0.2).name
    'step coulomb y +20 %'
    >>> FaultCase(kind="healthy").true_kind
    'none'
    """

    kind: str
    axis: str | None = None
    parameter: str | None = None
    size: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("healthy", *KINDS):
            msg = f"kind must be 'healthy', 'step' or 'ramp', got {self.kind!r}"
            raise ValueError(msg)
        if self.kind != "healthy":
            if self.parameter not in FAULT_PARAMETERS:
                msg = f"parameter must be one of {FAULT_PARAMETERS}, got {self.parameter!r}"
                raise ValueError(msg)
            if not (isinstance(self.size, int | float) and math.isfinite(self.size)
                    and self.size > -1.0 and self.size != 0.0):
                msg = f"size must be a relative change > -1 and != 0, got {self.size!r}"
                raise ValueError(msg)

    @property
    def name(self) -> str:
        """``healthy`` or ``<kind> <parameter> <axis> <+size %>``."""
        if self.kind == "healthy":
            return "healthy"
        return f"{self.kind} {self.parameter} {self.axis} {100.0 * self.size:+.4g} %"

    @property
    def true_kind(self) -> str:
        """none, break or wear."""
        return "none" if self.kind == "healthy" else KINDS[self.kind]


@dataclass(frozen=True, kw_only=True)
class CampaignSpec:
    """Everything a campaign needs (see the module docstring for keys and units).

    Examples
    --------
    >>> spec = default_campaign()
    >>> len(spec.cases()), spec.n_test_runs, round(spec.baseline_minutes, 1)
    (37, 932, 33.3)
    """

    scenario: Scenario = field(default_factory=_default_scenario)
    monitor: MonitorSettings = field(default_factory=_default_monitor)
    runs: int = 12
    healthy_runs: int = 500
    reference_runs: int = 20
    batches: int = 2
    axes: tuple[str, ...] = ()
    parameters: tuple[str, ...] = ("coulomb", "viscous", "periodic")
    kinds: tuple[str, ...] = ("step", "ramp")
    step_sizes: tuple[float, ...] = (0.1, 0.2, 0.5)
    ramp_sizes: tuple[float, ...] = (0.1, 0.2, 0.5)
    ramp_duration: float = 60.0
    onset: tuple[float, float] = (40.0, 70.0)
    monitor_from: float = 20.0
    converge_time: float = 60.0
    force_noise: float = 0.5
    plot_runs: int = 4

    def __post_init__(self) -> None:
        sc = self.scenario
        for name in ("runs", "healthy_runs", "reference_runs", "batches", "plot_runs"):
            value = getattr(self, name)
            low = 1 if name in ("batches", "reference_runs") else 0
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                msg = f"{name} must be an integer >= {low}, got {value!r}"
                raise ValueError(msg)
        axes = tuple(self.axes) or sc.plant.axis_names
        unknown = [a for a in axes if a not in sc.plant.axis_names]
        if unknown:
            msg = f"axes must be among the plant's {sc.plant.axis_names}, got {list(axes)}"
            raise ValueError(msg)
        object.__setattr__(self, "axes", axes)
        for name, allowed in (("parameters", FAULT_PARAMETERS), ("kinds", tuple(KINDS))):
            values = tuple(getattr(self, name))
            if any(v not in allowed for v in values) or len(set(values)) != len(values):
                msg = f"{name} must be distinct values among {allowed}, got {list(values)}"
                raise ValueError(msg)
            object.__setattr__(self, name, values)
        for name in ("step_sizes", "ramp_sizes"):
            values = tuple(float(v) for v in getattr(self, name))
            if any(not (math.isfinite(v) and v > -1.0 and v != 0.0) for v in values):
                msg = f"{name} must be relative changes > -1 and != 0, got {list(values)}"
                raise ValueError(msg)
            object.__setattr__(self, name, values)
        for name, unit in (("ramp_duration", "[s]"),):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                msg = f"{name} must be > 0 {unit}, got {getattr(self, name)!r}"
                raise ValueError(msg)
        for name, unit in (("monitor_from", "[s]"), ("converge_time", "[s]"),
                           ("force_noise", "[N]")):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                msg = f"{name} must be >= 0 {unit}, got {value!r}"
                raise ValueError(msg)
        unwatched = [p for p in self.parameters if p not in self.monitor.parameters]
        if unwatched:
            msg = (f"parameters {unwatched} are not watched by the monitor "
                   f"([monitor] parameters = {list(self.monitor.parameters)})")
            raise ValueError(msg)
        onset = tuple(float(v) for v in self.onset)
        if len(onset) != 2 or not (self.monitor_from < onset[0] <= onset[1] < sc.duration):
            msg = (f"onset must be [low, high] [s] with monitor_from ({self.monitor_from:g}) < "
                   f"low <= high < simulation.duration ({sc.duration:g}), got {list(self.onset)}")
            raise ValueError(msg)
        object.__setattr__(self, "onset", onset)
        if self.monitor.sample_period is None:
            msg = "monitor.sample_period must be given [s] for a campaign (the bin width)"
            raise ValueError(msg)
        for name, value in (("monitor.sample_period", self.monitor.sample_period),
                            ("monitor_from", self.monitor_from)):
            ratio = value / self.log_period
            if abs(ratio - round(ratio)) > 1e-6 or (name != "monitor_from" and round(ratio) < 1):
                msg = (f"{name} must be a multiple of the log period dt * log_every = "
                       f"{self.log_period:g} [s], got {value!r}")
                raise ValueError(msg)
        if self.n_bins < 4:
            msg = (f"the monitored stretch (simulation.duration - monitor_from = "
                   f"{sc.duration - self.monitor_from:g} s) must hold >= 4 bins of "
                   f"monitor.sample_period = {self.monitor.sample_period:g} s")
            raise ValueError(msg)
        if self.n_test_runs == 0:
            msg = "a campaign needs runs: healthy_runs or runs with kinds and sizes must be > 0"
            raise ValueError(msg)

    # -- derived -------------------------------------------------------------------------
    @property
    def log_period(self) -> float:
        """Period of the logged estimates [s]."""
        return self.scenario.dt * self.scenario.log_every

    @property
    def bin_samples(self) -> int:
        """Logged samples per monitored bin."""
        return int(round(self.monitor.sample_period / self.log_period))

    @property
    def n_bins(self) -> int:
        """Monitored bins per run (from monitor_from, trailing partial bin dropped)."""
        n_log = int(round(self.scenario.duration / self.scenario.dt)) // self.scenario.log_every
        return (n_log - int(round(self.monitor_from / self.log_period))) // self.bin_samples

    @property
    def monitored_seconds(self) -> float:
        """Monitored time of one run [s]."""
        return self.n_bins * self.monitor.sample_period

    @property
    def baseline_minutes(self) -> float:
        """Pooled reference time of one batch's baseline [min]."""
        return self.reference_runs * self.monitored_seconds / 60.0

    def cases(self) -> tuple[FaultCase, ...]:
        """The scenarios: healthy first, then kinds x parameters x axes x sizes."""
        out = [FaultCase(kind="healthy")] if self.healthy_runs else []
        for kind in self.kinds:
            sizes = self.step_sizes if kind == "step" else self.ramp_sizes
            for parameter in self.parameters:
                for axis in self.axes:
                    out += [FaultCase(kind=kind, axis=axis, parameter=parameter, size=s)
                            for s in sizes]
        if not self.runs:
            out = out[:1] if self.healthy_runs else []
        return tuple(out)

    @property
    def n_test_runs(self) -> int:
        """Scored runs (healthy and faulted; reference runs excluded)."""
        n_fault = len([c for c in self.cases() if c.kind != "healthy"])
        return self.healthy_runs + self.runs * n_fault

    def plant(self) -> PlantParams:
        """The campaign's plant: the scenario's, with ``force_noise`` on every axis."""
        plant = self.scenario.plant
        if self.force_noise > 0:
            for axis in plant.axis_names:
                plant = plant.with_axis(axis, force_noise=float(self.force_noise))
        return plant


def default_campaign() -> CampaignSpec:
    """The built-in campaign: 37 scenarios on the paper's XY-table and circle.

    932 scored runs of 120 s (500 healthy, 12 per fault scenario: steps and ramps of
    +10, +20, +50 % on coulomb, viscous and the periodic amplitude of x and y) in two
    batches with 20 reference runs each; about two minutes on 2 cores.
    """
    return CampaignSpec()


def quick_campaign() -> CampaignSpec:
    """A small campaign for tests and a first look (about 40 s on 2 cores).

    One run per fault scenario (steps +30 %, ramps +50 % per 60 s, on coulomb,
    viscous and the periodic amplitude of x and y), 8 healthy runs, 60 s runs, two
    batches with 30 reference runs (25 min pooled) each.
    """
    return CampaignSpec(
        scenario=replace(_default_scenario(), duration=60.0),
        runs=1, healthy_runs=8, reference_runs=30, step_sizes=(0.3,), ramp_sizes=(0.5,),
        onset=(25.0, 32.0), monitor_from=10.0, converge_time=30.0, plot_runs=3,
    )


_CAMPAIGN_KEYS = {
    "mode", "runs", "healthy_runs", "reference_runs", "batches", "axes", "parameters", "kinds",
    "step_sizes", "ramp_sizes", "ramp_duration", "onset", "monitor_from", "converge_time",
    "force_noise", "plot_runs",
}


def campaign_from_mapping(data: Mapping[str, object], *, where: str = "campaign") -> CampaignSpec:
    """A CampaignSpec from a parsed TOML document; errors name `where`, table and key.

    Tables absent from `data` keep the defaults of :func:`default_campaign` (a
    ``[simulation]`` table without ``duration`` keeps 120 s, without ``log_every``
    keeps 10).

    Examples
    --------
    >>> spec = campaign_from_mapping({"campaign": {"runs": 2, "healthy_runs": 4}})
    >>> spec.runs, spec.healthy_runs, spec.monitor.sample_period
    (2, 4, 2.0)
    >>> campaign_from_mapping({"campaign": {"runz": 2}}, where="c.toml")
    Traceback (most recent call last):
    ...
    ValueError: c.toml: [campaign] unknown key(s) ['runz']; known: ['axes', 'batches', \
'converge_time', 'force_noise', 'healthy_runs', 'kinds', 'mode', 'monitor_from', \
'onset', 'parameters', 'plot_runs', 'ramp_duration', 'ramp_sizes', 'reference_runs', 'runs', \
'step_sizes']
    """
    data = dict(data)
    if "fault" in data:
        msg = (f"{where}: [[fault]] tables are not used by a campaign (its faults come from "
               "[campaign] kinds, parameters, axes and sizes)")
        raise ValueError(msg)
    sim = data.get("simulation", {})
    if not isinstance(sim, dict):
        msg = f"{where}: [simulation] must be a table"
        raise ValueError(msg)
    default = _default_scenario()
    sim = {"duration": default.duration, "log_every": default.log_every, "seed": default.seed,
           **sim}
    scenario = scenario_from_mapping({**data, "simulation": sim}, where=where)
    camp = data.get("campaign", {})
    if not isinstance(camp, dict):
        msg = f"{where}: [campaign] must be a table"
        raise ValueError(msg)
    unknown = sorted(set(camp) - _CAMPAIGN_KEYS)
    if unknown:
        msg = f"{where}: [campaign] unknown key(s) {unknown}; known: {sorted(_CAMPAIGN_KEYS)}"
        raise ValueError(msg)
    camp = dict(camp)
    mode = camp.pop("mode", "closed_loop")
    if mode != "closed_loop":
        msg = (f"{where}: [campaign] mode must be 'closed_loop' here, got {mode!r} "
               "(mode = \"recordings\" is read by api.campaign_recordings; see campaign_mode)")
        raise ValueError(msg)
    if scenario.controller.kind not in ("adaptive", "pd"):
        msg = (f"{where}: [controller] kind {scenario.controller.kind!r}: a closed-loop campaign "
               "monitors the adaptive controller's estimates (kind 'adaptive' or 'pd'); for "
               "other controllers use [campaign] mode = \"recordings\"")
        raise ValueError(msg)
    mon = data.get("monitor", {})
    if not isinstance(mon, dict):
        msg = f"{where}: [monitor] must be a table"
        raise ValueError(msg)
    try:
        settings = MonitorSettings.from_dict({**_default_monitor().to_dict(), **mon})
    except (TypeError, ValueError) as exc:
        msg = f"{where}: [monitor] {exc}"
        raise ValueError(msg) from None
    values: dict[str, object] = {}
    for key, value in camp.items():
        if key in ("axes", "parameters", "kinds", "step_sizes", "ramp_sizes", "onset"):
            if not isinstance(value, list):
                msg = f"{where}: [campaign] {key} must be an array, got {value!r}"
                raise ValueError(msg)
            value = tuple(value)
        elif key in ("ramp_duration", "monitor_from", "converge_time", "force_noise"):
            if isinstance(value, bool) or not isinstance(value, int | float):
                msg = f"{where}: [campaign] {key} must be a number, got {value!r}"
                raise ValueError(msg)
            value = float(value)
        values[key] = value
    try:
        return CampaignSpec(scenario=scenario, monitor=settings, **values)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        msg = f"{where}: [campaign] {exc}"
        raise ValueError(msg) from None


def load_campaign(path: str | Path) -> CampaignSpec:
    """A CampaignSpec from a TOML file (errors name the file, table and key)."""
    return campaign_from_mapping(load_toml(path), where=str(path))


CAMPAIGN_MODES: tuple[str, ...] = ("closed_loop", "recordings")


def campaign_mode(data: Mapping[str, object], *, where: str = "campaign") -> str:
    """``[campaign] mode`` of a parsed campaign file: closed_loop (default) or recordings.

    Examples
    --------
    >>> campaign_mode({}), campaign_mode({"campaign": {"mode": "recordings"}})
    ('closed_loop', 'recordings')
    """
    camp = data.get("campaign", {})
    mode = camp.get("mode", "closed_loop") if isinstance(camp, Mapping) else "closed_loop"
    if mode not in CAMPAIGN_MODES:
        msg = f"{where}: [campaign] mode must be one of {list(CAMPAIGN_MODES)}, got {mode!r}"
        raise ValueError(msg)
    return str(mode)


# -- layout -----------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class RunPlan:
    """One scored run: its scenario, onset and batch.

    Attributes
    ----------
    run : int
        Index among the scored runs (the results table's row).
    case : FaultCase
    onset : float
        Fault onset [s]; nan for a healthy run.
    batch : int
    """

    run: int
    case: FaultCase
    onset: float
    batch: int


def _seeds(spec: CampaignSpec) -> tuple[np.random.SeedSequence, ...]:
    """Independent seed sequences: layout, the converging pre-run, then one per batch."""
    return tuple(np.random.SeedSequence(spec.scenario.seed).spawn(2 + spec.batches))


def campaign_layout(spec: CampaignSpec) -> tuple[RunPlan, ...]:
    """Scenario, onset and batch of every scored run, from the campaign seed alone.

    Runs are ordered by scenario (:meth:`CampaignSpec.cases`); onsets are uniform in
    ``spec.onset``; a seeded permutation deals the runs round-robin to the batches.

    Examples
    --------
    >>> plans = campaign_layout(quick_campaign())
    >>> len(plans), plans[0].case.name, sorted({p.batch for p in plans})
    (20, 'healthy', [0, 1])
    """
    rng = np.random.default_rng(_seeds(spec)[0])
    cases: list[FaultCase] = []
    for case in spec.cases():
        cases += [case] * (spec.healthy_runs if case.kind == "healthy" else spec.runs)
    onsets = rng.uniform(spec.onset[0], spec.onset[1], len(cases))
    order = rng.permutation(len(cases))
    batch = np.empty(len(cases), dtype=np.int64)
    batch[order] = np.arange(len(cases)) % spec.batches
    return tuple(
        RunPlan(run=i, case=c, onset=math.nan if c.kind == "healthy" else float(onsets[i]),
                batch=int(batch[i]))
        for i, c in enumerate(cases)
    )


def case_faults(case: FaultCase, onset: float, plant: PlantParams,
                ramp_duration: float) -> tuple[Fault, ...]:
    """The plant faults of one run (module docstring, "Faults").

    Examples
    --------
    >>> from plant.model import xy_table
    >>> case = FaultCase(kind="ramp", axis="y", parameter="periodic", size=0.6)
    >>> [(f.parameter, round(f.rate, 4)) for f in case_faults(case, 50.0, xy_table(), 60.0)]
    [('periodic_sin', 0.006), ('periodic_cos', -0.008)]
    """
    if case.kind == "healthy":
        return ()
    axis = plant.axis(str(case.axis))
    names = ("periodic_sin", "periodic_cos") if case.parameter == "periodic" else (case.parameter,)
    if case.kind == "step":
        return tuple(AbruptFault(axis=case.axis, parameter=n, t_start=onset, factor=1.0 + case.size)
                     for n in names)
    return tuple(
        GradualWear(axis=case.axis, parameter=n, t_start=onset,
                    rate=case.size * getattr(axis, f"{n}_pos") / ramp_duration)
        for n in names
    )


def case_rate(case: FaultCase, plant: PlantParams, ramp_duration: float) -> float:
    """Slope of the faulted channel's true value for a ramp [unit/s]; nan otherwise."""
    if case.kind != "ramp":
        return math.nan
    a = plant.axis(str(case.axis))
    if case.parameter == "periodic":
        value = math.hypot(a.periodic_sin_pos, a.periodic_cos_pos)
    else:
        value = getattr(a, f"{case.parameter}_pos")
    return case.size * value / ramp_duration


# -- simulation -------------------------------------------------------------------------
def converged_theta(spec: CampaignSpec, progress: Progress | None = None) -> FloatArray:
    """theta_0 (n_params,): the estimate of a machine that has long been working.

    The scenario's initial estimate, converged by a pre-run of ``converge_time``
    seconds: CONVERGE_RUNS healthy runs, the first half at CONVERGE_SPEEDUP times the
    adaptation rate, the second at the scenario's; the mean over runs of the last
    quarter. ``converge_time = 0`` returns the scenario's initial estimate.
    """
    sc = replace(spec.scenario, plant=spec.plant())
    structure = sc.structure()
    theta = initial_theta(sc, structure)
    if spec.converge_time <= 0 or sc.controller.kind != "adaptive":
        return theta
    q0, dq0 = sc.start()
    seed = int(_seeds(spec)[1].generate_state(1)[0])
    sim = PlantSim(sc.plant, n_runs=CONVERGE_RUNS, dt=sc.dt, n_substeps=sc.n_substeps,
                   q0=q0, dq0=dq0, seed=seed)
    fast = replace(sc, controller=replace(
        sc.controller, adaptation_rate=sc.controller.adaptation_rate * CONVERGE_SPEEDUP))
    half = 0.5 * spec.converge_time
    n_half = int(round(half / sc.dt))
    theta_runs = np.broadcast_to(theta, (CONVERGE_RUNS, structure.n_params)).copy()
    for stage, scen in enumerate((fast, sc)):
        ctl = build_controller(scen, structure, theta_runs)

        def report(k: int, n: int, stage: int = stage) -> None:
            if progress is not None:
                progress(stage * n_half + k, 2 * n_half)

        res = simulate(sim, ctl, sc.trajectory, half, log_every=sc.log_every, progress=report)
        theta_runs = np.array(res.theta_hat[:, -1])
    tail = res.theta_hat[:, int(0.75 * res.theta_hat.shape[1]):]
    return tail.mean(axis=(0, 1))


def _bin_edges(spec: CampaignSpec) -> tuple[int, int, int]:
    """(first logged sample monitored, samples per bin, bins)."""
    return int(round(spec.monitor_from / spec.log_period)), spec.bin_samples, spec.n_bins


def task_excitation(spec: CampaignSpec) -> FloatArray:
    """Bin-mean excitation (n_bins, n_params) along the desired trajectory."""
    sc = spec.scenario
    structure = sc.structure()
    n_log = int(round(sc.duration / sc.dt)) // sc.log_every
    t = np.arange(n_log) * spec.log_period
    q, dq, ddq = sc.trajectory.sample(t)
    y = structure.regressor(q, dq, dq, ddq)
    exc = excitation_measure(y, spec.log_period, 2.0)
    i0, m, n_bins = _bin_edges(spec)
    return exc[i0:i0 + m * n_bins].reshape(n_bins, m, -1).mean(axis=1)


@dataclass(frozen=True, kw_only=True)
class _BatchTask:
    spec: CampaignSpec
    batch: int
    plans: tuple[RunPlan, ...]
    theta0: FloatArray
    seed: int


@dataclass(frozen=True, eq=False, kw_only=True)
class _BatchOutput:
    batch: int
    runs: tuple[int, ...]
    theta_reference: FloatArray   # (n_reference, n_bins, n_params)
    theta: FloatArray             # (n_runs, n_bins, n_params)
    t: FloatArray                 # (n_bins,)
    warnings: tuple[str, ...]


def _simulate_batch(task: _BatchTask, report: Callable[[int], None] | None) -> _BatchOutput:
    """Simulate one batch (reference runs first) and bin its estimates."""
    spec = task.spec
    sc = replace(spec.scenario, plant=spec.plant())
    structure = sc.structure()
    faults = [()] * spec.reference_runs + [
        case_faults(p.case, p.onset, sc.plant, spec.ramp_duration) for p in task.plans
    ]
    n_runs = len(faults)
    q0, dq0 = sc.start()
    sim = PlantSim(sc.plant, n_runs=n_runs, dt=sc.dt, n_substeps=sc.n_substeps,
                   faults=[list(f) for f in faults], q0=q0, dq0=dq0, seed=task.seed)
    theta0 = np.broadcast_to(task.theta0, (n_runs, structure.n_params)).copy()
    ctl = build_controller(sc, structure, theta0)
    i0, m, n_bins = _bin_edges(spec)
    sums = np.zeros((n_runs, n_bins, structure.n_params))
    t_sum = np.zeros(n_bins)
    n_steps = int(round(sc.duration / sc.dt))
    chunk = max(sc.log_every, int(round(_CHUNK / sc.dt)) // sc.log_every * sc.log_every)
    done = 0
    while done < n_steps:
        steps = min(chunk, n_steps - done)
        start = done

        def prog(k: int, n: int, start: int = start) -> None:
            if report is not None:
                report(start + k)

        res = simulate(sim, ctl, sc.trajectory, steps * sc.dt, log_every=sc.log_every,
                       progress=prog)
        # logged sample i (global) lies in bin (i - i0) // m
        first = start // sc.log_every
        idx = first + np.arange(res.t.size)
        b = (idx - i0) // m
        use = (idx >= i0) & (b < n_bins)
        if use.any():
            sel = np.nonzero(use)[0]
            bins = b[sel]
            cut = np.concatenate(([0], np.nonzero(np.diff(bins))[0] + 1))
            sums[:, bins[cut]] += np.add.reduceat(res.theta_hat[:, sel], cut, axis=1)
            t_sum[bins[cut]] += np.add.reduceat(res.t[sel], cut)
        done += steps
    theta = sums / m
    return _BatchOutput(
        batch=task.batch, runs=tuple(p.run for p in task.plans),
        theta_reference=theta[:spec.reference_runs], theta=theta[spec.reference_runs:],
        t=t_sum / m, warnings=(),
    )


# -- monitoring and scoring -------------------------------------------------------------
def _monitor_settings(spec: CampaignSpec, settings: MonitorSettings | None) -> MonitorSettings:
    """The settings handed to the monitor: bins are pre-averaged (sample_period None)."""
    return replace(spec.monitor if settings is None else settings, sample_period=None)


def batch_baseline(t: FloatArray, theta_reference: FloatArray, labels: Sequence[str],
                   excitation: FloatArray, settings: MonitorSettings) -> Baseline:
    """The batch's baseline: its reference runs' binned estimates, pooled."""
    n = theta_reference.shape[0]
    return fit_baseline([t] * n, list(theta_reference), labels,
                        excitation=[excitation] * n, settings=settings)


def _standardized(alarm: Alarm, baseline: Baseline) -> float:
    """|value_after - value_before| / sigma_lr of the alarm's channel."""
    key = f"{alarm.parameter}_{alarm.axis}"
    std = baseline.channel(key).reference.long_run_std
    return abs(alarm.magnitude) / std if std > 0 else math.inf


def score_run(plan: RunPlan, alarms: Sequence[Alarm], baseline: Baseline, *,
              spec: CampaignSpec, t_first: float, t_last: float, lag: float,
              confidence: float = 0.95) -> dict[str, object]:
    """The results-table row of one run (module docstring, "Scoring").

    An alarm is announced when its bin closes, at the bin's last sample:
    ``detected_at + lag`` with ``detected_at`` the bin's mean time and `lag` half the
    bin's span [s]. `t_first` and `t_last` bound the monitored time [s] (bin edges);
    `confidence` is the level of the step/ramp distinction (chi2_{1, confidence}).
    """
    case = plan.case
    plant = spec.plant()
    onset = plan.onset
    healthy = case.kind == "healthy"

    def announced(a: Alarm) -> float:
        return a.detected_at + lag

    before = [a for a in alarms if healthy or announced(a) < onset]
    after = [] if healthy else [a for a in alarms if announced(a) >= onset]
    row: dict[str, object] = {
        "run": plan.run, "batch": plan.batch, "scenario": case.name, "kind": case.true_kind,
        "axis": case.axis or "", "parameter": case.parameter or "", "size": case.size,
        "rate": case_rate(case, plant, spec.ramp_duration), "onset": onset,
        "detected": bool(after), "detected_at": math.nan, "delay": math.nan,
        "detected_kind": "none", "detected_axis": "", "detected_parameter": "",
        "detected_direction": "", "onset_estimate": math.nan, "onset_error": math.nan,
        "magnitude": math.nan, "relative_change": math.nan, "standardized_change": math.nan,
        "n_alarms": len(alarms), "false_alarms": len(before),
        "pre_onset_alarms": 0 if healthy else len(before), "extra_alarms": 0,
        "other_alarms": 0, "first_axis": "", "first_parameter": "",
        "separability": math.nan, "either": False,
        "exposure": (t_last - t_first) if healthy else max(0.0, min(onset, t_last) - t_first),
    }
    flagged = after if not healthy else before
    if flagged:
        first = min(flagged, key=announced)
        best = max(flagged, key=lambda a: _standardized(a, baseline))
        row.update({
            "detected_kind": str(best.kind), "detected_axis": best.axis,
            "detected_parameter": best.parameter, "detected_direction": best.direction,
            "magnitude": best.magnitude,
            "relative_change": math.nan if best.relative_change is None else best.relative_change,
            "standardized_change": _standardized(best, baseline),
            "first_axis": first.axis, "first_parameter": first.parameter,
            "detected_at": announced(first),
        })
    if after:
        row.update({
            "delay": announced(first) - onset,
            "onset_estimate": best.onset, "onset_error": best.onset - onset,
            "other_alarms": len([a for a in after
                                 if (a.axis, a.parameter) != (case.axis, case.parameter)]),
            "extra_alarms": len(after) - 1,
            "false_alarms": len(before) + len(after) - 1,
        })
        key = f"{case.parameter}_{case.axis}"
        if case.kind == "ramp" and key in baseline.keys:
            own = [a for a in after if (a.axis, a.parameter) == (case.axis, case.parameter)]
            age = max(a.last_detection for a in own or [best]) + lag - onset
            mean = abs(baseline.channel(key).reference.mean)
            rise = abs(case.size) * age / spec.ramp_duration * mean
            row["separability"] = baseline.separability(key, rise, age, sustained=True)
            crit = float(chi2.ppf(confidence, 1))
            row["either"] = bool(row["separability"] < crit)
    det = row["detected_kind"]
    row["kind_correct"] = bool(det == row["kind"]
                               or (row["either"] and det in ("break", "wear", "change")))
    row["determination_correct"] = (
        bool(row["detected_axis"] == case.axis and row["detected_parameter"] == case.parameter)
        if after else None
    )
    return row


@dataclass(frozen=True, eq=False, kw_only=True)
class _MonitorTask:
    spec: CampaignSpec
    settings: dict[str, object] | None   # MonitorSettings.to_dict() (picklable)
    factor: int                          # stored bins per monitored bin
    plans: tuple[RunPlan, ...]
    labels: tuple[str, ...]
    t: FloatArray
    theta_reference: FloatArray
    theta: FloatArray
    excitation: FloatArray


@dataclass(frozen=True, eq=False, kw_only=True)
class _MonitorOutput:
    rows: tuple[dict[str, object], ...]
    alarms: tuple[tuple[dict[str, object], ...], ...]
    baseline: dict[str, object]
    warnings: tuple[str, ...]


def _monitor_batch(task: _MonitorTask, report: Callable[[int], None] | None) -> _MonitorOutput:
    """Fit the batch's baseline, replay the monitor over every scored run, score it."""
    given = None if task.settings is None else MonitorSettings.from_dict(task.settings)
    settings = _monitor_settings(task.spec, given)
    t, exc = _coarsen(task.t, task.factor), _coarsen(task.excitation, task.factor)
    theta_ref = _coarsen(task.theta_reference, task.factor, axis=1)
    theta = _coarsen(task.theta, task.factor, axis=1)
    span = task.factor * task.spec.bin_samples * task.spec.log_period   # bin width [s]
    lag = 0.5 * (span - task.spec.log_period)
    t_first = float(t[0] - lag)
    t_last = float(t[-1] + lag + task.spec.log_period)
    confidence = (task.spec.monitor if given is None else given).confidence
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        base = batch_baseline(t, theta_ref, task.labels, exc, settings)
        rows, alarms = [], []
        for i, plan in enumerate(task.plans):
            res = replay_monitor(t, theta[i], task.labels, excitation=exc,
                                 settings=settings, baseline=base)
            rows.append(score_run(plan, res.alarms, base, spec=task.spec, t_first=t_first,
                                  t_last=t_last, lag=lag, confidence=confidence))
            alarms.append(tuple(a.to_dict() for a in res.alarms))
            if report is not None:
                report(i + 1)
    messages = tuple(dict.fromkeys(str(w.message) for w in caught))
    summary = _baseline_summary(base, task.spec, task.theta_reference.shape[0])
    return _MonitorOutput(rows=tuple(rows), alarms=tuple(alarms), baseline=summary,
                          warnings=messages)


def _coarsen(x: FloatArray, factor: int, axis: int = 0) -> FloatArray:
    """Means of `factor` consecutive bins along `axis` (a trailing remainder dropped)."""
    if factor == 1:
        return np.asarray(x)
    x = np.asarray(x)
    n = x.shape[axis] // factor
    x = np.take(x, np.arange(n * factor), axis=axis)
    shape = x.shape[:axis] + (n, factor) + x.shape[axis + 1:]
    return x.reshape(shape).mean(axis=axis + 1)


def _baseline_summary(base: Baseline, spec: CampaignSpec, n_runs: int) -> dict[str, object]:
    return {
        "source": "pooled healthy reference runs of the batch",
        "runs": n_runs,
        "minutes": n_runs * spec.monitored_seconds / 60.0,
        "sample_period": base.sample_period,
        "uncalibrated": dict(base.uncalibrated),
        "channels": {
            c.key: {
                "mean": c.reference.mean, "long_run_std": c.reference.long_run_std,
                "ar_order": c.reference.order, "drift": c.design.drift,
                "threshold": c.design.threshold, "min_change_used": c.design.min_change_used,
                "arl0_samples": c.design.arl0, "resolution_limited": c.design.resolution_limited,
                "motion_corrected": c.motion is not None,
            }
            for c in base.channels
        },
    }


# -- result -----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, kw_only=True)
class CampaignEstimates:
    """Binned estimates of every run of a campaign (what the monitor sees).

    Attributes
    ----------
    t : ndarray, shape (n_bins,)
        Bin mean times [s] (the same for every run).
    theta : ndarray, shape (n_runs, n_bins, n_params)
        Scored runs, in results-table order.
    theta_reference : ndarray, shape (n_batches, n_reference, n_bins, n_params)
    excitation : ndarray, shape (n_bins, n_params)
    labels : tuple of str
    theta0 : ndarray, shape (n_params,)
        The converged start of every run.
    """

    t: FloatArray
    theta: FloatArray
    theta_reference: FloatArray
    excitation: FloatArray
    labels: tuple[str, ...]
    theta0: FloatArray

    def __post_init__(self) -> None:
        n_bins, n_params = self.t.size, len(self.labels)
        if self.theta.shape[1:] != (n_bins, n_params):
            msg = f"theta must have shape (n_runs, {n_bins}, {n_params}), got {self.theta.shape}"
            raise ValueError(msg)
        for name in ("t", "theta", "theta_reference", "excitation", "theta0"):
            getattr(self, name).setflags(write=False)


@dataclass(frozen=True, eq=False, kw_only=True)
class CampaignResult:
    """A finished campaign: the results table, the summary and what they came from.

    Attributes
    ----------
    spec : CampaignSpec
    rows : tuple of dict
        One per scored run (columns: see :func:`score_run` and :data:`COLUMN_UNITS`).
    alarms : tuple of tuple of dict
        Every run's alarms (:meth:`monitor.Alarm.to_dict`).
    summary : dict
        JSON-ready figures (:func:`summarize`).
    estimates : CampaignEstimates
    baselines : tuple of dict
        Per batch: the baseline's channels (mean, long-run std, CUSUM design).
    """

    spec: CampaignSpec
    plans: tuple[RunPlan, ...]
    rows: tuple[dict[str, object], ...]
    alarms: tuple[tuple[dict[str, object], ...], ...]
    summary: dict[str, object]
    estimates: CampaignEstimates
    baselines: tuple[dict[str, object], ...]

    def to_frame(self):  # noqa: ANN201 (pandas.DataFrame)
        """The results table, one row per scored run; ``df.attrs["units"]``."""
        import pandas as pd  # pandas only at the edges

        df = pd.DataFrame(list(self.rows), columns=list(COLUMN_UNITS))
        df.attrs["units"] = {k: v for k, v in COLUMN_UNITS.items() if v}
        return df


#: Columns of the results table and their units ("" for labels, counts and flags).
COLUMN_UNITS: dict[str, str] = {
    "run": "", "batch": "", "scenario": "", "kind": "", "axis": "", "parameter": "",
    "size": "1", "rate": "parameter unit/s", "onset": "s", "detected": "", "detected_at": "s",
    "delay": "s", "detected_kind": "", "detected_axis": "", "detected_parameter": "",
    "detected_direction": "", "onset_estimate": "s", "onset_error": "s",
    "magnitude": "parameter unit", "relative_change": "1", "standardized_change": "1",
    "n_alarms": "", "false_alarms": "", "pre_onset_alarms": "", "extra_alarms": "",
    "other_alarms": "", "first_axis": "",
    "first_parameter": "", "separability": "1", "either": "", "kind_correct": "",
    "determination_correct": "", "exposure": "s",
}


def _quantile(x: Sequence[float], q: float) -> float | None:
    arr = np.asarray([v for v in x if v is not None and math.isfinite(v)], dtype=float)
    return float(np.quantile(arr, q)) if arr.size else None


def _poisson_upper(count: int, level: float = 0.95) -> float:
    """Upper confidence bound of a Poisson mean with `count` events observed."""
    return float(0.5 * chi2.ppf(level, 2 * (count + 1)))


def summarize(rows: Sequence[Mapping[str, object]], spec: CampaignSpec, *,
              settings: MonitorSettings | None = None,
              baselines: Sequence[Mapping[str, object]] = (),
              warnings_: Sequence[str] = ()) -> dict[str, object]:
    """The printed figures as a JSON-ready dict.

    Keys: ``campaign``, ``monitor``, ``baseline``, ``detection_rate`` (per scenario:
    rate, n, median delay), ``false_alarms`` (count, exposure_hours, per_hour,
    upper_95_per_hour, stated_per_hour, runs_with_alarm, pre_onset, after_onset: the extra
    alarms of faulted runs), ``delay`` and
    ``onset_error`` (n, median, p90, per kind), ``confusion`` (true -> detected ->
    count), ``classification`` (accuracy, n, either), ``determination`` (rate,
    axis, parameter, n, first_alarm_rate, rule), ``warnings``.
    """
    settings = spec.monitor if settings is None else settings
    healthy = [r for r in rows if r["kind"] == "none"]
    faults = [r for r in rows if r["kind"] != "none"]
    detected = [r for r in faults if r["detected"]]
    scen: dict[str, dict[str, object]] = {}
    for r in rows:
        scen.setdefault(str(r["scenario"]), {"n": 0, "hits": 0, "delays": []})
        s = scen[str(r["scenario"])]
        s["n"] += 1
        hit = r["detected"] if r["kind"] != "none" else r["false_alarms"] > 0
        s["hits"] += int(bool(hit))
        if r["kind"] != "none" and r["detected"]:
            s["delays"].append(float(r["delay"]))
    rates = {
        k: {"rate": v["hits"] / v["n"], "n": v["n"], "median_delay": _quantile(v["delays"], 0.5),
            "kind_correct": sum(bool(r["kind_correct"]) for r in rows
                                if r["scenario"] == k) / v["n"]}
        for k, v in scen.items()
    }
    exposure_h = sum(float(r["exposure"]) for r in healthy) / 3600.0
    count = sum(int(r["false_alarms"]) for r in healthy)
    pre_exposure_h = sum(float(r["exposure"]) for r in faults) / 3600.0
    pre_count = sum(int(r["pre_onset_alarms"]) for r in faults)
    extra_count = sum(int(r["extra_alarms"]) for r in faults)
    false_alarms = {
        "count": count, "exposure_hours": exposure_h, "healthy_runs": len(healthy),
        "per_hour": count / exposure_h if exposure_h > 0 else None,
        "upper_95_per_hour": _poisson_upper(count) / exposure_h if exposure_h > 0 else None,
        "stated_per_hour": 1.0 / settings.false_alarm_hours,
        "runs_with_alarm": sum(1 for r in healthy if r["false_alarms"]),
        "pre_onset": {"count": pre_count, "exposure_hours": pre_exposure_h},
        "after_onset": {"count": extra_count, "fault_runs": len(faults),
                        "runs_with_extra": sum(1 for r in faults if r["extra_alarms"]),
                        "rule": "every alarm after the onset besides the determining one"},
    }

    def stats(values: Sequence[float], absolute: bool = False) -> dict[str, object]:
        v = [abs(x) if absolute else x for x in values if math.isfinite(x)]
        return {"n": len(v), "median": _quantile(v, 0.5), "p90": _quantile(v, 0.9)}

    delay = stats([float(r["delay"]) for r in detected])
    delay["by_kind"] = {k: stats([float(r["delay"]) for r in detected if r["kind"] == k])
                        for k in ("break", "wear")}
    onset_err = stats([float(r["onset_error"]) for r in detected])
    onset_err["abs"] = stats([float(r["onset_error"]) for r in detected], absolute=True)
    onset_err["by_kind"] = {
        k: stats([float(r["onset_error"]) for r in detected if r["kind"] == k], absolute=True)
        for k in ("break", "wear")
    }
    confusion = {t: {p: 0 for p in DETECTED} for t in CLASSES}
    for r in rows:
        confusion[str(r["kind"])][str(r["detected_kind"])] += 1
    either = [r for r in faults if r["either"]]
    correct = sum(bool(r["kind_correct"]) for r in rows)
    det_ok = [r for r in detected if r["determination_correct"]]
    first_ok = [r for r in detected
                if (r["first_axis"], r["first_parameter"]) == (r["axis"], r["parameter"])]
    n_det = len(detected)
    return {
        "campaign": {
            "runs": len(rows), "healthy_runs": len(healthy), "fault_runs": len(faults),
            "scenarios": len(scen), "runs_per_scenario": spec.runs,
            "reference_runs_per_batch": spec.reference_runs, "batches": spec.batches,
            "duration": spec.scenario.duration, "monitor_from": spec.monitor_from,
            "monitored_seconds_per_run": spec.monitored_seconds, "seed": spec.scenario.seed,
            "converge_time": spec.converge_time, "force_noise": spec.force_noise,
        },
        "monitor": settings.to_dict(),
        "baseline": {
            "source": "per batch: its healthy reference runs, pooled",
            "runs_per_batch": spec.reference_runs, "minutes_per_batch": spec.baseline_minutes,
            "batches": [dict(b) for b in baselines],
        },
        "detection_rate": rates,
        "false_alarms": false_alarms,
        "delay": delay,
        "onset_error": onset_err,
        "confusion": confusion,
        "classification": {
            "accuracy": correct / len(rows) if rows else None, "n": len(rows),
            "fault_accuracy": (sum(bool(r["kind_correct"]) for r in faults) / len(faults)
                               if faults else None),
            "either": len(either),
            "either_scenarios": sorted({str(r["scenario"]) for r in either}),
        },
        "determination": {
            "rate": len(det_ok) / n_det if n_det else None, "n": n_det,
            "axis": (sum(r["detected_axis"] == r["axis"] for r in detected) / n_det
                     if n_det else None),
            "parameter": (sum(r["detected_parameter"] == r["parameter"] for r in detected) / n_det
                          if n_det else None),
            "first_alarm_rate": len(first_ok) / n_det if n_det else None,
            "rule": "largest standardized change |value_after - value_before| / sigma_lr",
        },
        "warnings": list(warnings_),
    }


# -- orchestration ----------------------------------------------------------------------
class _Reporter:
    """Progress of the worker processes, gathered through a queue."""

    def __init__(self, q: object, key: int) -> None:
        self.q = q
        self.key = key

    def __call__(self, done: int) -> None:
        self.q.put((self.key, done))  # type: ignore[attr-defined]


class _DirectQueue:
    """Stands in for the progress queue when the batches run in this process."""

    def __init__(self, done: list[int], notify: Callable[[], None]) -> None:
        self.done = done
        self.notify = notify

    def put(self, item: tuple[int, int]) -> None:
        self.done[item[0]] = item[1]
        self.notify()


def _simulate_and_monitor(task: _BatchTask,
                          q: object | None) -> tuple[_BatchOutput, _MonitorOutput]:
    spec = task.spec
    n_steps = int(round(spec.scenario.duration / spec.scenario.dt))
    sim_report = None if q is None else _Reporter(q, task.batch)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = _simulate_batch(task, sim_report)
    labels = spec.scenario.structure().param_labels
    mon_units = max(1, int(_MONITOR_SHARE * n_steps))

    def mon_report(i: int) -> None:
        if sim_report is not None:
            sim_report(n_steps + int(mon_units * i / max(1, len(task.plans))))

    mon = _monitor_batch(_MonitorTask(
        spec=spec, settings=None, factor=1, plans=task.plans, labels=labels, t=out.t,
        theta_reference=out.theta_reference, theta=out.theta, excitation=task_excitation(spec),
    ), mon_report)
    sim_warn = tuple(dict.fromkeys(str(w.message) for w in caught))
    return replace(out, warnings=sim_warn), mon


def run_campaign(spec: CampaignSpec | None = None, *, workers: int | None = None,
                 progress: Progress | None = None) -> CampaignResult:
    """Simulate, monitor and score a campaign.

    Parameters
    ----------
    spec : CampaignSpec, optional
        Default :func:`default_campaign`.
    workers : int, optional
        Processes (default: the usable cores, at most one per batch; 1 runs in this
        process). The result does not depend on it.
    progress : callable, optional
        ``progress(done, total)`` in simulated control periods (monitoring counted as
        a tenth of a batch), from this process.

    Returns
    -------
    CampaignResult

    Examples
    --------
    >>> result = run_campaign(quick_campaign(), workers=2)        # doctest: +SKIP
    >>> result.summary["classification"]["accuracy"]              # doctest: +SKIP
    1.0
    """
    spec = default_campaign() if spec is None else spec
    workers = default_workers() if workers is None else max(1, int(workers))
    workers = min(workers, spec.batches)
    plans = campaign_layout(spec)
    sc = spec.scenario
    n_steps = int(round(sc.duration / sc.dt))
    per_batch = n_steps + max(1, int(_MONITOR_SHARE * n_steps))
    n_conv = 2 * int(round(0.5 * spec.converge_time / sc.dt)) if spec.converge_time > 0 else 0
    total = float(n_conv + spec.batches * per_batch)
    if progress is not None:
        progress(0.0, total)

    def conv_report(k: int, n: int) -> None:
        if progress is not None:
            progress(float(k), total)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        theta0 = converged_theta(spec, conv_report)
    parent_warnings = tuple(dict.fromkeys(f"converging pre-run: {w.message}" for w in caught))
    seeds = _seeds(spec)[2:]
    tasks = [
        _BatchTask(spec=spec, batch=b, plans=tuple(p for p in plans if p.batch == b),
                   theta0=theta0, seed=int(seeds[b].generate_state(1)[0]))
        for b in range(spec.batches)
    ]
    outputs: dict[int, tuple[_BatchOutput, _MonitorOutput]] = {}
    done = [0] * spec.batches
    if workers == 1:
        direct = _DirectQueue(done, lambda: None if progress is None
                              else progress(float(n_conv + sum(done)), total))
        for task in tasks:
            outputs[task.batch] = _simulate_and_monitor(task, direct)
    else:
        import multiprocessing

        with multiprocessing.Manager() as manager, ProcessPoolExecutor(max_workers=workers) as pool:
            q = manager.Queue()
            futures = {pool.submit(_simulate_and_monitor, task, q): task.batch for task in tasks}
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                while True:
                    try:
                        key, value = q.get_nowait()
                    except queue_module.Empty:
                        break
                    done[key] = value
                for f in finished:
                    outputs[futures[f]] = f.result()
                    done[futures[f]] = per_batch
                if progress is not None:
                    progress(float(n_conv + sum(done)), total)
    return _assemble(spec, plans, theta0, outputs, parent_warnings)


def _assemble(spec: CampaignSpec, plans: tuple[RunPlan, ...], theta0: FloatArray,
              outputs: Mapping[int, tuple[_BatchOutput, _MonitorOutput]],
              parent_warnings: tuple[str, ...] = ()) -> CampaignResult:
    labels = spec.scenario.structure().param_labels
    n = len(plans)
    first = outputs[0][0]
    theta = np.empty((n,) + first.theta.shape[1:])
    rows: list[dict[str, object] | None] = [None] * n
    alarms: list[tuple[dict[str, object], ...]] = [()] * n
    messages: list[str] = list(parent_warnings)
    for b in range(spec.batches):
        sim_out, mon_out = outputs[b]
        for j, run in enumerate(sim_out.runs):
            theta[run] = sim_out.theta[j]
            rows[run] = mon_out.rows[j]
            alarms[run] = mon_out.alarms[j]
        messages += list(sim_out.warnings) + list(mon_out.warnings)
    estimates = CampaignEstimates(
        t=np.array(first.t), theta=theta,
        theta_reference=np.stack([outputs[b][0].theta_reference for b in range(spec.batches)]),
        excitation=task_excitation(spec), labels=labels, theta0=np.array(theta0),
    )
    baselines = tuple(outputs[b][1].baseline for b in range(spec.batches))
    final_rows = tuple(r for r in rows if r is not None)
    summary = summarize(final_rows, spec, baselines=baselines,
                        warnings_=tuple(dict.fromkeys(messages)))
    return CampaignResult(spec=spec, plans=plans, rows=final_rows, alarms=tuple(alarms),
                          summary=summary, estimates=estimates, baselines=baselines)


def monitor_campaign(result: CampaignResult, settings: MonitorSettings, *,
                     workers: int | None = None) -> CampaignResult:
    """Monitor and score a simulated campaign again with other monitor settings.

    The simulation is reused (the binned estimates); ``settings.sample_period`` must
    be a whole multiple of the campaign's (bins are merged). For benchmarks: the same
    runs at another false-alarm rate, smallest change or bin width.
    """
    spec = result.spec
    stored = float(spec.monitor.sample_period)
    ratio = None if settings.sample_period is None else settings.sample_period / stored
    if ratio is None or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        msg = (f"settings.sample_period must be a whole multiple of the campaign's bin width "
               f"{stored!r} [s], got {settings.sample_period!r}")
        raise ValueError(msg)
    factor = int(round(ratio))
    est = result.estimates
    tasks = []
    for b in range(spec.batches):
        plans = tuple(p for p in result.plans if p.batch == b)
        idx = [p.run for p in plans]
        tasks.append(_MonitorTask(
            spec=spec, settings=settings.to_dict(), factor=factor, plans=plans, labels=est.labels,
            t=np.array(est.t), theta_reference=np.array(est.theta_reference[b]),
            theta=np.array(est.theta[idx]), excitation=np.array(est.excitation),
        ))
    workers = min(default_workers() if workers is None else max(1, int(workers)), spec.batches)
    if workers == 1:
        outs = [_monitor_batch(t, None) for t in tasks]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            outs = list(pool.map(_monitor_batch, tasks, [None] * len(tasks)))
    rows: list[dict[str, object] | None] = [None] * len(result.plans)
    alarms: list[tuple[dict[str, object], ...]] = [()] * len(result.plans)
    messages: list[str] = []
    for task, out in zip(tasks, outs, strict=True):
        for plan, row, al in zip(task.plans, out.rows, out.alarms, strict=True):
            rows[plan.run] = row
            alarms[plan.run] = al
        messages += list(out.warnings)
    final = tuple(r for r in rows if r is not None)
    baselines = tuple(o.baseline for o in outs)
    summary = summarize(final, spec, settings=settings, baselines=baselines,
                        warnings_=tuple(dict.fromkeys(messages)))
    return replace(result, rows=final, alarms=tuple(alarms), summary=summary, baselines=baselines)


# -- output -----------------------------------------------------------------------------
def write_campaign(result: CampaignResult, out_dir: str | Path, *,
                   plots: bool = True) -> tuple[Path, ...]:
    """Write runs.csv, runs.parquet, summary.json and (if `plots`) the PNGs to `out_dir`.

    Returns the paths written. Files are written to a temporary name and renamed.
    """

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    df = result.to_frame()
    paths: list[Path] = []
    csv = out / "runs.csv"
    tmp = csv.with_name(csv.name + ".tmp")
    df.to_csv(tmp, index=False)
    tmp.replace(csv)
    paths.append(csv)
    pq = out / "runs.parquet"
    tmp = pq.with_name(pq.name + ".tmp")
    df.to_parquet(tmp, index=False)
    tmp.replace(pq)
    paths.append(pq)
    if plots:
        from .campaign_plots import plot_confusion, plot_delays, plot_traces

        paths.append(plot_traces(result, out / "traces.png"))
        paths.append(plot_delays(result, out / "delays.png"))
        paths.append(plot_confusion(result, out / "confusion.png"))
    summary = out / "summary.json"
    tmp = summary.with_name(summary.name + ".tmp")
    doc = {**result.summary, "files": [str(p) for p in [*paths, summary]]}
    tmp.write_text(dumps(doc))
    tmp.replace(summary)
    paths.append(summary)
    return tuple(paths)


__all__ = [
    "CAMPAIGN_MODES",
    "CLASSES",
    "COLUMN_UNITS",
    "FAULT_PARAMETERS",
    "KINDS",
    "CampaignEstimates",
    "CampaignResult",
    "CampaignSpec",
    "FaultCase",
    "RunPlan",
    "batch_baseline",
    "campaign_from_mapping",
    "campaign_layout",
    "campaign_mode",
    "case_faults",
    "case_rate",
    "converged_theta",
    "default_campaign",
    "json_clean",
    "load_campaign",
    "monitor_campaign",
    "quick_campaign",
    "run_campaign",
    "score_run",
    "summarize",
    "task_excitation",
    "write_campaign",
]
