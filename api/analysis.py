"""Batch analysis of recordings: identify every run, monitor the history, report.

``analyze(paths)`` is what ``torquewatch analyze PATH...`` runs:

1. **Find the recordings** (:func:`plant.sources.find_recordings`). A path may be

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
   ``window`` seconds. A run too short for one window contributes its batch estimate
   instead; a run too short for any fit (fewer samples than the filters' edge margins
   and one sample per parameter) is left out of the history with a warning (an error
   if every run is). Runs are identified in parallel: worker processes on the local
   cores by default (``workers``), or tasks on a Dask distributed cluster
   (``scheduler``); the result does not depend on either (each run's arithmetic is the
   same wherever it runs, and results are put in history order). Samples at which an
   axis rests (slower than ``[filters] rest_speed``, by default 3 v_eps: dwells, stops)
   are left out of that axis's fit: friction at rest is set-valued, the force the
   controller holds there is no function of the state, and on point-to-point motion
   it dominated the windowed estimates' scatter.

   Excitation: every estimate's excitation is relative to the motion of the first
   run, its first ``reference_duration`` seconds (default 300 s; a configured
   ``[baseline] duration`` where shorter, as the service measures it): the reference
   m_i = u_i / n is that stretch's unique information per sample of each parameter
   (:mod:`estimator.excitation`), so 1 means "as informative as the reference run".
   It is measured in a short first pass.

   **The window follows from the data** unless ``[identification] window`` is given.
   The baseline stretch (below) is identified once more with candidate windows from
   the shortest admissible one, :data:`SAMPLES_PER_PARAMETER` decimated samples per
   parameter of the busiest axis (0.3 s at 1 kHz for 3 parameters), in steps of
   sqrt(2), up to the longest that could give the monitor's 20 baseline samples with
   :data:`MAX_OVERLAP` estimates per window length (and at most :data:`MAX_WINDOW`).
   Per candidate: the estimates excited in every monitored parameter, their least
   median excitation, and their **resolution** (:func:`_resolution`): the robust
   scatter of the excited estimates over sqrt(their number), in smallest changes of
   the monitor, for the worst monitored parameter: the baseline mean's error, which
   bounds the smallest change the CUSUM can be designed for. Overlapping windows do
   not change it (m times the estimates, a sqrt(m) times larger long-run std), so it
   compares windows of any length fairly. Among the candidates that give 20 excited
   estimates of every monitored parameter in the baseline stretch (overlapping at most
   :data:`MAX_OVERLAP` times) and resolve within :data:`RESOLUTION_SLACK` of the best
   (or better than :data:`RESOLUTION_ENOUGH`), the window is the one needing the least
   overlap, then the shortest: short windows when estimates are steady
   (they locate an onset finely), long ones where the estimates of short windows
   scatter with the motion (point-to-point moves between dwells: a window must span
   moves). When the speed profile of the stretch repeats (:func:`repetition_period`),
   a window of exactly one cycle is a candidate too, with up to :data:`CYCLE_OVERLAP`
   estimates per cycle: each of its windows holds the same motion. The windows overlap
   only where non-overlapping ones give fewer than 20:
   one estimate every window / m seconds, m up to :data:`MAX_OVERLAP` the least that
   gives 20 (``settings.chosen.window.step``). When no candidate gives 20 even so, the
   one giving the most is used and health says how much more recording is needed.

4. **Monitor the history** (:func:`monitor.replay_monitor`, one monitored sample per
   estimate, the estimate's variance as its weight). The baseline is, unless
   ``[baseline]`` says otherwise, the stretch until every monitored parameter has the
   monitor's 20 excited estimates (its minimum for a noise model: a longer baseline
   would hide a fault inside it) and, for a single recording whose motion repeats
   (:func:`motion_cycle`), one whole cycle of it; at most **the first third** of a
   single recording
   (or of a history's runs, whole runs). If the first third holds fewer than 20
   excited estimates of some monitored parameter it grows to at most half of the
   data; beyond that the axis is ``not_enough_baseline`` with the
   seconds of healthy, excited recording still needed (extrapolated at the current
   window's rate of excited estimates: an upper estimate). ``[baseline] duration``
   gives the stretch in seconds; ``fraction`` / ``min_samples`` the former fixed rule
   (at least that fraction and that many estimates). Estimates after the baseline are
   compared only at speeds the baseline saw (the window's RMS speed within the
   baseline's range widened by 10 %): a model that fits only approximately fits
   speed-dependent coefficients. ``stale_after`` (unless configured) is a quarter of
   the baseline stretch, at least twice its longest unexcited stretch and 3 windows.

   Health (INTERFACES.md): ``break`` / ``wear``; ``not_enough_baseline``
   (``baseline_needed``, ``recording_needed`` [s], ``reason``), also when the
   baseline's own step test finds a persistent change inside it (a fault in the
   baseline, :func:`baseline_steadiness`), and when the baseline resolves only changes
   of more than :data:`RESOLUTION_FACTOR` smallest changes of a parameter (half its value,
   at the default 10 %: ``unresolved`` = {parameter: detectable_change, min_change,
   baseline_factor}; no alarm then does not mean healthy), and when a parameter's trend
   has moved from its baseline by more than the smallest change, significantly, with no
   alarm (``drift`` = {parameter: change, min_change, detectable_change},
   :func:`drifted_parameters`); ``not_excited`` (``not_excited`` =
   {parameter: since}) when the latest trusted estimate is older than
   ``stale_after``; ``model_mismatch`` where the model check (:mod:`api.model_check`,
   on the baseline's batch fits) fails, and ``not_modelled`` for serial arms read
   as independent axes (Schunk, KUKA formats): no alarm on those axes. An alarm the
   monitor cleared that then stayed cleared for longer than it had lasted is no fault
   (``transients``, :func:`_withhold_transients`). Every axis
   carries ``t_trusted``, ``stale``, ``stale_after`` and ``model_check``. The
   values chosen from the data, each with its reason, are ``settings.chosen`` of the
   report.

5. **Report** (:class:`AnalysisReport`): per axis the health and the trends, every
   alarm with its determination, per run the batch estimate; with ``out_dir`` the
   folder of files (``report.json``, ``estimates.csv``, ``estimates.parquet``, one
   ``trend_<axis>.png`` per axis). Every file is first written to a temporary folder
   and moved into place only when all of them are complete, so an error leaves
   nothing half-done.

Model defaults and the machine config's tables: :mod:`api.machine_config`. Finding,
reading and ordering recordings: :mod:`plant.sources`. Identifying runs (locally or on
Dask): :mod:`api.runs`. The report and its files: :mod:`api.analysis_report`.
"""

from __future__ import annotations

import contextvars
import math
import os
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from estimator.identify import FilterSettings
from monitor import Channel, MonitorSettings, monitored_channels, replay_monitor
from monitor.channels import channel_values
from monitor.health import FAULT_STATUSES, not_compared_reason
from monitor.reference import MIN_SAMPLES
from plant.sources import (
    RecordingSource,
    count_rows,
    find_recordings,
    history_order,
    probe_source,
)

from ._types import FloatArray
from .analysis_report import AnalysisReport, EstimateTable, write_report
from .cycle import (
    PRECHECK_GAIN,
    aligned_grid,
    reference_cycle,
    reference_offset,
    refine_period,
)
from .machine_config import MachineConfig, ModelPlan, load_machine_config, model_plan
from .model_check import check_runs
from .runs import IdentifyTask, RunEstimates, SkippedRun, run_tasks

#: Gap between consecutive runs on relative time, in identification windows.
RUN_GAP_WINDOWS = 3.0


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
    >>> report = analyze([path], workers=1)
    >>> report.labels, report.config.window, report.estimates.n_rows, report.status
    (('inertia_x', 'coulomb_x', 'viscous_x'), 0.3, 100, {'x': 'healthy'})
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
    probes = [probe_source(s, config.model.axis_units) for s in sources]
    order, ordering = history_order(sources, probes)
    sources = [sources[i] for i in order]
    probes = [probes[i] for i in order]
    plan = model_plan(config, probes[0].axis_names, probes[0].axis_units,
                      where=sources[0].path)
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
             span: float | None, window: float | None,
             window_step: float | None = None) -> IdentifyTask:
        return IdentifyTask(source=source, plan=plan, filters=config.filters, window=window,
                     window_step=window_step,
                     chunk_rows=config.chunk_rows, axis_units=axis_units,
                     reference=None if reference is None else tuple(float(x) for x in reference),
                     span=span)

    # pass 1: excitation reference from the start of the first run (long enough to fit):
    # its configured baseline stretch where shorter and long enough to fit, as the
    # service takes it (an estimate's excitation is then relative to the baseline's)
    reference = None
    ref_run = None
    spans = [config.reference_duration]
    if config.baseline_duration is not None and config.baseline_duration < spans[0]:
        spans.insert(0, float(config.baseline_duration))
    for source in sources:
        for span in spans:
            ref_run = run_tasks([task(source, reference=None, span=span, window=None)],
                                scheduler=scheduler, workers=1, progress=None)[0]
            if isinstance(ref_run, RunEstimates):
                reference = ref_run.reference
                break
        if reference is not None:
            break
    if reference is None:
        msg = (f"no recording is long enough for identification; {sources[0].path}: "
               f"{ref_run.reason}")
        raise ValueError(msg)
    # pass 1b: the window, from the baseline stretch's motion (unless configured)
    choice = _choose_window(config, plan, sources, ref_run, reference, task, scheduler,
                            workers)
    window = choice.window
    # pass 2: every run, windows and batch, against that reference
    rows = None
    local = scheduler is None and (n_runs == 1 or workers == 1)
    if local and progress is not None:
        rows = [count_rows(s) for s in sources]
    results = run_tasks(
        [task(s, reference=reference, span=None, window=window, window_step=choice.step)
         for s in sources],
        scheduler=scheduler, workers=workers, rows=rows,
        progress=None if progress is None else (lambda d: progress(d, float(n_runs))),
    )
    runs = [r for r in results if isinstance(r, RunEstimates)]
    skipped = tuple(r for r in results if isinstance(r, SkippedRun))
    time_base, offsets = _place_runs(runs, window, ordering)
    table = _estimate_table(runs, offsets)
    channels = monitored_channels(table.labels, config.monitor.parameters,
                                  axes=runs[0].axis_names)
    base_choice = _baseline_rows(table, runs, config, channels, choice)
    compared_table = table
    cycle_info = None
    # a single recording at the default baseline: its motion's cycle may be used
    auto = (len(runs) == 1 and config.baseline_duration is None
            and config.baseline_fraction is None and config.baseline_min_samples is None)

    def identify_again(w: float, s: float | None) -> RunEstimates | SkippedRun:
        return run_tasks([task(sources[0], reference=reference, span=None, window=w,
                               window_step=s)], scheduler=scheduler, workers=1,
                         progress=None)[0]

    if auto and config.window is None:
        cycled = _cycle_reference(runs[0], table, choice, config, channels, base_choice,
                                  identify_again)
        if cycled is not None:
            runs, table, compared_table, choice, base_choice, cycle_info = cycled
            time_base, offsets = _place_runs(runs, choice.window, ordering)
    window = choice.window
    judged = _judge(runs, table, compared_table, choice, base_choice, cycle_info, config,
                    channels, offsets, sources[0].kind)
    table, used, stale_after, health, alarms, trends, base_info, result, notes = judged[:9]
    # axes the default baseline cannot decide, with no change found inside it (a fault
    # there is only more inside a longer one): a repeating motion compared phase by
    # phase from a longer baseline (its first cycles, at most half the recording)
    undecided = [a for a, h in health.items() if h.get("status") == "not_enough_baseline"
                 and not h.get("baseline_change")]
    axis_series: dict[str, tuple] = {}
    if cycle_info is not None and result is not None:
        axis_series = {a: (judged.compared, result,
                           tuple(cycle_info.get("parameters") or ()))
                       for a in health}
    if undecided and auto and config.window is None:
        t_base = float(table.t_end[base_choice.n_rows - 1])

        def grows(found: tuple | None) -> bool:
            return found is not None and float(found[1].t_end[found[4].n_rows - 1]) > t_base

        longer = _cycle_reference(runs[0], table, choice, config, channels, base_choice,
                                  identify_again, longer=True)
        if not grows(longer):
            longer = _cycle_reference(runs[0], table, choice, config, channels,
                                      base_choice, identify_again, longer=True,
                                      one_cycle=True)
        if grows(longer):
            l_runs, l_table, l_compared, l_choice, l_base, l_info = longer
            t_longer = float(l_table.t_end[l_base.n_rows - 1])
            l_offsets = _place_runs(l_runs, l_choice.window, ordering)[1]
            l_judged = _judge(l_runs, l_table, l_compared, l_choice, l_base, l_info, config,
                              channels, l_offsets, sources[0].kind)
            health, alarms = _decide_undecided(health, alarms, undecided, l_judged, l_info)
            if l_info.get("one_cycle"):
                alarms = _one_cycle_undated(
                    alarms, [a for a in undecided if health[a].get("decided_by")],
                    t_longer, l_choice.window, float(table.t_start[0]))
            trends = {a: (l_judged.trends.get(a, t) if health[a].get("decided_by") else t)
                      for a, t in trends.items()}
            axis_series.update({a: (l_judged.compared, l_judged.result,
                                    tuple(l_info.get("parameters") or ()))
                                for a in undecided
                                if health[a].get("decided_by") == "longer_baseline"})
            base_info["longer_baseline"] = {
                "axes": sorted(a for a in undecided
                               if health[a].get("decided_by") == "longer_baseline"),
                "n_estimates": l_base.n_rows,
                "t_end": t_longer,
                "reason": l_base.reason}
    # axes whose default baseline holds a step that stayed: the baseline ends before it
    # (an alarm of a parameter that stepped there too: the change began inside the
    # baseline, and the alarm, after it, dates it late)
    first_alarm = {a: x.get("parameter") for a, x in _first_alarms(alarms).items()}
    stepped = {a: h["baseline_change"] for a, h in health.items()
               if h.get("baseline_change")
               and all("at" in v for v in h["baseline_change"].values())
               and (h.get("status") == "not_enough_baseline"
                    or (h.get("status") in FAULT_STATUSES
                        and first_alarm.get(a) in h["baseline_change"]))}
    if stepped and auto and result is not None:
        health, alarms, trends, series = _before_the_step(
            stepped, health, alarms, trends, base_info, table, choice, config, channels,
            lambda d: _analyze_inner(paths, replace(config, baseline_duration=d), scheduler))
        axis_series.update(series)
    if auto and runs[0].t_last - runs[0].t_first < SHORT_BASELINE / BASELINE_SHARE:
        span = float(table.t_end[table.baseline][-1] - table.t_start[0]) if (
            table.baseline.any()) else 0.0
        health, alarms = _withhold_small_alarms(health, alarms, channels, config, span)
    if not _INNER.get():
        health, alarms = _withhold_unresolved_changes(health, alarms)
        health, alarms = _withhold_transients(health, alarms, float(table.t_history[-1]))
    chosen = _settings_chosen(config, choice, base_choice, table, runs)
    if "longer_baseline" in base_info:
        chosen["longer_baseline"] = dict(base_info["longer_baseline"])
    if "before_step" in base_info:
        chosen["before_step"] = dict(base_info["before_step"])
    if cycle_info is not None:
        chosen["cycle"] = {k: v for k, v in cycle_info.items()
                           if k not in ("offsets", "unseen")}
    chosen["monitor"]["stale_after"] = {"value": stale_after, "reason": (
        f"a quarter of the baseline stretch, at least twice its longest unexcited "
        f"stretch and {STALE_WINDOWS} windows: shorter stops (and the end of a file) "
        "keep the last trusted status")}
    report = AnalysisReport(
        runs=tuple(runs), ordering=ordering, time_base=time_base, offsets=offsets,
        estimates=table, health=MappingProxyType(health), alarms=tuple(alarms),
        trends=MappingProxyType(trends), baseline=MappingProxyType(base_info),
        monitor_result=result, config=used, chosen=MappingProxyType(chosen),
        warnings=tuple(f"skipped {r.source.path}: {r.reason}" for r in skipped) + tuple(notes),
        skipped=skipped, axis_series=MappingProxyType(axis_series),
    )
    if out_path is not None:
        files = write_report(report, out_path, plots=plots)
        report = replace(report, files=files, out_dir=out_path)
    return report


