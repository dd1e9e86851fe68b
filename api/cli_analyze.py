"""The ``torquewatch analyze`` subcommand: batch analysis of recordings (api.analysis).

``add_parser(subparsers)`` registers the subcommand on the main parser of
:mod:`api.cli`; :func:`main` runs it alone (for tests and scripts). The numbers come
from :func:`api.analysis.analyze`; this module only parses, shows progress (tqdm on
stderr) and formats the terminal summary or the ``--json`` document.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

DEFAULT_OUT = "torquewatch-out/analyze"

_ORDERING = {
    "unix_start_time": "by their UNIX start time",
    "date_column": "by their 'date' column",
    "run_column": "by their 'run' column",
    "file_name": "by file name",
}


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``analyze`` on `subparsers` (the main parser's ``add_subparsers()``)."""
    p = subparsers.add_parser(
        "analyze",
        help="identify recordings, monitor the history, report health, alarms and trends",
        description=(
            "Identify the model of every recording (and of windows within long ones), "
            "monitor the estimates across the history (runs ordered by time), and report "
            "per axis the health, the alarms with their determination and the trends."
        ),
    )
    p.add_argument(
        "paths", nargs="+", metavar="PATH",
        help="recordings (.csv, .parquet, EMPS or KUKA .mat, Schunk folders) or folders of them",
    )
    p.add_argument("--machine-config", metavar="MODEL.toml",
                   help="the axes' model and monitor settings (default: built-in defaults)")
    p.add_argument("--out", default=DEFAULT_OUT,
                   help=f"report folder (default {DEFAULT_OUT})")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: usable cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="identify the runs on a Dask distributed cluster (tcp://host:8786)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_analyze)
    return p


def cmd_analyze(args: argparse.Namespace) -> int:
    """Run the analysis for parsed arguments; returns the exit code."""
    from tqdm import tqdm

    from .analysis import analyze

    started = time.perf_counter()
    show = not args.json and not args.quiet
    # disable=None: no bar when stderr is not a terminal (logs, pipes, captured output)
    bar = tqdm(total=1, desc="analyze", unit="run", disable=None if show else True,
               file=sys.stderr,
               leave=False,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} runs "
                          "[{elapsed}<{remaining}]")

    def progress(done: float, total: float) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        report = analyze(
            args.paths,
            machine_config=args.machine_config,
            scheduler=args.scheduler,
            workers=args.workers,
            out_dir=args.out,
            plots=not args.no_plots,
            progress=progress,
        )
    except ImportError as exc:  # the optional Dask dependency
        print(f"torquewatch analyze: error: {exc}", file=sys.stderr)
        return 2
    finally:
        bar.close()
    if args.json:
        print(json.dumps(report.to_json_dict(), indent=2, allow_nan=False))
    else:
        print(summary_text(report))
        print(f"({time.perf_counter() - started:.1f} s)")
    return 0


