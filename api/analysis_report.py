"""The report of ``torquewatch analyze``: the estimate table, the report object, its
JSON document and the report folder (``report.json``, ``estimates.csv``,
``estimates.parquet``, one ``trend_<axis>.png`` per axis).

Every file is first written to a temporary folder and moved into place only when all
of them are complete, so an error leaves nothing half-done.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._json import json_clean
from ._types import FloatArray
from .machine_config import MachineConfig
from .runs import RunEstimates, SkippedRun

#: Files of the report folder (plus one trend_<axis>.png per axis).
REPORT_FILES: tuple[str, ...] = ("report.json", "estimates.csv", "estimates.parquet")


# -- the report -------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, kw_only=True)
class EstimateTable:
    """The monitored estimates, one row per window (or per run without a window).

    Arrays have shape (n_rows,) or (n_rows, n_params); times in the recording's own
    time base [s] except ``t_history``; ``speed`` (n_rows,) is the RMS speed of each
    estimate's stretch [m/s or rad/s] (its operating point), None if unknown;
    ``speed_spread`` (n_rows,) how much the speed varies within it (the coefficient of
    variation of its 0.1-s RMS speeds [1]: near 0 on a circle, about 0.4 on a
    multi-sine, 1 and more on moves with dwell), None or NaN if unknown.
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
    speed: FloatArray | None = None
    speed_spread: FloatArray | None = None

    def __post_init__(self) -> None:
        for name in ("run", "t", "t_start", "t_end", "t_history", "theta", "std",
                     "excitation", "relative_error", "baseline", "speed", "speed_spread"):
            arr = getattr(self, name)
            if arr is not None:
                arr.setflags(write=False)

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
        The settings the analysis ran with (the chosen window filled in).
    chosen : mapping
        The values chosen from the data, each with its reason (``settings.chosen`` of
        the JSON document): window, baseline, monitor.
    warnings : tuple of str
        Non-fatal trouble met on the way (skipped runs, skipped non-finite estimates,
        a baseline too short for the smallest change, ...).
    skipped : tuple of SkippedRun
        Recordings too short to identify, left out of the history.
    files : tuple of Path
        Files written (empty without ``out_dir``).
    axis_series : mapping
        {axis: (EstimateTable, monitor.MonitorResult, compared keys)} for the axes not
        judged on `estimates` and `monitor_result` alone, whose health, trends, alarms
        and trend plot come from these: where a repeating motion was compared phase by
        phase (api.cycle), the estimates the monitor saw (each minus its phase's
        reference, plus the reference's mean; the keys, ``coulomb_y``, ..., name the
        channels so compared); an axis decided from a longer baseline (``decided_by =
        "longer_baseline"``), that baseline's, on the grid of its cycle; an axis
        decided from the baseline before a step inside the default one (``decided_by
        = "before_step"``), the analysis from that baseline. ``estimates``
        (estimates.csv) stay the default analysis's estimates as identified.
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
    chosen: Mapping[str, object] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    skipped: tuple[SkippedRun, ...] = ()
    files: tuple[Path, ...] = ()
    out_dir: Path | None = None
    axis_series: Mapping[str, tuple[EstimateTable, object, tuple[str, ...]]] = field(
        default_factory=dict)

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
            "settings": json_clean({**self.config.to_dict(), "chosen": dict(self.chosen)}),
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


# -- files ------------------------------------------------------------------------------
def write_report(report: AnalysisReport, out_dir: Path, *, plots: bool) -> tuple[Path, ...]:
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
                plot_trends(report, axis, tmp / name)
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


def channel_series(table: EstimateTable, parameter: str,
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


def plot_trends(report: AnalysisReport, axis: str, path: Path) -> Path:
    """PNG of one axis: per monitored parameter the estimates with 95 % intervals, the
    Kalman trend, the baseline and the alarms (onset and its interval)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table, result, compared_keys = report.axis_series.get(
        axis, (report.estimates, report.monitor_result, ()))
    params = list(report.health[axis].get("parameters", {}))
    t0 = float(table.t_history[0])
    x = table.t_history - t0
    fig, axes = plt.subplots(max(1, len(params)), 1, figsize=(9, 2.6 * max(1, len(params))),
                             sharex=True, squeeze=False)
    n_base = int(np.count_nonzero(table.baseline))
    starts = [float(r.t_first + report.offsets[k]) - t0 for k, r in enumerate(report.runs)]
    colors = {"break": "tab:red", "wear": "tab:orange", "change": "tab:brown"}
    for ax, parameter in zip(axes[:, 0], params, strict=False):
        key = f"{parameter}_{axis}"
        c = result.keys.index(key)
        value, std = channel_series(table, parameter, axis)
        ok = np.asarray(result.valid[:, c], dtype=bool)
        compared = key in compared_keys
        unit = report.trends[axis].get(parameter, {}).get("unit") or ""
        ax.errorbar(x[ok], value[ok], yerr=1.96 * np.nan_to_num(std[ok], posinf=0.0),
                    fmt=".", ms=3, lw=0.6, color="tab:blue",
                    label=("estimate - its phase's reference + its mean, +/- 95 %"
                           if compared else "estimate +/- 95 %"))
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
        ax.set_ylabel(f"{parameter} [{unit}]" + ("\nphase by phase" if compared else ""))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best", ncol=3)
    status = report.health[axis]["status"]
    longer = {"longer_baseline": " from a longer baseline",
              "before_step": " from the baseline before a step"}.get(
        str(report.health[axis].get("decided_by")), "")
    axes[0, 0].set_title(f"axis {axis}: {status}{longer} ({len(report.runs)} run(s), "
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
    "REPORT_FILES",
    "AnalysisReport",
    "EstimateTable",
    "channel_series",
    "plot_trends",
    "write_report",
]