class Judgement(NamedTuple):
    """What :func:`_judge` read from one baseline: the table with its baseline marked,
    the settings used, stale_after, health, alarms, trends, the baseline's info, the
    monitor's result, the notes and the compared table (the estimates the monitor saw,
    baseline marked)."""

    table: EstimateTable
    used: MachineConfig
    stale_after: float
    health: dict
    alarms: list
    trends: dict
    base_info: dict
    result: object
    notes: list
    compared: EstimateTable


def _first_alarms(alarms: Sequence[Mapping]) -> dict[str, Mapping]:
    """{axis: its alarm with the earliest onset}."""
    first: dict[str, Mapping] = {}
    for a in sorted(alarms, key=lambda a: float(a.get("onset") or math.inf)):
        first.setdefault(str(a.get("axis")), a)
    return first


def _judge(runs: Sequence[RunEstimates], table: EstimateTable, compared_table: EstimateTable,
           choice: WindowChoice, base_choice: BaselineChoice, cycle_info: Mapping | None,
           config: MachineConfig, channels: Sequence[Channel], offsets: FloatArray,
           source_kind: str) -> Judgement:
    """Monitor the (compared) estimates from the chosen baseline and read the health."""
    baseline_n = base_choice.n_rows
    table = replace(table, baseline=np.arange(table.n_rows) < baseline_n)
    stale_after = stale_after_from(table, channels, baseline_n, choice.window, config)
    used = replace(config, window=choice.window, window_step=choice.step)
    if "stale_after" in {f.name for f in fields(MonitorSettings)} and (
            config.monitor.stale_after is None):
        used = replace(used, monitor=replace(config.monitor, stale_after=stale_after))
    compared_table = replace(compared_table, baseline=table.baseline)
    health, alarms, trends, base_info, result, notes = _monitor(
        compared_table, runs, offsets, used, baseline_n, base_choice,
        unseen=None if cycle_info is None else cycle_info.get("unseen"))
    health = trusted_health(health, result, channels, stale_after, base_choice,
                             compared_table, used, notes)
    if cycle_info is not None:
        base_info["cycle"] = {k: v for k, v in cycle_info.items() if k != "unseen"}
        health = _reference_cycle_health(health, cycle_info, channels)
    health, alarms = _gate_on_model(health, alarms, choice.baseline_fits, source_kind, used)
    return Judgement(table, used, stale_after, health, alarms, trends, base_info, result,
                     notes, compared_table)


def _decide_undecided(health: dict, alarms: list, undecided: Sequence[str],
                      longer: Judgement,
                      info: Mapping) -> tuple[dict, list]:
    """Axes the default baseline left ``not_enough_baseline`` (`undecided`: none with a
    change inside it) take the answer of the longer, phase-by-phase baseline where it
    decides (healthy or an alarm), with its alarms; the others keep theirs. An axis with
    an alarm from the default baseline is not undecided and is never re-judged."""
    l_health, l_alarms = longer.health, longer.alarms
    health = dict(health)
    taken = set()
    for axis in undecided:
        h = l_health.get(axis)
        if h is None or h.get("status") in ("not_enough_baseline", "not_modelled",
                                             "model_mismatch"):
            continue
        h = dict(h)
        h["decided_by"] = "longer_baseline"
        t_ref = info.get("t_reference_end")
        why = (f"decided with a longer baseline (its motion compared phase by phase, "
               f"reference cycle to t = {t_ref:.4g} s), where the default baseline could "
               f"not decide ({health[axis].get('reason')})")
        h["reason"] = why if not h.get("reason") else h["reason"] + "; " + why
        health[axis] = h
        taken.add(axis)
    if taken:
        alarms = [a for a in alarms if a.get("axis") not in taken] + [
            a for a in l_alarms if a.get("axis") in taken]
    return health, alarms


def _before_the_step(stepped: Mapping[str, Mapping], health: dict, alarms: list,
                     trends: dict, base_info: dict, table: EstimateTable,
                     choice: WindowChoice, config: MachineConfig,
                     channels: Sequence[Channel], analyze_again: Callable
                     ) -> tuple[dict, list, dict, dict]:
    """Axes whose default baseline holds a step that stayed (`stepped`: {axis:
    baseline_change}, from :func:`baseline_steadiness`) judged again from the stretch
    before the step: the recording analysed again (`analyze_again(duration)`) as if the
    machine config said ``[baseline] duration`` = the time to a window before the first
    estimate at the new level, with the window chosen for that stretch. Where that
    stretch's own step test finds an earlier step of a parameter that stepped, in the
    same direction, the change began earlier: the stretch before that one is tried, at
    most EARLIER_STEPS times (``steps_found``: the steps passed over); a stretch that
    still holds a step is not taken. The axis takes the answer only where two tests
    agree: the shorter baseline calibrates, and its first alarm on the axis is of a
    parameter that stepped, in the step's direction; else the axis keeps its answer
    (``not_enough_baseline``, or the alarm that dated the step after the baseline) and
    the entry says why. A shorter baseline than SHORT_BASELINE needs
    BASELINE_STEP_FACTOR smallest changes for an alarm (:func:`_withhold_small_alarms`).
    ``base_info["before_step"]`` records what was tried per axis; the last item is
    {axis: (table, monitor result, ())} of the axes taken (AnalysisReport.axis_series)."""
    health, alarms, trends = dict(health), list(alarms), dict(trends)
    tried, series = {}, {}
    t_first = float(table.t_start[0])
    for axis, hits in stepped.items():
        t_step = min(float(v["at"]) for v in hits.values())
        entry = {"t_step": t_step, "taken": False}
        tried[axis] = entry
        reason = None
        for attempt in range(1 + EARLIER_STEPS):
            n_rows = int(np.count_nonzero(table.t_history <= t_step - choice.window))
            duration = float(table.t_end[n_rows - 1] - t_first) if n_rows else 0.0
            entry.update(t_step=t_step, duration=duration)
            if duration < 2.0 * choice.window:
                reason = f"no healthy stretch before the step at t = {t_step:.4g} s"
                break
            try:
                again = analyze_again(duration)
            except ValueError as exc:  # too short to identify the baseline stretch, ...
                reason = f"the stretch before the step could not be analysed: {exc}"
                break
            s_health, s_alarms = dict(again.health), list(again.alarms)
            entry["window"] = again.config.window
            entry["n_estimates"] = int(np.count_nonzero(again.estimates.baseline))
            if duration < SHORT_BASELINE:
                s_health, s_alarms = _withhold_small_alarms(s_health, s_alarms, channels,
                                                            config, duration)
            h = s_health.get(axis) or {}
            inner = h.get("baseline_change") or {}
            if not inner:
                break
            # the stretch before the step holds a step too, of the parameter that stepped:
            # the change began earlier; judged again from the stretch before that one
            earlier = [float(v["at"]) for k, v in inner.items() if "at" in v and k in hits
                       and float(v["change"]) * float(hits[k]["change"]) > 0]
            reason = ("the baseline before the step is not steady either ("
                      + ", ".join(f"{k} at about t = {v['at']:.4g} s" for k, v
                                  in inner.items()) + ")")
            if not earlier or min(earlier) >= t_step or attempt == EARLIER_STEPS:
                break
            entry.setdefault("steps_found", []).append(t_step)
            t_step, reason = min(earlier), None
        if reason is not None:
            entry["reason"] = reason
            alarms = _undated_in_baseline(alarms, axis, hits, t_first)
            continue
        first = _first_alarms(s_alarms).get(axis)
        agree = first is not None and first.get("parameter") in hits and (
            float(first.get("magnitude") or 0.0) * float(
                hits[first["parameter"]]["change"]) > 0)
        if h.get("status") not in FAULT_STATUSES or not agree:
            entry["reason"] = ("the baseline before the step " + (
                f"gives {h.get('status')}" if first is None else
                f"alarms on {first.get('parameter')} {first.get('direction')}")
                + ", not the step found inside the default baseline")
            alarms = _undated_in_baseline(alarms, axis, hits, t_first)
            continue
        h = dict(h)
        h["decided_by"] = "before_step"
        h["baseline_change"] = dict(hits)
        steps = ", ".join(f"{k} by {v['change']:+.3g} at about t = {v['at']:.4g} s"
                          for k, v in hits.items())
        if entry.get("steps_found"):
            steps += (f"; the stretch before it held an earlier step, at about "
                      f"t = {t_step:.4g} s")
        why = (f"decided with the baseline before the step found inside the default one "
               f"({steps}; [baseline] duration = {duration:.4g} s, window "
               f"{again.config.window:.3g} s)")
        h["reason"] = why if not h.get("reason") else h["reason"] + "; " + why
        health[axis] = h
        alarms = [a for a in alarms if a.get("axis") != axis] + [
            a for a in s_alarms if a.get("axis") == axis]
        alarms = _wear_from_baseline_end(alarms, axis, float(again.baseline["t_end"]),
                                         float(again.config.window), t_first, t_step)
        trends[axis] = dict(again.trends).get(axis, trends.get(axis))
        series[axis] = (again.estimates, again.monitor_result, ())
        entry["taken"] = True
    base_info["before_step"] = tried
    return health, alarms, trends, series


