"""PNG figures of a campaign (matplotlib, Agg backend): traces, delays, confusion matrix.

* :func:`plot_traces`: example runs (healthy, a break, wear, ...), the monitored
  channels of the faulted axis as the monitor saw them (bin means), the baseline mean,
  the true onset and the alarms (announced at the closing of their bin; the estimated
  onset as a dotted line).
* :func:`plot_delays`: detection delay [s] per scenario group (kind, parameter, size;
  both axes pooled), as box plots.
* :func:`plot_confusion`: the break / wear / none confusion matrix (counts and row
  percentages).
* :func:`plot_recordings`: the recordings campaign (mode = "recordings") by recording
  length, one panel per part: the share of faulted recordings named right, of all
  recordings answered "not enough data", and of healthy recordings with an alarm.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from monitor import channel_values, monitored_channels  # noqa: E402

from .campaign import CLASSES, DETECTED, CampaignResult  # noqa: E402
from .plots import save_figure  # noqa: E402

_KIND_COLOR = {"break": "tab:red", "wear": "tab:orange"}
# Example rows of traces.png, in order: (kind, parameter); the size is the median one.
_EXAMPLES = (("healthy", None), ("step", "coulomb"), ("ramp", "viscous"), ("step", "periodic"),
             ("ramp", "coulomb"), ("step", "viscous"), ("ramp", "periodic"))


def example_runs(result: CampaignResult, n: int) -> list[int]:
    """Up to `n` runs to show: the first run of each example kind, at the median size."""
    out: list[int] = []
    for kind, parameter in _EXAMPLES:
        cands = [p for p in result.plans
                 if p.case.kind == kind and (parameter is None or p.case.parameter == parameter)]
        if not cands:
            continue
        sizes = sorted({p.case.size for p in cands})
        size = sizes[len(sizes) // 2]
        out.append(next(p.run for p in cands if p.case.size == size))
        if len(out) >= n:
            break
    return out


def plot_traces(result: CampaignResult, path: Path, runs: list[int] | None = None) -> Path:
    """Estimate traces of example runs with their alarms (one row per run).

    Parameters
    ----------
    result : CampaignResult
    path : Path
        PNG to write.
    runs : list of int, optional
        Runs to show (default :func:`example_runs` with ``spec.plot_runs``).
    """
    runs = example_runs(result, max(1, result.spec.plot_runs)) if runs is None else runs
    est = result.estimates
    channels = monitored_channels(est.labels, result.spec.monitor.parameters)
    params = list(dict.fromkeys(c.parameter for c in channels))
    fig, axes = plt.subplots(len(runs), len(params), figsize=(4.2 * len(params), 2.4 * len(runs)),
                             squeeze=False, sharex=True)
    for i, run in enumerate(runs):
        plan = result.plans[run]
        row = result.rows[run]
        axis = plan.case.axis or est.labels[0].rsplit("_", 1)[-1]
        values = channel_values(channels, est.theta[run])
        base = result.baselines[plan.batch]["channels"]
        for j, parameter in enumerate(params):
            ax = axes[i, j]
            c = next((k for k, ch in enumerate(channels)
                      if ch.parameter == parameter and ch.axis == axis), None)
            if c is None:
                ax.set_visible(False)
                continue
            key = channels[c].key
            ax.plot(est.t, values[:, c], lw=1.0, color="tab:blue")
            if key in base:
                ax.axhline(base[key]["mean"], color="0.5", lw=0.8, ls="--")
            if np.isfinite(plan.onset):
                ax.axvline(plan.onset, color="k", lw=0.8, ls="--")
            for a in result.alarms[run]:
                if (a["axis"], a["parameter"]) != (axis, parameter):
                    continue
                color = _KIND_COLOR.get(str(a["kind"]), "tab:purple")
                ax.axvline(a["detected_at"], color=color, lw=1.2)
                if a.get("onset") is not None:
                    ax.axvline(a["onset"], color=color, lw=0.8, ls=":")
                ax.text(a["detected_at"], ax.get_ylim()[1], f" {a['kind']}", color=color,
                        va="top", fontsize=7)
            ax.set_title(f"{key}" + ("" if j else f"  ({plan.case.name})"), fontsize=8)
            if j == 0:
                outcome = row["detected_kind"] if plan.case.kind != "healthy" else (
                    f"{row['false_alarms']} false alarm(s)")
                ax.set_ylabel(f"run {run}\n{outcome}", fontsize=8)
            if i == len(runs) - 1:
                ax.set_xlabel("t [s]")
    fig.suptitle("Monitored estimates (bin means), baseline mean (grey), true onset (black), "
                 "alarms (red break, orange wear; dotted: estimated onset)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_delays(result: CampaignResult, path: Path) -> Path:
    """Detection delays [s] per kind, parameter and size (both axes pooled)."""
    rows = [r for r in result.rows if r["kind"] != "none"]
    kinds = [k for k in ("break", "wear") if any(r["kind"] == k for r in rows)] or ["break"]
    fig, axes = plt.subplots(1, len(kinds), figsize=(6.5 * len(kinds), 3.6), squeeze=False)
    for ax, kind in zip(axes[0], kinds, strict=True):
        groups: dict[tuple[str, float], list[float]] = {}
        for r in rows:
            if r["kind"] != kind:
                continue
            groups.setdefault((str(r["parameter"]), float(r["size"])), [])
            if r["detected"]:
                groups[(str(r["parameter"]), float(r["size"]))].append(float(r["delay"]))
        keys = sorted(groups)
        data = [groups[k] or [np.nan] for k in keys]
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(keys) + 1))
        ax.set_xticklabels([f"{p}\n{100 * s:+.0f} %" for p, s in keys], fontsize=7)
        ax.set_ylabel("detection delay [s]")
        label = "steps (break)" if kind == "break" else "ramps (wear), size per ramp_duration"
        ax.set_title(label, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_confusion(result: CampaignResult, path: Path) -> Path:
    """The break / wear / none confusion matrix (rows: true kind; columns: detected)."""
    conf = result.summary["confusion"]
    m = np.array([[conf[t].get(p, 0) for p in DETECTED] for t in CLASSES], dtype=float)
    share = m / np.maximum(m.sum(axis=1, keepdims=True), 1.0)
    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    ax.imshow(share, cmap="Blues", vmin=0.0, vmax=1.0)
    for i in range(len(CLASSES)):
        for j in range(len(DETECTED)):
            ax.text(j, i, f"{int(m[i, j])}\n{100 * share[i, j]:.1f} %", ha="center", va="center",
                    color="white" if share[i, j] > 0.6 else "black", fontsize=8)
    ax.set_xticks(range(len(DETECTED)))
    ax.set_xticklabels(DETECTED)
    ax.set_yticks(range(len(CLASSES)))
    ax.set_yticklabels(CLASSES)
    ax.set_xlabel("detected")
    ax.set_ylabel("true")
    acc = result.summary["classification"]["accuracy"]
    ax.set_title(f"break / wear / none (accuracy {100 * acc:.1f} %)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


__all__ = ["example_runs", "plot_confusion", "plot_delays", "plot_traces"]


def plot_recordings(summary: dict, path: Path) -> Path:
    """Right / not-enough-data / false-alarm shares by recording length, per part."""
    parts = summary["parts"]
    fig, axes = plt.subplots(1, len(parts), figsize=(5.5 * len(parts), 3.8), squeeze=False,
                             sharey=True)
    for ax, (part, s) in zip(axes[0], parts.items(), strict=True):
        by = s["by"]["duration"]
        durations = [float(k.split()[0]) for k in by]
        right = [np.nan if b["right"] is None else 100.0 * b["right"] for b in by.values()]
        nodata = [100.0 * b["not_enough_data"] / b["n"] for b in by.values()]
        false = [np.nan if not b["healthy"] else 100.0 * b["healthy_with_alarm"] / b["healthy"]
                 for b in by.values()]
        ax.plot(durations, right, "o-", color="tab:green", label="faulted: named right")
        ax.plot(durations, nodata, "s--", color="tab:gray", label='all: "not enough data"')
        ax.plot(durations, false, "^:", color="tab:red", label="healthy: with an alarm")
        ax.axhline(95.0, color="tab:green", lw=0.6, alpha=0.5)
        ax.set_title(f"part {part} ({s['all']['n']} recordings)")
        ax.set_xlabel("recording length [s]")
        ax.set_xticks(durations)
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("share [%]")
    axes[0][0].legend(loc="center right", fontsize=8)
    fig.suptitle("Single recordings analysed at analyze's defaults (right: kind, axis, "
                 "parameter, onset within 3 s / 15 s)", fontsize=9)
    return save_figure(fig, path)
