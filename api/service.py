"""The jobs a user starts, as plain functions: the CLI and the REST routes call these.

* :func:`run_demo`: the paper's three experiments (Figs. 2-4) with PNG plots.
* :func:`run_simulation`: one scenario (TOML or defaults) written as a recording.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from plant.recording import write_recording

from .experiments import ExperimentResult, PaperSetup, fig2_tracking, fig3_convergence, fig4_failure
from .plots import plot_fig2, plot_fig3, plot_fig4, plot_traces
from .scenario import Scenario, ScenarioResult, run_scenario

_EXPERIMENTS: dict[str, Callable[..., ExperimentResult]] = {
    "fig2": fig2_tracking,
    "fig3": fig3_convergence,
    "fig4": fig4_failure,
}
_PLOTS = {"fig2": plot_fig2, "fig3": plot_fig3, "fig4": plot_fig4}


def default_workers() -> int:
    """Worker processes for parallel jobs: the usable cores (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True, kw_only=True)
class DemoReport:
    """The demo's summary (JSON-ready, keys fig2, fig3, fig4) and the files written."""

    summary: dict[str, dict[str, object]]
    plots: tuple[Path, ...]
    results: dict[str, ExperimentResult]


def _run_experiment(name: str, setup: PaperSetup) -> ExperimentResult:
    return _EXPERIMENTS[name](setup)


def run_demo(
    out_dir: str | Path | None = "torquewatch-out/demo",
    *,
    setup: PaperSetup | None = None,
    workers: int | None = None,
    on_done: Callable[[str], None] | None = None,
) -> DemoReport:
    """Reproduce the paper's Figs. 2-4 on the simulated XY-table.

    Parameters
    ----------
    out_dir : path or None
        Folder for fig2.png, fig3.png, fig4.png (created); None writes no plots.
    setup : PaperSetup, optional
        Plant, task and controller; default the documented paper setup.
    workers : int, optional
        Processes to run the experiments in parallel (default: the usable cores;
        1 runs them in this process).
    on_done : callable, optional
        Called with each experiment's name as it finishes (progress reporting).
    """
    setup = setup or PaperSetup()
    workers = default_workers() if workers is None else max(1, int(workers))
    names = ("fig3", "fig2", "fig4")  # longest first, so two workers balance
    results: dict[str, ExperimentResult] = {}
    if workers == 1:
        for name in names:
            results[name] = _run_experiment(name, setup)
            if on_done:
                on_done(name)
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(names))) as pool:
            futures = {name: pool.submit(_run_experiment, name, setup) for name in names}
            for name in names:
                results[name] = futures[name].result()
                if on_done:
                    on_done(name)
    plots: list[Path] = []
    if out_dir is not None:
        out = Path(out_dir)
        for name in ("fig2", "fig3", "fig4"):
            plots.append(_PLOTS[name](results[name], out / f"{name}.png"))
    summary = {name: results[name].summary for name in ("fig2", "fig3", "fig4")}
    return DemoReport(summary=summary, plots=tuple(plots), results=results)


@dataclass(frozen=True, kw_only=True)
class SimulationReport:
    """What :func:`run_simulation` produced."""

    result: ScenarioResult
    recording: Path | None
    plot: Path | None
    summary: dict[str, object]


def run_simulation(
    scenario: Scenario,
    *,
    recording: str | Path | None = None,
    plot: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationReport:
    """Simulate one scenario; write its recording (CSV / Parquet) and a plot if asked."""
    result = run_scenario(scenario, progress=progress)
    samples = result.to_samples(0)
    path = None
    if recording is not None:
        path = Path(recording)
        write_recording(samples, path)
    plot_path = None
    error = result.sim.error()[0]
    if plot is not None:
        series = {f"e_{a}": error[:, i] * 1e3 for i, a in enumerate(result.sim.axis_names)}
        plot_path = plot_traces(
            result.sim.t, series, Path(plot), title="Tracking error", ylabel="e [mm]"
        )
    tail = error[int(0.75 * error.shape[0]) :]
    summary: dict[str, object] = {
        "n_samples": int(result.sim.t.size),
        "duration": float(scenario.duration),
        "rms_error_last_quarter": {
            a: float((tail[:, i] ** 2).mean() ** 0.5) for i, a in enumerate(result.sim.axis_names)
        },
        "faults": [f.kind + f" {f.parameter}@{f.axis} t={f.t_start:g}s" for f in scenario.faults],
    }
    if result.sim.theta_hat is not None:
        summary["theta_hat_final"] = dict(
            zip(result.param_labels, map(float, result.sim.theta_hat[0, -1]), strict=True)
        )
    return SimulationReport(result=result, recording=path, plot=plot_path, summary=summary)