def _wear_from_baseline_end(alarms: list, axis: str, t_base: float, window: float,
                            t_first: float, t_step: float) -> list:
    """The wear alarms of `axis` judged from the stretch before a step whose ramp
    starts where that baseline ends (its last estimate at `t_base` [s], within one
    `window`): the default baseline's step test saw the change at about `t_step`, and
    a slow rise that began earlier does not trip the shorter baseline's own test. Such
    an alarm says its onset is not dated (as :func:`_undated_in_baseline`): a 180-s
    multi-sine's periodic wear from 29.9 s, judged from the 55 s before the step found
    at 57.3 s, was dated 54.4 s."""
    why = (f"the wear's ramp starts where the baseline before the step (found at about "
           f"t = {t_step:.4g} s) ends: a slow rise that began inside it does not trip its "
           f"step test")
    return _undate_where(alarms, t_first, lambda a: why if (
        a.get("axis") == axis and str(a.get("kind")) == "wear"
        and float(a["onset"]) <= t_base + window) else None)


def _undate_where(alarms: list, t_first: float,
                  why: Callable[[Mapping], str | None]) -> list:
    """The alarms, each one for which `why` gives a reason replaced by a copy that says
    its onset is not dated: ``onset_dated`` False, the ``onset_interval`` from `t_first`
    [s] (the recording's first window) to its onset, and ``onset_note`` (the reason,
    then the bound)."""
    out = []
    for a in alarms:
        reason = why(a)
        if reason is None:
            out.append(a)
            continue
        onset = float(a["onset"])
        out.append({**a, "onset_dated": False,
                    "onset_interval": [min(t_first, onset), onset],
                    "onset_note": f"{reason}; its onset is not dated (before t = {onset:.4g} s)"})
    return out


def _one_cycle_undated(alarms: list, axes: Sequence[str], t_base: float, window: float,
                       t_first: float) -> list:
    """The alarms of `axes` (decided from one cycle, api.cycle) whose onset interval
    reaches back to that baseline's end (its last estimate at `t_base` [s], within one
    `window`): after the reference cycle the baseline holds only the phases it compared,
    so its offset test does not exclude a slow change that began inside the reference.
    Such an alarm says its onset is not dated (as :func:`_undated_in_baseline`): a
    120-s mix's viscous wear from 25.9 s was answered ``change`` with the interval
    [50.5, 81.0] s."""
    def why(a: Mapping) -> str | None:
        interval = a.get("onset_interval") or (a.get("onset"), a.get("onset"))
        if a.get("axis") not in axes or float(interval[0]) > t_base + window:
            return None
        return ("the change may have begun inside the baseline of one cycle, which "
                "compares only some phases after its reference cycle")

    return _undate_where(alarms, t_first, why)


def _undated_in_baseline(alarms: list, axis: str, hits: Mapping[str, Mapping],
                         t_first: float) -> list:
    """The alarms of `axis` on a parameter that stepped inside the default baseline
    (`hits`, :func:`baseline_steadiness`), in the step's direction, where the stretch
    before the step could not judge them: the change began inside the baseline, and
    the alarm, the first estimate after it that differs, dates it late. Such an alarm
    says its onset is not dated (``onset_dated`` False, ``onset_interval`` from the
    recording's first window, `t_first` [s], to the alarm's onset, ``onset_note``);
    axis, parameter, kind and magnitude stay as the monitor found them."""
    def why(a: Mapping) -> str | None:
        hit = hits.get(str(a.get("parameter"))) if a.get("axis") == axis else None
        if hit is None or float(a.get("magnitude") or 0.0) * float(hit["change"]) <= 0:
            return None
        return (f"the change began inside the baseline stretch (its trend test: "
                f"{a.get('parameter')} by {float(hit['change']):+.3g} at about "
                f"t = {float(hit['at']):.4g} s) and the stretch before it could not judge "
                f"it: this alarm, after the baseline, dates it late")

    return _undate_where(alarms, t_first, why)


#: A single recording shorter than 60 s has a default baseline shorter than this [s]
#: (the healthy stretch a 60-s recording gives, issue 7): it has seen little of its
#: motion's slow variation (a 20-s speed swing, a 40-s mix of segments).
SHORT_BASELINE = 20.0
#: The stretch before a step found inside the default baseline is tried again at most
#: this many times before an earlier step that its own step test finds
#: (:func:`_before_the_step`).
EARLIER_STEPS = 2


def _withhold_small_alarms(health: dict, alarms: list, channels: Sequence[Channel],
                           config: MachineConfig, span: float) -> tuple[dict, list]:
    """On a recording shorter than SHORT_BASELINE / BASELINE_SHARE (60 s), whose baseline
    (`span` [s]) is shorter than SHORT_BASELINE, an alarm needs a change of
    BASELINE_STEP_FACTOR smallest changes: motion the short baseline never
    held moves an estimate by about one. On two healthy 30-s mixes (7.4-s baselines)
    y's Coulomb estimate fell by 1.05 and 1.2 smallest changes as the circle's speed
    fell, and raised a wear and a change; the baseline's own step test uses the same
    factor for the same reason. A smaller alarm is withheld and its axis is
    ``not_enough_baseline`` with ``withheld`` = {parameter: change, min_change,
    needed}, unless another of its alarms stands."""
    if span >= SHORT_BASELINE or not alarms:
        return health, alarms
    by_key = {ch.key: ch for ch in channels}
    keep, small = [], {}
    for a in alarms:
        ch = by_key.get(f"{a.get('parameter')}_{a.get('axis')}")
        mag, base = a.get("magnitude"), a.get("baseline")
        if ch is None or mag is None or base is None:
            keep.append(a)
            continue
        least = float(config.monitor.min_change_for(ch, float(base)))
        if abs(float(mag)) < BASELINE_STEP_FACTOR * least:
            small.setdefault(ch.axis, {})[ch.parameter] = {
                "change": float(mag), "min_change": least,
                "needed": BASELINE_STEP_FACTOR * least}
        else:
            keep.append(a)
    if not small:
        return health, alarms
    health = dict(health)
    standing = {a.get("axis") for a in keep}
    for axis, found in small.items():
        h = dict(health[axis])
        h["withheld"] = found
        if axis not in standing and h.get("status") in FAULT_STATUSES:
            h["status"] = "not_enough_baseline"
            h["baseline_needed"] = SHORT_BASELINE - span
            h["recording_needed"] = SHORT_BASELINE / BASELINE_SHARE
            h["reason"] = (
                f"the baseline ({span:.3g} s) has seen little of the motion: "
                + ", ".join(f"{k} changed by {v['change']:+.3g}, "
                            f"{abs(v['change']) / v['min_change']:.1f} smallest changes, "
                            f"below the {BASELINE_STEP_FACTOR:g} an alarm needs on a "
                            "baseline this short" for k, v in found.items())
                + f": a fault or motion the baseline never held, not told apart; about "
                f"{SHORT_BASELINE - span:.0f} s more of healthy recording are needed (a "
                f"recording of about {SHORT_BASELINE / BASELINE_SHARE:.0f} s at the defaults)")
        health[axis] = h
    return health, keep


#: Set while analyze judges a stretch for another analyze (:func:`_before_the_step`): the
#: inner report keeps every alarm, the outer one decides what to withhold.
_INNER: contextvars.ContextVar[bool] = contextvars.ContextVar("analyze_inner", default=False)


def _analyze_inner(paths: Sequence, config: MachineConfig, scheduler: object) -> AnalysisReport:
    """analyze of `paths` with `config`, as a step inside another analyze (one worker)."""
    token = _INNER.set(True)
    try:
        return analyze(paths, machine_config=config, scheduler=scheduler, workers=1)
    finally:
        _INNER.reset(token)


def _drop_alarm_ids(h: dict, ids: set) -> None:
    """Remove the alarms `ids` from an axis's health dict `h` (a copy the caller owns):
    from its ``open_alarms`` and from its parameters' ``alarm_id``."""
    h["open_alarms"] = [i for i in h.get("open_alarms", []) if i not in ids]
    h["parameters"] = {p: ({**ph, "alarm_id": None} if ph.get("alarm_id") in ids else ph)
                       for p, ph in (h.get("parameters") or {}).items()}


def _withhold_unresolved_changes(health: dict, alarms: list) -> tuple[dict, list]:
    """A ``change`` alarm (break and wear not told apart) on a channel whose baseline
    cannot resolve its smallest change (``resolution_limited``: the CUSUM is designed
    for the larger ``min_change_used``) and whose magnitude interval reaches below
    that resolvable change is withheld: it says neither what happened nor that more
    than the baseline's scatter moved. On a healthy 60-s mix, y's viscous estimate rose
    by +2.7 N s/m (interval 2.1-3.3) in the multi-sine stretch, whose motion the 18-s
    baseline held little of, against 2.56 resolvable; the axis's health already said
    "a fault or the baseline's scatter, not told apart". The axis keeps or gets
    ``not_enough_baseline`` with ``withheld`` = {parameter: change, interval,
    detectable_change}, unless another of its alarms stands. A break or wear, whose
    kind the data did tell, stands. Applied to the final report only: a stretch judged
    for another analyze (:func:`_before_the_step`) keeps its alarms for that judgement."""
    keep, unresolved = [], {}
    for a in alarms:
        st = a.get("settings") or {}
        interval, used = a.get("magnitude_interval"), st.get("min_change_used")
        if (str(a.get("kind")) != "change" or not st.get("resolution_limited")
                or interval is None or None in interval or used is None):
            keep.append(a)
            continue
        lo, hi = (float(x) for x in interval)
        nearest = 0.0 if lo * hi <= 0.0 else min(abs(lo), abs(hi))
        if nearest >= float(used):
            keep.append(a)
            continue
        unresolved.setdefault(str(a.get("axis")), {})[str(a.get("parameter"))] = {
            "change": float(a["magnitude"]), "interval": [lo, hi],
            "detectable_change": float(used), "alarm_id": a.get("id")}
    if not unresolved:
        return health, alarms
    health = dict(health)
    standing = {a.get("axis") for a in keep}
    for axis, found in unresolved.items():
        if axis not in health:
            continue
        h = dict(health[axis])
        h["withheld"] = {**dict(h.get("withheld") or {}), **found}
        _drop_alarm_ids(h, {v["alarm_id"] for v in found.values()})
        if axis not in standing and (h.get("status") in FAULT_STATUSES
                                     or h.get("status") == "not_enough_baseline"):
            seen = [f"{k} changed by {v['change']:+.3g} ({v['interval'][0]:+.3g} to "
                    f"{v['interval'][1]:+.3g}), break or wear not told apart, within the "
                    f"{v['detectable_change']:.3g} the baseline resolves" for k, v in found.items()]
            h["status"] = "not_enough_baseline"
            h["reason"] = ("; ".join(seen) + ": a fault or the baseline's scatter, not told "
                           "apart; no alarm does not mean healthy (a longer or steadier "
                           "baseline resolves more)")
        health[axis] = h
    return health, keep


def _withhold_transients(health: dict, alarms: list, t_last: float) -> tuple[dict, list]:
    """An alarm the monitor cleared (its return test found the parameter back at the
    baseline level) that then stayed cleared for longer than it had lasted, from its
    onset, is no fault: a break or a wear leaves the parameter at its new level, and a
    change that came and went is the estimator meeting motion the baseline did not
    hold (a mix switching from one motion to the next). It stayed cleared until the
    next alarm of the same parameter, or until the last estimate (`t_last`, history
    time [s]). On a healthy 30-s mix y's Coulomb estimate fell by 1.3 N at a switch of
    motion (8.0 s), was cleared 1.5 s later and stayed at its baseline for the 20 s
    left. Such an alarm moves to its axis's ``transients`` (kind, onset, cleared_at in
    the run's own time, magnitude, lasted and stayed_cleared [s]); the axis keeps its
    status, which had already returned from it. Applied to the final report only."""
    t_onset = {id(a): float(a.get("onset_history") or a.get("onset") or math.nan)
               for a in alarms}
    keep, transient = [], {}
    for a in alarms:
        cleared = a.get("cleared_at_history")
        if str(a.get("status")) != "cleared" or cleared is None:
            keep.append(a)
            continue
        onset, cleared = t_onset[id(a)], float(cleared)
        later = [t_onset[id(b)] for b in alarms if b is not a
                 and (b.get("axis"), b.get("parameter")) == (a.get("axis"), a.get("parameter"))
                 and t_onset[id(b)] > cleared]
        lasted = cleared - onset
        stayed = min([t_last, *later]) - cleared
        if not math.isfinite(lasted) or stayed <= max(lasted, 0.0):
            keep.append(a)
            continue
        transient.setdefault(str(a.get("axis")), []).append({
            "parameter": a.get("parameter"), "kind": str(a.get("kind")),
            "onset": a.get("onset"), "cleared_at": a.get("cleared_at"),
            "magnitude": a.get("magnitude"), "lasted": lasted, "stayed_cleared": stayed,
            "alarm_id": a.get("id")})
    if not transient:
        return health, alarms
    health = dict(health)
    for axis, found in transient.items():
        if axis not in health:
            continue
        h = dict(health[axis])
        h["transients"] = [*list(h.get("transients") or []), *found]
        _drop_alarm_ids(h, {v["alarm_id"] for v in found})
        health[axis] = h
    return health, keep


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
        "run", "kind", "t_start", "t_end", "theta", "std", "exc", "rel", "speed")}
    for k, r in enumerate(runs):
        if r.n_windows:
            m = r.n_windows
            parts["t_start"].append(r.window_t_start)
            parts["t_end"].append(r.window_t_end)
            parts["theta"].append(r.window_theta)
            parts["std"].append(r.window_std)
            parts["exc"].append(r.window_excitation)
            parts["rel"].append(r.window_relative_error)
            parts["speed"].append(r.window_speed if r.window_speed is not None
                                  else np.full(m, np.nan))
            parts["kind"] += ["window"] * m
        else:
            m = 1
            parts["t_start"].append(np.array([r.t_start]))
            parts["t_end"].append(np.array([r.t_end]))
            parts["theta"].append(r.theta[None])
            parts["std"].append(r.std[None])
            parts["exc"].append(r.excitation[None])
            parts["rel"].append(np.array([r.relative_error]))
            parts["speed"].append(np.array([np.nan if r.speed is None else r.speed]))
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
        speed=np.concatenate(parts["speed"]),
        speed_spread=np.concatenate([speed_spread(r) for r in runs]),
    )