def _num(x: object, unit: str = "", digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    text = f"{float(x):.{digits}g}"
    return f"{text} {unit}".rstrip()


def _pct(x: object) -> str:
    return "n/a" if x is None else f"{100.0 * float(x):+.1f} %"


def _time(x: object) -> str:
    return "n/a" if x is None else f"{float(x):.6g} s" if abs(float(x)) < 1e6 else f"{x:.1f} s"


#: How a status or alarm kind reads in the text report (the JSON keeps the name).
_READS = {"change": "CHANGE [break or wear, not yet told apart]"}


def _reads(kind: object) -> str:
    return _READS.get(str(kind), str(kind).upper())


def _interval(x: object) -> str:
    """' (lo-hi s)' of an onset interval, '' where it is missing or a point."""
    if not isinstance(x, Sequence) or len(x) != 2 or None in x:
        return ""
    lo, hi = (float(v) for v in x)
    return f" ({lo:.4g}-{hi:.4g} s)" if hi > lo else ""


def _alarm_lines(a: Mapping[str, object], unit: str) -> list[str]:
    lines = [
        f"  ALARM {a['parameter']}: {_reads(a['kind'])} ({a['direction']}), onset "
        f"t = {_time(a['onset'])}{_interval(a.get('onset_interval'))} in "
        f"{Path(str(a['run'])).name}, "
        f"{_num(a['value_before'], unit)} -> {_num(a['value_after'], unit)} "
        f"({_pct(a.get('relative_change'))} from baseline), {a['status']}"
    ]
    if a.get("onset_dated") is False:
        lines.append(f"        onset not dated: {a.get('onset_note')}")
    if a.get("slope") is not None:
        lines.append(f"        slope {_num(a['slope'], unit + ' per s' if unit else 'per s')}")
    causes = ", ".join(str(c) for c in a.get("causes") or ())
    lines.append(f"        part: {a['part']}" + (f"; likely causes: {causes}" if causes else ""))
    life = a.get("remaining_life")
    if isinstance(life, Mapping) and life.get("limit") is not None:
        lo, hi = life.get("low"), life.get("high")
        lines.append(
            f"        remaining life to {_num(life['limit'], unit)}: {_num(life.get('value'), 's')}"
            f" [{_num(lo, 's')}, {'inf' if hi is None else _num(hi, 's')}]"
        )
    return lines


def _own_baselines(health: Mapping[str, Mapping], chosen: Mapping[str, object]) -> list[str]:
    """Lines for the axes judged from another baseline than the one above (the default
    baseline could not decide them: ``decided_by`` in their health)."""
    lines = []
    before = chosen.get("before_step") or {}
    longer = chosen.get("longer_baseline") or {}
    for axis, h in health.items():
        by = h.get("decided_by")
        if by == "before_step" and axis in before:
            b = before[axis]
            lines.append(f"  axis {axis} is judged from its own baseline: the "
                         f"{b['duration']:.3g} s before the step at t = {_time(b['t_step'])} "
                         f"({b.get('n_estimates')} estimates, windows of "
                         f"{b.get('window'):.3g} s)")
        elif by == "longer_baseline" and longer:
            lines.append(f"  axis {axis} is judged from a longer baseline compared phase by "
                         f"phase: {longer['n_estimates']} estimates, until "
                         f"t = {_time(longer['t_end'])}")
    return lines


def summary_text(report: object) -> str:
    """The readable terminal summary of an :class:`~api.analysis_report.AnalysisReport`."""
    doc = report.to_json_dict()
    hist = doc["history"]
    base = hist["baseline"]
    runs = doc["runs"]
    axes = doc["model"]["axes"]
    window = doc["settings"]["identification"]["window"]
    step = doc["settings"]["identification"].get("window_step")
    every = "" if step is None or step == window else f", one every {step:.3g} s"
    lines = [
        f"Analysed {hist['n_runs']} recording(s) of axes {', '.join(axes)}: "
        f"{hist['n_estimates']} estimates (windows of {window:g} s{every}), ordered "
        f"{_ORDERING.get(hist['ordering'], hist['ordering'])}.",
    ]
    chosen = doc["settings"].get("chosen") or {}
    if chosen.get("window", {}).get("reason"):
        lines.append(f"Window {window:.3g} s: {chosen['window']['reason']}.")
    first, last = Path(base["runs"][0]).name, Path(base["run_end"]).name
    span = first if first == last else f"{first} .. {last}"
    lines.append(f"Baseline: the first {base['n_estimates']} estimates ({span}, until "
                 f"t = {_time(base['t_end'])}).")
    if base.get("uncalibrated"):
        for key, why in base["uncalibrated"].items():
            lines.append(f"  not calibrated: {key}: {why}")
    lines += _own_baselines(doc["health"], chosen)
    lines.append("")
    trends = doc["trends"]
    for axis, health in doc["health"].items():
        lines.append(f"axis {axis}: {_reads(health['status'])}"
                     + (f" ({health['reason']})" if health.get("reason") else ""))
        mc = health.get("model_check") or {}
        if mc and not mc.get("fits", True):
            lines.append(f"  model check: relative force error {mc['relative_error']:.3f}, "
                         f"structured {mc['structured_error']:.3f}; {mc.get('advice', '')}")
        if health.get("t_trusted") is not None:
            lines.append(f"  latest trusted estimate at t = {_time(health['t_trusted'])}"
                         + (" (stale)" if health.get("stale") else ""))
        for parameter, ph in health.get("parameters", {}).items():
            tr = trends.get(axis, {}).get(parameter, {})
            unit = tr.get("unit") or ""
            lines.append(
                f"  {parameter:12s} {ph['kind']:24s} level {_num(ph.get('level'), unit)}, "
                f"baseline {_num(ph.get('baseline'), unit)} ({_pct(tr.get('relative_change'))})"
            )
            u = ph.get("unconfirmed")
            if u:
                lines.append(f"        the last estimate (t = {_time(u['t'])}) is "
                             f"{_num(u['change'], unit)} off the baseline, alone: no alarm, "
                             "nothing later confirms it")
        for tr_ in health.get("transients") or ():
            unit = trends.get(axis, {}).get(tr_["parameter"], {}).get("unit") or ""
            lines.append(f"  transient {tr_['parameter']}: {_num(tr_['magnitude'], unit)} at "
                         f"t = {_time(tr_['onset'])}, back at the baseline from "
                         f"t = {_time(tr_['cleared_at'])} (lasted {tr_['lasted']:.3g} s, "
                         f"then {tr_['stayed_cleared']:.3g} s at the baseline): no fault")
        for a in doc["alarms"]:
            if a["axis"] == axis:
                unit = trends.get(axis, {}).get(a["parameter"], {}).get("unit") or ""
                lines += _alarm_lines(a, unit)
    if not doc["alarms"]:
        lines.append("No alarms.")
    lines.append("")
    worst = max(runs, key=lambda r: r["relative_error"] or 0.0)
    lines.append(f"Runs: {len(runs)}, relative force error of the batch fits up to "
                 f"{100 * (worst['relative_error'] or 0.0):.2f} % ({Path(worst['source']).name})")
    skipped = doc.get("skipped_runs") or []
    if skipped:
        names = ", ".join(Path(r["source"]).name for r in skipped[:5])
        more = f" and {len(skipped) - 5} more" if len(skipped) > 5 else ""
        lines.append(f"Skipped {len(skipped)} recording(s) too short to identify: {names}{more} "
                     "(reasons in report.json)")
    for w in doc["warnings"]:
        if not w.startswith("skipped "):
            lines.append(f"warning: {w}")
    if doc["files"]:
        folder = Path(doc["files"][0]).parent
        lines.append(f"Report: {folder} (" + ", ".join(Path(f).name for f in doc["files"]) + ")")
    return "\n".join(lines)


__all__ = ["DEFAULT_OUT", "add_parser", "cmd_analyze", "summary_text"]