def speed_spread(run: RunEstimates) -> FloatArray:
    """How much the speed varies within each of a run's estimates, shape (n_windows,)
    (one NaN for a run without windows): the coefficient of variation (std over mean)
    of the run's speed profile bins (``speed_profile``, 0.1-s RMS speeds) the window
    covers [1]; NaN without a profile or where the window covers no motion.

    It tells motions apart that the RMS speed does not: on the test set's 40-s mix a
    window of the circle gives 0.01-0.05, of the multi-sine 0.35-0.45, of the
    point-to-point moves with dwell 0.6-2.3, at overlapping RMS speeds
    (:func:`outside_operating_range`)."""
    n = run.n_windows
    prof, bin_s = run.speed_profile, run.profile_period
    if n == 0:
        return np.full(1, np.nan)
    if prof is None or not bin_s or prof.size == 0:
        return np.full(n, np.nan)
    return profile_spread(prof, run.window_t_start - run.t_first,
                          run.window_t_end - run.t_first, bin_s)


def profile_spread(prof: FloatArray, t_start: FloatArray, t_end: FloatArray,
                   bin_s: float) -> FloatArray:
    """The coefficient of variation of the speed-profile bins (`prof`, RMS speeds of
    bins `bin_s` [s] long, the first starting at time 0) that each window [t_start,
    t_end] [s] covers, shape (n_windows,); NaN where they hold no motion. Shared by
    :func:`speed_spread` and the service's stream (api.stream)."""
    lo = np.clip(np.floor(t_start / bin_s + 1e-9).astype(np.int64), 0, prof.size - 1)
    hi = np.clip(np.ceil(t_end / bin_s - 1e-9).astype(np.int64), lo + 1, prof.size)
    c1 = np.concatenate(([0.0], np.cumsum(prof)))
    c2 = np.concatenate(([0.0], np.cumsum(prof * prof)))
    m = (hi - lo).astype(float)
    mean = (c1[hi] - c1[lo]) / m
    var = np.maximum((c2[hi] - c2[lo]) / m - mean * mean, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mean > 0.0, np.sqrt(var) / mean, np.nan)


# -- settings that follow from the data ---------------------------------------------------
#: Least decimated samples per parameter acting on an axis, in one window: the window's
#: fit then has at least 9 residual degrees of freedom per parameter, enough for its
#: residual variance and lag-1 autocorrelation (the covariance's inflation).
SAMPLES_PER_PARAMETER = 10
#: Candidate windows grow by this factor from the shortest admissible one.
WINDOW_STEP = math.sqrt(2.0)
#: Longest candidate window [s]: a break's onset is located only to within about one
#: window, and this was the fixed default before windows followed the data.
MAX_WINDOW = 5.0
#: Without a configured baseline, at most this fraction of a single recording (or of
#: a history's runs) is the baseline, so that two thirds remain to be tested.
BASELINE_SHARE = 1.0 / 3.0
#: When the first third holds too few excited estimates, the baseline may grow up to
#: this share of the data (half is then left to test), no further.
BASELINE_MAX_SHARE = 0.5
#: The monitor's least number of baseline samples for a noise model (it refuses fewer).
BASELINE_SAMPLES = MIN_SAMPLES
#: At most this many estimates per window length (overlapping windows, one every
#: window / MAX_OVERLAP seconds): motion whose information comes in bursts (moves
#: between dwells) needs windows over several moves, and the monitor needs its 20
#: baseline estimates without a baseline twice as long. Consecutive estimates then
#: share half their samples; the monitor's prewhitening (an AR model of the baseline's
#: estimates) takes that correlation out, less surely the more they share: 4 gave the
#: same results on the recordings set's tuning part but short recordings decided from
#: 5-s baselines, one point-to-point break unseen (bench_analyze --shortest).
MAX_OVERLAP = 2


@dataclass(frozen=True, slots=True, kw_only=True)
class WindowChoice:
    """The identification window and why (see :func:`analyze`, step 3).

    ``candidates`` lists, per tried window [s], the monitored estimates it gives in the
    baseline stretch (all / excited in every monitored parameter) and the least median
    excitation over the monitored parameters; ``enough`` is False when no window gives
    the monitor's minimum of excited baseline estimates, ``needed`` then says how many
    more seconds of baseline (and of recording) would.
    """

    window: float
    reason: str
    step: float | None = None
    candidates: tuple[Mapping[str, float], ...] = ()
    span: float | None = None
    enough: bool = True
    needed: Mapping[str, float] | None = None
    baseline_fits: tuple[RunEstimates, ...] = ()


@dataclass(frozen=True, slots=True, kw_only=True)
class BaselineChoice:
    """The baseline stretch of the estimate table and why."""

    n_rows: int
    reason: str
    enough: bool = True
    n_valid: Mapping[str, int] | None = None
    needed: Mapping[str, float] | None = None


def _valid_rows(excitation: FloatArray, std: FloatArray, channels: Sequence[Channel],
                threshold: float) -> FloatArray:
    """(n_rows, n_channels) bool: every source of the channel excited with finite std."""
    out = np.ones((excitation.shape[0], len(channels)), dtype=bool)
    for c, ch in enumerate(channels):
        for i in ch.sources:
            out[:, c] &= (excitation[:, i] >= threshold) & np.isfinite(std[:, i])
    return out


def _channel_excitation(excitation: FloatArray, channels: Sequence[Channel]) -> FloatArray:
    """(n_rows, n_channels): the least excitation of each channel's sources."""
    return np.stack([excitation[:, list(ch.sources)].min(axis=1) for ch in channels], axis=1)


def _shortest_window(plan: ModelPlan, filters: FilterSettings, dt: float) -> float:
    """SAMPLES_PER_PARAMETER decimated samples per parameter of the busiest axis [s]."""
    spec = plan.spec()
    per_axis = max(len(c) for c in spec.axis_columns)
    return SAMPLES_PER_PARAMETER * per_axis * filters.output_period(dt)


def _choose_window(config: MachineConfig, plan: ModelPlan, sources: Sequence[RecordingSource],
                   ref_run: RunEstimates, reference: FloatArray, task: Callable,
                   scheduler: object, workers: int | None) -> WindowChoice:
    """The window (module doc, step 3): configured, or the longest candidate not longer
    than the motion needs that still gives the monitor's minimum of excited estimates in
    the baseline stretch."""
    n_runs = len(sources)
    read = ref_run.t_last - ref_run.t_first
    whole = read < config.reference_duration - 2.0 * ref_run.dt
    if config.baseline_duration is not None:
        span = float(config.baseline_duration)
        where = f"the configured baseline ([baseline] duration = {span:g} s)"
    elif n_runs == 1:
        span = BASELINE_SHARE * read
        where = (f"the first third of the recording ({span:.3g} s of {read:.3g} s)" if whole
                 else f"the first third of its first {read:.3g} s ({span:.3g} s)")
    else:
        span = None  # whole runs: the first third of them
        where = None
    n_probe = 1 if n_runs == 1 else max(1, math.ceil(BASELINE_SHARE * n_runs))
    w_min = _shortest_window(plan, config.filters, ref_run.dt)
    top = MAX_WINDOW if span is None else min(MAX_WINDOW,
                                              MAX_OVERLAP * span / BASELINE_SAMPLES)
    grid = [w_min]
    while grid[-1] * WINDOW_STEP <= top * (1.0 + 1e-9):
        grid.append(grid[-1] * WINDOW_STEP)
    grid = [round(w, 6) for w in grid] if config.window is None else []
    # a repeating motion (a cycle of moves) also gets a window of one whole cycle: each
    # such window holds the same motion, so its estimates do not scatter with which
    # moves a window holds (feasible: CYCLE_OVERLAP estimates per cycle give the
    # monitor's 20 in the baseline stretch)
    cycle = None
    if grid and ref_run.speed_profile is not None and ref_run.profile_period:
        prof = np.asarray(ref_run.speed_profile)
        if span is not None:
            prof = prof[:max(1, int(span / ref_run.profile_period))]
        cycle = repetition_period(prof, float(ref_run.profile_period))
        feasible = cycle is not None and cycle > grid[-1] * 1.05 and (
            span is None or cycle <= CYCLE_OVERLAP * span / BASELINE_SAMPLES)
        cycle = round(cycle, 6) if feasible else None
        if cycle is not None:
            grid.append(cycle)
    probes = run_tasks(
        [replace(task(s, reference=reference, span=span if n_runs == 1 else None,
                      window=None), probe_windows=tuple(grid)) for s in sources[:n_probe]],
        scheduler=scheduler, workers=workers, progress=None)
    probes = [r for r in probes if isinstance(r, RunEstimates)] or [ref_run]
    if config.window is not None:
        return WindowChoice(window=float(config.window), baseline_fits=tuple(probes),
                            step=config.window_step,
                            reason="[identification] window of the machine config")
    channels = monitored_channels(ref_run.labels, config.monitor.parameters,
                                  axes=ref_run.axis_names)
    thr = config.monitor.excitation_threshold
    if span is None:
        span_used = float(sum(r.t_last - r.t_first for r in probes))
        where = (f"the first third of the runs ({len(probes)} of {n_runs}, "
                 f"{span_used:.3g} s recorded)")
    else:
        span_used = span
    rows = []
    for k, w in enumerate(grid):
        exc, std, est = [], [], []
        t_end_limit = None if span is None or n_runs > 1 else probes[0].t_first + span
        for r in probes:
            pr = r.probes[k]
            if pr.t_start.size:
                # windows centred in the stretch (the probe's last one may be cut short
                # by the record-edge margin; its centre is that of the full window)
                keep = (np.ones(pr.t_start.size, dtype=bool) if t_end_limit is None
                        else pr.t_start + 0.5 * w <= t_end_limit)
                exc.append(pr.excitation[keep])
                std.append(pr.std[keep])
                est.append(pr.theta[keep] if pr.theta is not None
                           else np.full(pr.std[keep].shape, np.nan))
            else:  # a run shorter than the window: its batch estimate
                exc.append(r.excitation[None])
                std.append(r.std[None])
                est.append(r.theta[None])
        exc_all = np.concatenate(exc) if exc else np.zeros((0, len(ref_run.labels)))
        std_all = np.concatenate(std) if std else np.zeros((0, len(ref_run.labels)))
        valid = _valid_rows(exc_all, std_all, channels, thr)
        n_valid = int(valid.sum(axis=0).min()) if exc_all.shape[0] else 0
        med = (float(np.median(_channel_excitation(exc_all, channels), axis=0).min())
               if exc_all.shape[0] else 0.0)
        est_all = np.concatenate(est) if est else np.zeros((0, len(ref_run.labels)))
        rows.append({"window": w, "estimates": int(exc_all.shape[0]),
                     "excited_estimates": n_valid, "median_excitation": med,
                     "resolution": _resolution(est_all, valid, channels, config)})
        if not math.isfinite(rows[-1]["resolution"]):
            rows[-1]["resolution"] = None
    def overlapped(k: int, m: int) -> int:
        """Excited estimates of window k with m estimates per window length (predicted
        from its non-overlapping windows: the same excited share of m times as many)."""
        n_k, e_k = rows[k]["estimates"], rows[k]["excited_estimates"]
        if m == 1 or n_k == 0:
            return e_k
        return int(e_k / n_k * ((n_k - 1) * m + 1))

    def most_overlap(k: int) -> int:
        return CYCLE_OVERLAP if cycle is not None and grid[k] == cycle else MAX_OVERLAP

    for row_k, row in enumerate(rows):
        row["overlap_needed"] = next((m for m in range(1, most_overlap(row_k) + 1)
                                      if overlapped(row_k, m) >= BASELINE_SAMPLES), None)
        row["motion_cycle"] = cycle is not None and grid[row_k] == cycle
    grid_note = (f"windows from {w_min:.3g} s ({SAMPLES_PER_PARAMETER} samples per "
                 f"parameter) in steps of sqrt(2), at most {MAX_OVERLAP} estimates per "
                 "window length" + (f", and a window of one whole motion cycle ({cycle:.3g} "
                                    f"s, at most {CYCLE_OVERLAP} estimates per cycle)"
                                    if cycle is not None else ""))
    # of the windows whose baseline estimates resolve a change about as well as the best
    # (within RESOLUTION_SLACK), the one needing the least overlap (overlapping
    # estimates are correlated: the noise model's persistence is less certain and the
    # CUSUM's threshold higher), then the shortest (an onset is located to about a
    # window), with the least overlap that gives the monitor's 20 excited estimates
    ok = [k for k, row in enumerate(rows) if row["overlap_needed"] is not None
          and row["resolution"] is not None]
    if ok:
        best = min(rows[k]["resolution"] for k in ok)
        good = max(RESOLUTION_SLACK * best, RESOLUTION_ENOUGH)
        k = min((k for k in ok if rows[k]["resolution"] <= good),
                key=lambda j: (rows[j]["overlap_needed"], j))
        m = rows[k]["overlap_needed"]
        step = grid[k] / m
        whole = " (one whole cycle of the motion, which repeats)" if rows[k]["motion_cycle"] else ""
        spacing = (f", one estimate every {step:.3g} s (windows overlapping by "
                   f"{m - 1} of {m} steps, for {BASELINE_SAMPLES} excited baseline estimates)"
                   if m > 1 else "")
        return WindowChoice(
            window=grid[k], step=None if m == 1 else step, candidates=tuple(rows),
            span=span_used, baseline_fits=tuple(probes), reason=(
                f"of the windows giving the monitor's {BASELINE_SAMPLES} excited estimates "
                f"of every monitored parameter in {where}, {grid[k]:.3g} s resolves a "
                f"change best{whole}: the baseline mean's error is "
                f"{rows[k]['resolution']:.3g} "
                f"smallest changes in its worst parameter (best {best:.3g}; of the windows "
                f"within {RESOLUTION_SLACK:g} times the best or below {RESOLUTION_ENOUGH:g} "
                f"the one needing the least overlap, then the shortest){spacing}; "
                f"{grid_note}"))
    k = max(range(len(rows)), key=lambda j: (overlapped(j, MAX_OVERLAP), j))
    n_valid = overlapped(k, MAX_OVERLAP)
    rate = n_valid / span_used if span_used > 0 else 0.0
    needed = None
    if rate > 0:
        more = BASELINE_SAMPLES / rate - span_used
        needed = {"baseline_seconds": more,
                  "recording_seconds": (BASELINE_SAMPLES / rate) / BASELINE_MAX_SHARE}
    return WindowChoice(
        window=grid[k], step=grid[k] / MAX_OVERLAP, candidates=tuple(rows), span=span_used,
        enough=False, needed=needed, baseline_fits=tuple(probes),
        reason=(f"no window gives the monitor's {BASELINE_SAMPLES} excited estimates of every "
                f"monitored parameter in {where}: the best, {grid[k]:.3g} s with one "
                f"estimate every {grid[k] / MAX_OVERLAP:.3g} s, gives about {n_valid}; "
                f"{grid_note}"))


#: The window is the shortest whose resolution (:func:`_resolution`) is within this
#: factor of the best candidate's: a shorter window locates an onset more finely, and
#: a quarter more noise in the baseline mean costs little.
RESOLUTION_SLACK = 1.5
#: ... or whose resolution is at most this (the baseline mean known to a tenth of the
#: smallest change: finer gains nothing the monitor could use).
RESOLUTION_ENOUGH = 0.1


def _resolution(theta: FloatArray, valid: FloatArray, channels: Sequence[Channel],
                config: MachineConfig) -> float:
    """How finely a window's estimates in the baseline stretch resolve a change: the
    worst over the monitored channels of s / sqrt(n) / min_change, s the robust scatter
    (1.4826 MAD) of the n excited estimates, min_change the monitor's smallest change at
    their median. The baseline mean's error, in smallest changes; overlapping the
    windows does not change it (m times the estimates, a sqrt(m) times larger long-run
    std). inf where a channel has fewer than 3 excited estimates or no estimates."""
    if theta.shape[0] == 0 or not np.all(np.isfinite(theta[valid.any(axis=1)])):
        return math.inf
    values = channel_values(channels, theta)
    worst = 0.0
    for c, ch in enumerate(channels):
        x = values[valid[:, c], c]
        if x.size < 3:
            return math.inf
        med = float(np.median(x))
        scatter = 1.4826 * float(np.median(np.abs(x - med)))
        smallest = config.monitor.min_change_for(ch, med)
        worst = max(worst, scatter / math.sqrt(x.size) / smallest)
    return worst


def _baseline_rows(table: EstimateTable, runs: Sequence[RunEstimates], config: MachineConfig,
                   channels: Sequence[Channel], choice: WindowChoice) -> BaselineChoice:
    """Estimates in the baseline stretch (module doc, step 4)."""
    n = table.n_rows
    if config.baseline_fraction is not None or config.baseline_min_samples is not None:
        frac = 0.25 if config.baseline_fraction is None else config.baseline_fraction
        least = 20 if config.baseline_min_samples is None else config.baseline_min_samples
        target = min(n, max(math.ceil(frac * n), least))
        if len(runs) > 1 and target < n:
            # whole runs: up to the end of the run holding estimate number `target`
            target = int(np.count_nonzero(table.run <= int(table.run[target - 1])))
        return BaselineChoice(n_rows=target, reason=(
            f"[baseline] of the machine config: first {frac:.0%} of the estimates, at least "
            f"{least}" + (", whole runs" if len(runs) > 1 else "")))
    valid = _valid_rows(table.excitation, table.std, channels,
                        config.monitor.excitation_threshold)
    cum = np.cumsum(valid, axis=0)
    if config.baseline_duration is not None:
        d = float(config.baseline_duration)
        n_rows = max(1, int(np.count_nonzero(table.t_end - table.t_start[0] <= d)))
        reason = f"[baseline] duration = {d:g} s of the machine config"
        counts = cum[n_rows - 1]
    else:
        centre = 0.5 * (table.t_start + table.t_end)
        if len(runs) == 1:
            r = runs[0]
            length = r.t_last - r.t_first
            cap = max(1, int(np.count_nonzero(centre <= r.t_first + BASELINE_SHARE * length)))
            most = max(1, int(np.count_nonzero(centre <= r.t_first
                                               + BASELINE_MAX_SHARE * length)))
            share = "the first third of the recording"
        else:
            n_base_runs = max(1, math.ceil(BASELINE_SHARE * len(runs)))
            cap = max(1, int(np.count_nonzero(table.run < n_base_runs)))
            most = max(1, int(np.count_nonzero(
                table.run < max(1, math.floor(BASELINE_MAX_SHARE * len(runs))))))
            most = max(most, cap)
            share = f"the first third of the runs ({n_base_runs} of {len(runs)})"
        n_rows = cap
        reason = (f"{share}: the motion's slow variations (speed, operating point) must "
                  "be in the healthy reference, and two thirds remain to be tested")
        short = np.nonzero(cum.min(axis=1) >= BASELINE_SAMPLES)[0] if valid.size else []
        cycle = motion_cycle(table) if len(runs) == 1 else None
        if cycle is not None and len(short):
            # the healthy reference must hold one whole cycle of a repeating motion:
            # later estimates are compared only with like motion
            t_cycle = float(table.t_start[0]) + cycle
            n_cycle = max(1, int(np.count_nonzero(table.t_end <= t_cycle + 1e-9)))
            short = np.array([max(int(short[0]), n_cycle - 1)])
        if len(short) and short[0] + 1 < cap:
            # enough sooner: every second more of baseline is a second in which a fault
            # cannot be seen (later estimates are compared only at the speeds it saw)
            n_rows = int(short[0]) + 1
            if len(runs) > 1:
                n_rows = int(np.count_nonzero(table.run <= int(table.run[n_rows - 1])))
            reason = (f"until every monitored parameter has {BASELINE_SAMPLES} excited "
                      "estimates (the monitor's minimum for a noise model; a longer "
                      "baseline hides a fault inside it)"
                      + (f" and one cycle of the motion, which repeats every {cycle:.3g} s "
                         "(the speed's autocorrelation)" if cycle is not None else "")
                      + ", at most " + share
                      + (", whole runs" if len(runs) > 1 else ""))
        if cycle is not None and "repeats" not in reason:
            covered = float(table.t_end[n_rows - 1] - table.t_start[0]) >= cycle - 1e-9
            reason += (f"; the motion repeats every {cycle:.3g} s (the speed's "
                       "autocorrelation)" + ("" if covered else
                                             ", longer than the baseline: later motion it "
                                             "did not see is compared only at like speeds"))
        if cum[n_rows - 1].min() < BASELINE_SAMPLES:
            # too few excited estimates in it: extend to the monitor's minimum, but to
            # at most half of the data (half is left to test)
            n_rows = min(int(short[0]) + 1 if len(short) else n, most)
            if len(runs) > 1:
                n_rows = min(most, int(np.count_nonzero(
                    table.run <= int(table.run[n_rows - 1]))))
            reason += (f"; extended to {n_rows} estimates (at most half of the data) for "
                       f"{BASELINE_SAMPLES} excited estimates of every monitored parameter "
                       "(the monitor's minimum)")
        counts = cum[n_rows - 1]
    n_valid = {ch.key: int(counts[c]) for c, ch in enumerate(channels)}
    short = {k: v for k, v in n_valid.items() if v < BASELINE_SAMPLES}
    needed = None
    if short:
        span = float(table.t_end[n_rows - 1] - table.t_start[0])
        worst = min(short.values())
        rate = worst / span if span > 0 else 0.0
        if rate > 0:
            needed = {"baseline_seconds": BASELINE_SAMPLES / rate - span,
                      "recording_seconds": BASELINE_SAMPLES / rate / BASELINE_MAX_SHARE}
        elif choice.needed is not None:
            needed = dict(choice.needed)
    return BaselineChoice(n_rows=n_rows, reason=reason, enough=not short, n_valid=n_valid,
                          needed=needed)


def _cycle_reference(run: RunEstimates, table: EstimateTable, choice: WindowChoice,
                     config: MachineConfig, channels: Sequence[Channel],
                     base_choice: BaselineChoice, identify_again: Callable, *,
                     longer: bool = False, one_cycle: bool = False) -> tuple | None:
    """Phase-by-phase comparison of a single recording whose motion repeats (api.cycle):
    the run identified again on a grid aligned with the cycle, its table, the table as
    the monitor compares it, the window and baseline choices, and the report's
    ``cycle`` section; None where the motion does not repeat or it does not pay.
    `longer`: the baseline may grow to hold the reference cycle, one more whole cycle
    and the compared estimates, to at most half the recording (BASELINE_MAX_SHARE).
    `one_cycle` (with `longer`, where two cycles do not fit): the reference cycle and
    the compared estimates only, one every half window (api.cycle, "one cycle"); later
    estimates are compared only at the phases the baseline compared."""
    coarse = motion_cycle(table)
    if coarse is None or run.speed_profile is None or not run.profile_period:
        return None
    found = refine_period(run.speed_profile, run.profile_period, coarse)
    if found is None:
        return None
    step = choice.step or choice.window
    wanted, least = step, BASELINE_SAMPLES
    if one_cycle:
        wanted = 0.5 * choice.window
        least = math.ceil(BASELINE_SAMPLES * wanted / step)  # on the chosen grid
    cycles = 1 if one_cycle or not longer else 2
    grid = aligned_grid(found[0], config.filters.output_period(run.dt), choice.window, wanted,
                        run.t_last - run.t_first, uncertainty=found[1])
    if grid is None:
        return None
    same = abs(grid.step - step) < 1e-9 and abs(grid.window - choice.window) < 1e-9
    n_max = base_choice.n_rows
    if longer:
        n_max = max(n_max, int(np.count_nonzero(
            0.5 * (table.t_start + table.t_end)
            <= run.t_first + BASELINE_MAX_SHARE * (run.t_last - run.t_first))))
    if not same and reference_cycle(
            table.t_start, run.t_first, table.theta, table.std, table.excitation, found[0],
            channels, config.monitor.excitation_threshold, least,
            n_min=base_choice.n_rows, n_max=n_max, cycles=cycles,
            gain=PRECHECK_GAIN) is None:
        return None  # not even roughly worth a second identification (module api.cycle)
    new_run = run if same else identify_again(grid.window,
                                              None if grid.window == grid.step
                                              else grid.step)
    if not isinstance(new_run, RunEstimates):
        return None
    new_table = _estimate_table([new_run], np.zeros(1))
    new_choice = replace(choice, window=grid.window,
                         step=None if grid.window == grid.step else grid.step,
                         reason=choice.reason + (
                             "" if same else f"; aligned with the motion's cycle of "
                             f"{grid.period:.4g} s: {grid.window:.4g} s, {grid.n_phases} "
                             "steps per cycle (estimates are compared phase by phase)"))
    new_base = _baseline_rows(new_table, [new_run], config, channels, new_choice)
    n_max = new_base.n_rows
    if longer:
        centre = 0.5 * (new_table.t_start + new_table.t_end)
        n_max = max(n_max, int(np.count_nonzero(centre <= new_run.t_first + BASELINE_MAX_SHARE
                                                * (new_run.t_last - new_run.t_first))))
    ref = reference_cycle(new_table.t_start, new_run.t_first, new_table.theta, new_table.std,
                          new_table.excitation, grid.n_phases * grid.step, channels,
                          config.monitor.excitation_threshold, BASELINE_SAMPLES,
                          n_min=new_base.n_rows, n_max=n_max, cycles=cycles,
                          seen_only=one_cycle)
    if ref is None:
        return None
    compared = replace(new_table, theta=ref.theta, std=ref.std, excitation=ref.excitation)
    valid = _valid_rows(ref.excitation[:ref.n_rows], ref.std[:ref.n_rows], channels,
                        config.monitor.excitation_threshold)
    n_valid = {ch.key: int(valid[:, c].sum()) for c, ch in enumerate(channels)}
    short = any(v < BASELINE_SAMPLES for v in n_valid.values())
    t_ref = float(new_table.t_end[ref.reference_rows - 1])
    reason = (f"the motion repeats every {grid.period:.4g} s (the speed's autocorrelation): "
              f"its first cycle (to t = {t_ref:.4g} s) is the reference, each later "
              f"estimate of {', '.join(ref.parameters)} is compared with the reference's "
              f"at its phase of the cycle, and the baseline is the reference and "
              f"{BASELINE_SAMPLES} compared estimates after it"
              + ("; two cycles do not fit in half the recording: one estimate every half "
                 "window, and later estimates are compared only at the phases the baseline "
                 "compared after the reference" if one_cycle else
                 ", and a second whole cycle (at most half the recording)" if longer else
                 f" (at least {base_choice.reason.split(':')[0].split(';')[0]})"))
    base = BaselineChoice(n_rows=ref.n_rows, reason=reason, enough=not short,
                          n_valid=n_valid, needed=new_base.needed if short else None)
    offsets = reference_offset(ref, channels, config.monitor.min_change_for)
    info = {"period": grid.period, "step": grid.step, "window": grid.window,
            "n_phases": grid.n_phases, "drift": grid.drift, "t_reference_end": t_ref,
            "reference_estimates": ref.reference_rows,
            "parameters": {k: dict(v) for k, v in ref.parameters.items()},
            "offsets": offsets, "reason": reason, "one_cycle": one_cycle}
    if ref.unseen is not None:
        info["unseen"] = ref.unseen
    return [new_run], new_table, compared, new_choice, base, info


def _reference_cycle_health(health: dict, info: Mapping, channels: Sequence[Channel]) -> dict:
    """An axis whose baseline differs from its reference cycle (a change inside the
    reference?) is not_enough_baseline, unless it has an alarm (api.cycle)."""
    offsets = info.get("offsets") or {}
    out = {}
    for axis, h in health.items():
        hits = {k: v for k, v in offsets.items()
                if any(ch.key == k and ch.axis == axis for ch in channels)}
        if hits and h.get("status") not in FAULT_STATUSES:
            h = dict(h)
            h["status"] = "not_enough_baseline"
            h["baseline_change"] = hits
            h["baseline_needed"] = None
            h["recording_needed"] = None
            h["reason"] = ("the baseline after the reference cycle differs from it (a change "
                           "inside the reference cycle?): " + "; ".join(
                               f"{k} by {v['change']:+.3g} ({v['z']:.1f} std, "
                               f"{abs(v['change']) / v['min_change']:.1f} smallest changes)"
                               for k, v in hits.items())
                           + "; give a healthy stretch ([baseline] duration) or record a "
                           "healthy start")
        out[axis] = h
    return out


#: Estimates per window length of a window of one whole motion cycle: its windows
#: hold the same motion, so a baseline of 5.75 cycles (20 estimates) is not the short,
#: unrepresentative baseline that MAX_OVERLAP guards against.
CYCLE_OVERLAP = 4
#: A motion repeats with period P when the autocorrelation of its windows' RMS speed
#: has a local maximum of at least this at lag P (and the recording holds two periods).
CYCLE_CORRELATION = 0.5
#: ... and at least this share of the highest such maximum (the whole cycle).
CYCLE_SHARE = 0.9


def motion_cycle(table: EstimateTable) -> float | None:
    """The period [s] after which a single recording's motion repeats, or None.

    From the windows' RMS speed (``table.speed``, one per estimate, evenly spaced in a
    single recording), by :func:`repetition_period`. A point-to-point cycle of four
    moves, a circle whose speed swings, a mix of segments: each repeats, and a baseline
    shorter than one repetition would meet later motion it never saw (whose estimates
    differ where the model fits only approximately)."""
    v = None if table.speed is None else np.asarray(table.speed, dtype=float)
    if v is None or v.size < 8 or not np.all(np.isfinite(v)):
        return None
    dt = np.diff(table.t_end)[:-1]  # the last window may end early (the record's edge)
    if dt.size < 4 or not np.allclose(dt, np.median(dt), rtol=0.05):
        return None
    return repetition_period(v, float(np.median(dt)))


def repetition_period(speed: FloatArray, step: float) -> float | None:
    """The period [s] of an evenly sampled speed series (``step`` [s] apart), or None:
    the first local maximum of its autocorrelation that reaches CYCLE_CORRELATION and
    CYCLE_SHARE of the highest one, at a lag of at most half the series (the whole
    cycle, not a part of it that nearly repeats, such as one move of four)."""
    v = np.asarray(speed, dtype=float)
    if v.size < 8 or not np.all(np.isfinite(v)):
        return None
    x = v - v.mean()
    var = float(np.dot(x, x))
    if var <= 0:
        return None
    n = x.size
    lags = np.arange(n // 2 + 1)
    r = np.correlate(x, x, mode="full")[n - 1:n + n // 2] / var * n / (n - lags)
    peaks = [k for k in range(2, r.size - 1) if r[k] >= r[k - 1] and r[k] >= r[k + 1]]
    if not peaks:
        return None
    least = max(CYCLE_CORRELATION, CYCLE_SHARE * max(r[k] for k in peaks))
    return next((float(k * step) for k in peaks if r[k] >= least), None)


def _settings_chosen(config: MachineConfig, choice: WindowChoice, base: BaselineChoice,
                     table: EstimateTable, runs: Sequence[RunEstimates]) -> dict[str, object]:
    """The ``settings.chosen`` section of the report: each value with its reason."""
    n = base.n_rows
    duration = float(table.t_history[n - 1] - table.t_history[0]) if n else 0.0
    return {
        "window": {"value": choice.window, "step": choice.step or choice.window,
                   "reason": choice.reason,
                   "candidates": [dict(c) for c in choice.candidates]},
        "baseline": {"n_estimates": n, "duration": duration,
                     "t_end": float(table.t_end[n - 1]) if n else None,
                     "excited_estimates": None if base.n_valid is None else dict(base.n_valid),
                     "reason": base.reason},
        "monitor": {
            "sample_period": {"value": None,
                              "reason": "one monitored sample per estimate (no binning)"},
            "baseline_duration": {"value": duration,
                                  "reason": "the baseline stretch, in history time"},
        },
    }


def _monitor(table: EstimateTable, runs: Sequence[RunEstimates], offsets: FloatArray,
             config: MachineConfig, baseline_n: int, base_choice: BaselineChoice,
             unseen: FloatArray | None = None) -> tuple:
    """Feed the estimates to the monitor; health, alarms (own time), trends, notes.
    `unseen` (n_rows, n_params): estimates at a phase of the cycle the baseline did not
    compare (api.cycle, "one cycle"), not compared either."""
    labels = table.labels
    axes = runs[0].axis_names
    std = table.std
    # a parameter without information in a window (infinite std) counts as not excited
    bad = ~np.isfinite(std)
    excitation = np.where(bad, 0.0, table.excitation)
    # estimates outside the operating range are not compared, but date a step among them
    outside, ranges = outside_operating_range(table, axes, baseline_n, excitation,
                                              config.monitor.excitation_threshold)
    if unseen is not None:
        outside = outside | unseen
        ranges["unseen_phase_share"] = float(np.mean(unseen[baseline_n:].any(axis=1))) if (
            table.n_rows > baseline_n) else 0.0
    variance = information_floor(np.where(bad, 0.0, std * std), table.excitation, bad,
                                  baseline_n, config.monitor.excitation_threshold)
    base_end_t = float(table.t_history[baseline_n - 1])
    info: dict[str, object] = {
        "n_estimates": baseline_n,
        "runs": sorted({table.sources[r] for r in table.run[:baseline_n]},
                       key=lambda s: table.sources.index(s)),
        "t_end": float(table.t[baseline_n - 1]),
        "run_end": table.sources[int(table.run[baseline_n - 1])],
        "rule": base_choice.reason,
    }
    if base_choice.n_valid is not None:
        info["excited_estimates"] = dict(base_choice.n_valid)
    info["operating_range"] = ranges
    notes: list[str] = []
    if 2 * baseline_n > table.n_rows and baseline_n < table.n_rows:
        notes.append(f"the baseline takes {baseline_n} of the {table.n_rows} estimates: a change "
                     "in it cannot be detected (a shorter [identification] window gives more "
                     "estimates)")
    if baseline_n >= table.n_rows:
        notes.append(f"the baseline takes all {table.n_rows} estimates: nothing is left to test "
                     "(record longer or more runs)")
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
            settings=settings, causes=config.causes, axes=axes, compared=~outside,
        )
    notes += [str(w.message) for w in caught]
    base = result.baseline
    info["calibrated"] = [] if base is None else list(base.keys)
    info["uncalibrated"] = {} if base is None else dict(base.uncalibrated)
    info["n_monitor_baseline"] = int(result.n_baseline_bins)
    # channels watched like with like (monitor.motion): their values follow the motion
    info["motion_corrected"] = {} if base is None else {
        c.key: c.motion.to_dict() for c in base.channels if c.motion is not None}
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


def information_floor(variance: FloatArray, excitation: FloatArray, bad: FloatArray,
                       baseline_n: int, threshold: float) -> FloatArray:
    """Estimate variances no smaller than the information of their window allows.

    A window's excitation e of a parameter is its information per sample relative to
    the reference motion, so that an estimate from it has a variance of at least
    v_ref / e, v_ref that of a window of the reference motion (same length and noise).
    v_ref is the least variance x min(e, 1) among the baseline's excited estimates of
    that parameter (a lower bound: no estimate is floored that claims no more
    information per unit of excitation than the baseline's best one). The least-squares
    covariance of a weakly excited window can claim
    much less (its few informative samples happen to fit well): on a healthy 120-s
    varying-speed circle, an estimate of viscous y at e = 0.07 claimed std 1.5 N s/m,
    as at full excitation, 60 % above the baseline, and weighted at full weight in the
    monitor, it raised a wear alarm that later cleared. Floored, it weighs as the
    information it has.

    Examples
    --------
    >>> v = np.array([[1.0], [1.1], [0.9], [1.0]])
    >>> e = np.array([[1.0], [1.0], [1.0], [0.1]])
    >>> information_floor(v, e, np.zeros_like(v, dtype=bool), 3, 0.05)[:, 0].tolist()
    [1.0, 1.1, 0.9, 9.0]
    """
    n = min(int(baseline_n), variance.shape[0])
    e = np.clip(np.nan_to_num(excitation, nan=0.0), 0.0, 1.0)
    ok = ~bad[:n] & (e[:n] >= threshold) & np.isfinite(variance[:n]) & (variance[:n] > 0)
    scaled = np.where(ok, variance[:n] * e[:n], np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a column without excited rows
        v_ref = np.nanmin(scaled, axis=0) if n else np.full(variance.shape[1], np.nan)
    floor = np.where(np.isfinite(v_ref) & (e > 0), v_ref / np.maximum(e, 1e-12), 0.0)
    return np.where(bad, variance, np.maximum(variance, floor))


#: A trusted estimate is stale after at least this many windows without one.
STALE_WINDOWS = 3
#: "healthy" needs a baseline that resolves changes of at most this many smallest
#: changes (the monitor's ``min_change``, 10 % by default: a change of half the
#: parameter's value, a part broken or a lubricant gone, must be visible). A noisier or
#: shorter baseline makes the CUSUM's design resolution limited (:mod:`monitor.cusum`):
#: then "no alarm" says nothing about such a change, and the axis is
#: ``not_enough_baseline`` with the change it can resolve, not healthy.
RESOLUTION_FACTOR = 5.0
#: ... and after at least this share of the baseline stretch.
STALE_BASELINE_SHARE = 0.25
#: Mechanisms read from these recording formats are serial arms (their SOURCE.md): the
#: cartesian model (independent axes) has no gravity or coupling for them.
SERIAL_ARM_FORMATS = {"schunk": "the Schunk six-axis arm", "kuka": "the KUKA KR300 arm"}
#: Two-sided level of the baseline's own step test.
BASELINE_TEST_LEVEL = 0.001
#: A step inside the baseline is flagged only above this many smallest changes: real
#: records whose model fits only approximately shift their estimates with the operating
#: point (EMPS: viscous +1.8 smallest changes between its two trajectories).
BASELINE_STEP_FACTOR = 2.0
#: std of a median over that of a mean of normal values, sqrt(pi / 2), for large samples.
MEDIAN_EFFICIENCY = math.sqrt(math.pi / 2.0)


def stale_after_from(table: EstimateTable, channels: Sequence[Channel], baseline_n: int,
                 window: float, config: MachineConfig) -> float:
    """How old the latest trusted estimate may be before it is stale [s]: a quarter of
    the baseline stretch (the healthy reference's own time scale), at least twice the
    longest unexcited stretch inside it (the motion's normal stops) and STALE_WINDOWS
    windows."""
    least = STALE_WINDOWS * window
    if table.n_rows == 0 or baseline_n < 1:
        return least
    t = table.t_history[:baseline_n]
    valid = _valid_rows(table.excitation[:baseline_n], table.std[:baseline_n], channels,
                        config.monitor.excitation_threshold)
    longest = 0.0
    for c in range(valid.shape[1]):
        ok = np.nonzero(valid[:, c])[0]
        if ok.size > 1:
            longest = max(longest, float(np.max(np.diff(t[ok]))))
    span = float(t[-1] - t[0])
    return float(max(least, 2.0 * longest, STALE_BASELINE_SHARE * span))


def trusted_health(health: dict, result: object, channels: Sequence[Channel],
                    stale_after: float, base: BaselineChoice, table: EstimateTable,
                    config: MachineConfig, notes: list[str]) -> dict:
    """Axis health that means what it says (INTERFACES.md): not_enough_baseline with the
    seconds still needed, the latest trusted estimate's time, stale and not_excited,
    and the baseline's own steadiness test."""
    out = {}
    for axis, h in health.items():
        h = dict(h)
        status = str(h.get("status"))
        chans = [(c, ch) for c, ch in enumerate(channels) if ch.axis == axis]
        calibrated = set() if result is None or result.baseline is None else set(
            result.baseline.keys)
        t_trusted = None
        since: dict[str, float] = {}
        own = "t_trusted" in h  # the monitor reports trusted times itself
        if own:
            t_trusted = h.get("t_trusted")
            since = dict(h.get("not_excited") or {})
        elif result is not None and len(result.t):
            t = np.asarray(result.t)
            for c, ch in chans:
                ok = np.nonzero(np.asarray(result.valid[:, c], dtype=bool))[0]
                ok = ok[ok >= base.n_rows] if ch.key in calibrated else ok[:0]
                if ok.size:
                    tc = float(t[ok[-1]])
                    t_trusted = tc if t_trusted is None else min(t_trusted, tc)
                    if ok[-1] < t.size - 1:
                        since[ch.parameter] = float(t[ok[-1] + 1])
                else:
                    since[ch.parameter] = float(t[min(base.n_rows, t.size - 1)])
        t_now = float(table.t_history[-1]) if table.n_rows else None
        after = stale_after
        if own and h.get("stale_after") is not None:
            after = float(h["stale_after"])
            stale = bool(h.get("stale"))
        else:
            stale = bool(t_trusted is None or (t_now is not None
                                               and t_now - t_trusted > after))
        h["t_trusted"] = t_trusted
        h["stale"] = stale
        h["stale_after"] = after
        missing = [ch.key for _, ch in chans if ch.key not in calibrated]
        if status in FAULT_STATUSES:
            pass
        elif missing or status == "not_enough_baseline":
            status = "not_enough_baseline"
            needed = base.needed or {}
            h["baseline_needed"] = (needed.get("baseline_seconds")
                                    if needed.get("baseline_seconds") is not None
                                    else h.get("baseline_needed"))
            h["recording_needed"] = needed.get("recording_seconds")
            why = (result.baseline.uncalibrated if result is not None and result.baseline
                   is not None else {})
            h["reason"] = (h.get("reason") if not missing else
                           "the baseline has too few excited estimates of "
                           + ", ".join(missing)
                           + (f" ({'; '.join(why[k] for k in missing if k in why)})" if why
                              else "")
                           + (f"; about {needed['baseline_seconds']:.0f} s more of healthy, "
                              f"excited recording are needed (a recording of about "
                              f"{needed['recording_seconds']:.0f} s at the defaults)"
                              if needed.get("baseline_seconds") is not None else
                              "; record longer, with motion that moves every axis"))
        elif stale and since:
            status = "not_excited"
            aside = {k for k, p in (h.get("parameters") or {}).items()
                     if isinstance(p, Mapping) and p.get("outside_range")}
            h["reason"] = h.get("reason") or (
                not_compared_reason(since, aside)
                + f" (longer than stale_after = {after:.3g} s); the last trusted "
                f"estimate is at t = {t_trusted:.6g} s" if t_trusted is not None else
                "no trusted estimate after the baseline")
        else:
            status = "healthy"
            h["reason"] = None
        h["not_excited"] = since
        if status != "not_enough_baseline":
            change = baseline_steadiness(result, chans, base.n_rows, config,
                                          speed=table.speed)
            if change and status in FAULT_STATUSES:
                # an open alarm stands; the change inside the baseline is reported with it
                h["baseline_change"] = change
                notes.append(f"axis {axis}: a change inside the baseline too: " + "; ".join(
                    f"{k} by {v['change']:.3g} at about t = {v['at']:.4g} s"
                    for k, v in change.items()))
            elif change:
                status = "not_enough_baseline"
                h["baseline_change"] = change
                h["baseline_needed"] = float(
                    table.t_history[base.n_rows - 1] - table.t_history[0])
                h["reason"] = ("the baseline stretch is not steady (a fault inside it?): "
                               + "; ".join(f"{k} changed by {v['change']:.3g} at about "
                                           f"t = {v['at']:.4g} s ({v['z']:.1f} std) and "
                                           "stayed" for k, v in change.items())
                               + "; give a healthy stretch ([baseline] duration) or record "
                               "a healthy start")
                notes.append(f"axis {axis}: " + h["reason"])
        if status in ("healthy", "not_excited"):
            unresolved = unresolved_parameters(result, chans)
            if unresolved:
                status = "not_enough_baseline"
                h["unresolved"] = unresolved
                worst = max(unresolved.values(), key=lambda u: u["baseline_factor"])
                span = float(table.t_history[base.n_rows - 1] - table.t_history[0])
                h["baseline_needed"] = span * (worst["baseline_factor"] - 1.0)
                h["recording_needed"] = None
                h["reason"] = (
                    "the baseline resolves only large changes of "
                    + ", ".join(f"{k} (changes above {u['detectable_change']:.3g}, "
                                f"{u['detectable_change'] / u['min_change']:.0f} times the "
                                f"smallest change {u['min_change']:.3g})"
                                for k, u in unresolved.items())
                    + f": no alarm does not mean healthy; a baseline about "
                    f"{worst['baseline_factor']:.0f} times as long (or steadier motion, "
                    "windows whose estimates scatter less) is needed")
        h["parameters"] = _with_detectable_change(h.get("parameters"), result, chans)
        if status in ("healthy", "not_excited"):
            drift = drifted_parameters(h["parameters"], result, chans,
                                       config.monitor.confidence)
            if drift:
                status = "not_enough_baseline"
                h["drift"] = drift
                h["baseline_needed"] = None
                h["recording_needed"] = None
                h["reason"] = (
                    "the trend of " + ", ".join(
                        f"{k} moved by {u['change']:+.3g} from its baseline, more than "
                        f"the smallest change {u['min_change']:.3g}, below the "
                        f"{u['detectable_change']:.3g} the baseline resolves"
                        for k, u in drift.items())
                    + ": a fault or the baseline's scatter, not told apart; no alarm "
                    "does not mean healthy (a longer or steadier baseline resolves more)")
        h["status"] = status
        out[axis] = h
    return out


def drifted_parameters(params: object, result: object,
                       chans: Sequence[tuple[int, Channel]], confidence: float
                       ) -> dict[str, dict[str, float]]:
    """Calibrated parameters whose latest trend level lies more than the smallest change
    from the baseline, and significantly so (beyond z_{(1 + confidence) / 2} times the
    std of level minus baseline mean: the trend's level std and the baseline mean's
    long-run error), without an alarm: a change the baseline does not resolve, so
    neither a fault nor "healthy" can be said. {parameter: change, min_change,
    detectable_change}."""
    if not isinstance(params, Mapping) or result is None or result.baseline is None:
        return {}
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + 0.5 * confidence))
    out = {}
    for _, ch in chans:
        ph = params.get(ch.parameter)
        if ch.key not in result.baseline.keys or not isinstance(ph, Mapping):
            continue
        level, base = ph.get("level"), ph.get("baseline")
        cb = result.baseline.channel(ch.key)
        d = cb.design
        if level is None or base is None or not abs(level - base) > d.min_change:
            continue
        ref = cb.reference
        std = math.hypot(ph.get("level_std") or 0.0,
                         ref.long_run_std / math.sqrt(max(ref.n_samples, 1)))
        if not abs(level - base) > z * std:
            continue
        out[ch.parameter] = {"change": float(level - base), "min_change": float(d.min_change),
                             "detectable_change": float(d.min_change_used)}
    return out


def _with_detectable_change(params: object, result: object,
                            chans: Sequence[tuple[int, Channel]]) -> object:
    """Each calibrated parameter's health with the change its CUSUM is designed for,
    ``detectable_change`` (>= ``min_change``, larger where the baseline resolves less):
    "healthy" means no change of that size, not "no change at all"."""
    if not isinstance(params, Mapping) or result is None or result.baseline is None:
        return params
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in params.items()}
    for _, ch in chans:
        if ch.key in result.baseline.keys and isinstance(out.get(ch.parameter), dict):
            d = result.baseline.channel(ch.key).design
            out[ch.parameter]["detectable_change"] = float(d.min_change_used)
            out[ch.parameter]["min_change"] = float(d.min_change)
    return out


def unresolved_parameters(result: object, chans: Sequence[tuple[int, Channel]]
                          ) -> dict[str, dict[str, float]]:
    """Calibrated parameters whose CUSUM resolves only changes above RESOLUTION_FACTOR
    smallest changes: {parameter: detectable_change, min_change, baseline_factor}, the
    last the baseline's length over the present one that would resolve that (the
    baseline-mean error falls as 1 / sqrt(n))."""
    if result is None or result.baseline is None:
        return {}
    out = {}
    for _, ch in chans:
        if ch.key not in result.baseline.keys:
            continue
        d = result.baseline.channel(ch.key).design
        if d.min_change_used > RESOLUTION_FACTOR * d.min_change:
            out[ch.parameter] = {
                "detectable_change": float(d.min_change_used),
                "min_change": float(d.min_change),
                "baseline_factor": float((d.min_change_used
                                          / (RESOLUTION_FACTOR * d.min_change)) ** 2)}
    return out


def baseline_steadiness(result: object, chans: Sequence[tuple[int, Channel]], n_base: int,
                         config: MachineConfig, speed: FloatArray | None = None
                         ) -> dict[str, dict[str, float]]:
    """Channels with a persistent step inside the baseline (a fault in it).

    The step test, on the excited values of the baseline followed by those after it:
    for every split k inside the baseline (at least 4 values before it, at least two
    baseline values after it), d_k = median(x[k:]) - median(x[:k]) (medians: one weakly
    excited estimate must not make a step) and z_k = d_k / (sqrt(pi/2) s sqrt(kappa (1/k +
    1/(n - k)))), s the scatter about the two segment medians (MAD, robust to the step
    and outliers) and kappa = (1 + rho) / (1 - rho) for its lag-1 autocorrelation rho
    (the baseline's own long-run std cannot serve: the step inflates it). The largest
    |z_k| is significant at BASELINE_TEST_LEVEL with a Bonferroni correction over the
    splits; the step is placed at the split, among the significant ones of that sign,
    with the least absolute deviation about the two medians. A fault leaves everything
    after the baseline on the new level: with a, b the medians before and after the
    split and c the median after the baseline, flagged when |b - a| and |c - a| exceed
    the smallest change worth detecting, with the same sign, c and the baseline's own
    values after the split both lie within a third of |b - a| of b (the step happened
    inside the baseline, not after it), and |b - a| exceeds BASELINE_STEP_FACTOR times
    the smallest change. A slow healthy variation of the motion (a speed swing) also
    splits the baseline, but c, over the rest of the recording, then lies between a and
    b. The monitor cannot see such a change: it is calibrated on it.

    Like with like (``speed``: the RMS speed of each estimate, as the operating-range
    gating reads it): c is the mean of the values after the baseline at the speeds seen
    before the split (their range widened by RANGE_TOLERANCE), as the monitor compares
    later estimates only at the speeds the baseline saw. A baseline that spans part of
    a speed swing (a 10-s baseline on a 20-s swing) splits where the speed dependence
    of an approximate model moves the estimates; at the speeds before the split the
    rest of the recording is then back at a, not at b. Without such values after the
    baseline the persistence is not tested like with like and nothing is flagged."""
    from scipy.stats import norm

    if result is None or result.baseline is None:
        return {}
    out = {}
    valid_all = np.asarray(result.valid, dtype=bool)
    values = np.asarray(result.value)
    edge = 4
    for c, ch in chans:
        if ch.key not in result.baseline.keys:
            continue
        ok = np.nonzero(valid_all[:n_base, c])[0]
        rest = np.nonzero(valid_all[n_base:, c])[0] + n_base
        n_in = ok.size
        if n_in < edge + 1 or rest.size < edge:
            continue
        # the step may start anywhere inside the baseline; its new level is measured on
        # everything after it, the rest of the recording included
        idx = np.concatenate((ok, rest))
        x = values[idx, c]
        n = x.size
        after = float(np.median(values[rest, c]))
        k = np.arange(edge, n_in - 1)
        if k.size == 0:
            continue
        # medians: one weakly excited estimate (a window at the excitation threshold)
        # must not make a step; the scale below is robust too
        mean_a = np.array([np.median(x[:kk]) for kk in k])
        mean_b = np.array([np.median(x[kk:]) for kk in k])
        best, best_z = None, 0.0
        z_all = np.zeros(k.size)
        sad = np.full(k.size, np.inf)
        for j, kk in enumerate(k):
            resid = np.concatenate((x[:kk] - mean_a[j], x[kk:] - mean_b[j]))
            sad[j] = float(np.sum(np.abs(resid)))
            scale = 1.4826 * float(np.median(np.abs(resid)))
            if scale <= 0:
                continue
            rho = float(np.clip(np.corrcoef(resid[:-1], resid[1:])[0, 1], 0.0, 0.9)) if (
                np.std(resid) > 0) else 0.0
            sd = MEDIAN_EFFICIENCY * scale * math.sqrt((1.0 + rho) / (1.0 - rho)
                                                       * (1.0 / kk + 1.0 / (n - kk)))
            z = (mean_b[j] - mean_a[j]) / sd
            z_all[j] = z
            if abs(z) > abs(best_z):
                best, best_z = j, z
        if best is None:
            continue
        z_crit = float(norm.ppf(1.0 - BASELINE_TEST_LEVEL / (2.0 * k.size)))
        # the largest |z| tests; the least absolute deviation about the two medians (the
        # Laplace likelihood's change point) locates: the standardised statistic is flat
        # near the step where excited estimates are sparse, and its maximum may lie
        # estimates after it (a 120-s mix's periodic break at 22.6 s, first seen at
        # 22.75 s, was placed at 28.75 s)
        same = np.nonzero((np.sign(z_all) == np.sign(best_z)) & (np.abs(z_all) > z_crit))[0]
        if same.size:
            best = int(same[np.argmin(sad[same])])
        a_, b_ = float(mean_a[best]), float(mean_b[best])
        delta = b_ - a_
        smallest = config.monitor.min_change_for(ch, result.baseline.channel(ch.key)
                                                 .reference.mean)
        inside = float(np.median(x[int(k[best]):n_in]))  # the baseline's part after it
        if speed is not None:
            v = np.asarray(speed, dtype=float)
            seen = v[idx[:int(k[best])]]
            seen = seen[np.isfinite(seen)]
            if seen.size:
                v_rest = v[rest]
                like = ((v_rest >= seen.min() / RANGE_TOLERANCE)
                        & (v_rest <= seen.max() * RANGE_TOLERANCE))
                if not np.any(like):
                    continue
                after = float(np.median(values[rest[like], c]))
        persistent = (abs(after - a_) > smallest and (after - a_) * delta > 0
                      and abs(after - b_) < abs(delta) / 3.0
                      and abs(inside - b_) < abs(delta) / 3.0)
        if abs(best_z) > z_crit and abs(delta) > BASELINE_STEP_FACTOR * smallest and persistent:
            t_split = float(np.asarray(result.t)[idx[int(k[best])]])
            out[ch.parameter] = {"change": delta, "z": float(z_all[best]), "at": t_split,
                                 "min_change": smallest, "after": after - a_}
    return out


def _gate_on_model(health: dict, alarms: list, runs: Sequence[RunEstimates], kind: str,
                   config: MachineConfig) -> tuple[dict, list]:
    """No alarm where the model does not fit (api.model_check) or the mechanism is not
    modelled: those axes get model_mismatch / not_modelled, their alarms are withheld.

    The check reads the batch fits of the baseline stretch (`runs`: the first third of
    a recording, or the first third of the runs), where the parameters are constant by
    assumption: a fit across a fault would not fit, because of the fault."""
    checks = check_runs(runs)
    out = {}
    withheld: set[str] = set()
    for axis, h in health.items():
        h = dict(h)
        check = checks[axis]
        h["model_check"] = check.to_dict()
        own = [a for a in alarms if a.get("axis") == axis]
        if kind in SERIAL_ARM_FORMATS and config.model.mechanism == "cartesian":
            h["status"] = "not_modelled"
            h["reason"] = (f"{SERIAL_ARM_FORMATS[kind]} is a serial arm: its joints carry "
                           "gravity and coupling torques that the cartesian model "
                           "(independent axes) does not have, and this mechanism is not "
                           "modelled yet; no health is inferred from its coefficients")
        elif not check.fits:
            h["status"] = "model_mismatch"
            h["reason"] = "the model does not fit: " + "; ".join(check.reasons)
        else:
            out[axis] = h
            continue
        if own:
            h["alarms_withheld"] = len(own)
            withheld.add(axis)
        h["open_alarms"] = []
        for k in ("baseline_needed", "recording_needed", "baseline_change"):
            h.pop(k, None)
        out[axis] = h
    return out, [a for a in alarms if a.get("axis") not in withheld]


#: An estimate is compared with the baseline only at an operating point the baseline
#: saw: its RMS speed within the baseline's range widened by this factor (the monitor's
#: default smallest change, 10 %).
RANGE_TOLERANCE = 1.1
#: ... and, where its excitation of a parameter is below this (less than half the
#: reference motion's information: the model error's bias on it more than twice the
#: reference's), only at an excitation the baseline's estimates had (over
#: RANGE_TOLERANCE). Above it, any excitation is compared: a circle baseline at
#: near-constant speed holds excitations of 0.8 and more only, and setting aside
#: every later window below that left a 45-s mix's wear with three compared
#: estimates between 10 s and 41 s, dated 17.7 s early (a fresh set of recordings).
WEAK_EXCITATION = 0.5
#: A later window's speed spread (coefficient of variation of its 0.1-s speeds) is in
#: the baseline's operating range within this, plus this share of the baseline's range,
#: of it: a circle's windows give 0.01-0.05 (so a circle baseline admits up to 0.15), a
#: multi-sine's 0.35-0.45, moves with dwell 0.6-2.3 (test set's 40-s mix, 500 Hz).
SPREAD_MARGIN = 0.1


def outside_operating_range(table: EstimateTable, axes: Sequence[str], baseline_n: int,
                             excitation: FloatArray | None = None,
                             threshold: float = 0.05) -> tuple[FloatArray, dict[str, object]]:
    """Estimates after the baseline outside the operating range it saw: the
    (n_rows, n_params) mask of their parameters not to compare, and the range with the
    share of later estimates outside it.

    - **Speed:** an estimate whose RMS speed lies outside the baseline's range (widened
      by RANGE_TOLERANCE), all its parameters. Where the model fits only approximately
      (a friction term it leaves out, such as the sqrt term of the default model), the
      coefficients it fits depend on the speed: compared at a speed the healthy
      baseline never saw, they would move without any fault.
    - **Speed spread** (``table.speed_spread``, :func:`speed_spread`): an estimate
      whose speed varies within its window unlike any baseline window's (outside the
      baseline's range widened by SPREAD_MARGIN plus that share of the range), all its
      parameters. The model's error depends on how the motion is made up, not only
      on its RMS speed: on a 30-s mix whose 10-s baseline held only the circle, the
      point-to-point moves and multi-sine after it (at the circle's RMS speeds) moved
      the periodic estimate of a healthy stretch, and a break at 20 s was read as
      wear from 15.5 s, where the circle ended.
    - **Excitation** (`excitation` (n_rows, n_params), zero where not excited): a
      parameter weakly excited (at least `threshold`, below WEAK_EXCITATION) and less
      than the least its baseline's excited estimates were (over RANGE_TOLERANCE).
      The model's error moves an estimate the more, the less information its window
      has on it: a 12-s circle's baseline held Coulomb estimates at excitation 0.076
      and above; a later point-to-point move gave one at 0.055, with its axis's
      inertia and viscous unexcited, 2.5 N (4 long-run stds) below the baseline, and a
      wear alarm.
    - **Excitation pattern:** an estimate of a window in which a parameter of its axis
      that every baseline estimate had excited (at least `threshold`) is not excited,
      all that axis's parameters. Without that term the window's fit is another model:
      the others absorb what it would have explained. On a healthy 30-s mix, the
      point-to-point moves left a window with only Coulomb excited (0.08; inertia,
      viscous and periodic at 0.00, all above 0.14 in the baseline): its Coulomb
      estimate lay 2.4 N below the baseline and raised a wear alarm on its own.

    Such estimates are not compared (the monitor keeps them aside, and health says so
    while no other estimate is compared)."""
    mask = np.zeros(table.theta.shape, dtype=bool)
    if baseline_n < 1 or baseline_n >= table.n_rows:
        return mask, {}
    out_info: dict[str, object] = {}
    speed = table.speed
    base = speed[:baseline_n] if speed is not None else np.zeros(0)
    base = base[np.isfinite(base)]
    if base.size:
        lo, hi = float(base.min()) / RANGE_TOLERANCE, float(base.max()) * RANGE_TOLERANCE
        later = speed[baseline_n:]
        out = ~((later >= lo) & (later <= hi))
        mask[baseline_n:, :] = out[:, None]
        out_info = {"speed_low": lo, "speed_high": hi,
                    "outside_share": float(np.mean(out)) if out.size else 0.0,
                    "t_outside": [float(x) for x in table.t_history[baseline_n:][out][:1]]}
    spread = getattr(table, "speed_spread", None)
    base = spread[:baseline_n] if spread is not None else np.zeros(0)
    base = base[np.isfinite(base)]
    if base.size:
        margin = SPREAD_MARGIN + SPREAD_MARGIN * float(base.max() - base.min())
        lo, hi = float(base.min()) - margin, float(base.max()) + margin
        later = spread[baseline_n:]
        out = np.isfinite(later) & ~((later >= lo) & (later <= hi))
        mask[baseline_n:, :] |= out[:, None]
        out_info["speed_spread_low"], out_info["speed_spread_high"] = lo, hi
        out_info["spread_outside_share"] = float(np.mean(out)) if out.size else 0.0
    if excitation is not None:
        e = np.nan_to_num(np.asarray(excitation, dtype=np.float64), nan=0.0)
        eb = np.where(e[:baseline_n] >= threshold, e[:baseline_n], np.inf)
        least = eb.min(axis=0) / RANGE_TOLERANCE
        later = e[baseline_n:]
        low = (later >= threshold) & (later < least) & (later < WEAK_EXCITATION)
        mask[baseline_n:] |= low
        out_info["excitation_low"] = {str(k): float(v) for k, v in
                                      zip(table.labels, least, strict=True)
                                      if np.isfinite(v)}
        # like with like: a window that lacks a term every baseline window had
        always = np.all(e[:baseline_n] >= threshold, axis=0)
        lost = (later < threshold) & always[None, :]
        labels = [str(k) for k in table.labels]
        # each column's axis: the longest axis name its label ends with ("_joint_1")
        owner = [max((a for a in axes if k.endswith(f"_{a}")), key=len, default=None)
                 for k in labels]
        for axis in axes:
            cols = [i for i, a in enumerate(owner) if a == axis]
            if cols:
                mask[baseline_n:, cols] |= lost[:, cols].any(axis=1)[:, None]
        out_info["always_excited"] = [k for k, a in zip(labels, always, strict=True) if a]
    return mask, out_info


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
    out.setdefault("onset_dated", True)  # False: see _undated_in_baseline
    out["onset_history"] = onset
    out["cleared_at_history"] = d.get("cleared_at")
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
        lo, hi = out["onset_interval"]
        if out["onset_dated"] is False and "onset_note" not in out and None not in (lo, hi):
            # the monitor's: a change among estimates set aside that do not date it
            out["onset_note"] = (
                f"the change came while the motion was one the baseline never held "
                f"(its estimates set aside, not compared), between t = {lo:.4g} and "
                f"{hi:.4g} s; those estimates do not tell where in it")
    return out


__all__ = [
    "RUN_GAP_WINDOWS",
    "BaselineChoice",
    "analyze",
    "baseline_steadiness",
    "information_floor",
    "outside_operating_range",
    "stale_after_from",
    "trusted_health",
]
