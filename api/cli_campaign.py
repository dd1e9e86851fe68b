"""The ``torquewatch campaign`` subcommand: fault-injection campaigns (api.campaign).

``add_parser(subparsers)`` registers the subcommand on the main parser of
:mod:`api.cli`; :func:`main` runs it alone (for tests and scripts). The numbers come
from :func:`api.campaign.run_campaign` (``[campaign] mode = "closed_loop"``, the
default: the adaptive controller's estimates, monitored) or from
:func:`api.campaign_recordings.run_recordings_campaign` (``mode = "recordings"``: the
test set of single recordings, each scored through ``analyze``); ``--mode`` picks the
built-in campaign of a mode when no file is given. This module parses, shows progress
(tqdm on stderr), writes the output folder and formats the terminal summary or the
``--json`` document (the campaign summary, plus ``files`` and ``elapsed_s``).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping
from dataclasses import replace

DEFAULT_OUT = "torquewatch-out/campaign"


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``campaign`` on `subparsers` (the main parser's ``add_subparsers()``)."""
    p = subparsers.add_parser(
        "campaign",
        help="fault-injection campaign: detection rate, false alarms per hour, delays, "
             "break/wear confusion, determination",
        description=(
            "Simulate healthy runs and runs with steps (breaks) and ramps (wear) of the "
            "Coulomb, viscous and periodic-disturbance parameters of every axis, monitor "
            "the estimates, and score the alarms against the injected faults."
        ),
    )
    p.add_argument("config", nargs="?", metavar="CONFIG.toml",
                   help="campaign file (default: the built-in default campaign)")
    p.add_argument("--quick", action="store_true",
                   help="the built-in quick campaign (closed loop: 20 runs, about 40 s; "
                        "recordings: 3 recordings; not with CONFIG)")
    p.add_argument("--mode", choices=("closed_loop", "recordings"), default=None,
                   help="without CONFIG.toml: the built-in campaign of this mode (default "
                        "closed_loop); with it, must agree with its [campaign] mode")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: usable cores; the result does not "
                        "depend on it)")
    p.add_argument("--seed", type=int, default=None, help="campaign seed (overrides the file's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--fresh", action="store_true",
                   help="recordings mode: simulate the set again even when --out holds it "
                        "(default: reuse it and only analyse again)")
    p.set_defaults(func=cmd_campaign)
    return p


def cmd_campaign(args: argparse.Namespace) -> int:
    """Run the campaign for parsed arguments; returns the exit code."""
    from tqdm import tqdm

    from .campaign import (
        default_campaign,
        load_campaign,
        quick_campaign,
        run_campaign,
        write_campaign,
    )

    if args.quick and args.config:
        msg = "give either CONFIG.toml or --quick, not both"
        raise ValueError(msg)
    if args.workers is not None and args.workers < 1:
        msg = f"--workers must be >= 1, got {args.workers}"
        raise ValueError(msg)
    mode = args.mode or "closed_loop"
    data = None
    if args.config:
        from ._toml import load_toml
        from .campaign import campaign_mode

        data = load_toml(args.config)
        mode = campaign_mode(data, where=str(args.config))
        if args.mode is not None and args.mode != mode:
            msg = f"--mode {args.mode} disagrees with {args.config}: [campaign] mode = {mode!r}"
            raise ValueError(msg)
    if mode == "recordings":
        return _cmd_recordings(args, data)
    spec = load_campaign(args.config) if args.config else (
        quick_campaign() if args.quick else default_campaign())
    if args.seed is not None:
        spec = replace(spec, scenario=replace(spec.scenario, seed=args.seed))
    started = time.perf_counter()
    show = not args.json and not args.quiet
    if show:
        n = spec.n_test_runs + spec.batches * spec.reference_runs
        print(f"Campaign: {len(spec.cases())} scenarios, {n} simulated runs of "
              f"{spec.scenario.duration:g} s in {spec.batches} batches ...", file=sys.stderr)
    # disable=None: no bar when stderr is not a terminal (logs, pipes, captured output)
    bar = tqdm(total=1, desc="campaign", unit="step", disable=None if show else True,
               file=sys.stderr, leave=False,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]")

    def progress(done: float, total: float) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        result = run_campaign(spec, workers=args.workers, progress=progress)
    finally:
        bar.close()
    files = write_campaign(result, args.out, plots=not args.no_plots)
    elapsed = time.perf_counter() - started
    if args.json:
        from ._json import dumps

        doc = {**result.summary, "files": [str(f) for f in files], "elapsed_s": elapsed}
        print(dumps(doc))
    else:
        print(summary_text(result.summary))
        print("Results: " + ", ".join(str(f) for f in files))
        print(f"({elapsed:.1f} s)")
    return 0


def _cmd_recordings(args: argparse.Namespace, data: Mapping[str, object] | None) -> int:
    """The recordings campaign (api.campaign_recordings) for parsed arguments."""
    from tqdm import tqdm

    from .campaign_recordings import (
        RecordingCampaignSpec,
        recordings_campaign_from_mapping,
        recordings_summary_text,
        run_recordings_campaign,
    )

    if data is not None:
        spec = recordings_campaign_from_mapping(data, where=str(args.config))
    else:
        spec = RecordingCampaignSpec(quick=bool(args.quick))
    if args.seed is not None:
        spec = replace(spec, seed=args.seed)
    started = time.perf_counter()
    show = not args.json and not args.quiet
    if show:
        print(f"Recordings campaign: {len(spec.cases())} recordings, each analysed by "
              "analyze ...", file=sys.stderr)
    bar = tqdm(total=1, desc="recordings", unit="rec", disable=None if show else True,
               file=sys.stderr, leave=False,
               bar_format="{desc}: {n:.0f}/{total:.0f}|{bar}| [{elapsed}<{remaining}]")

    def progress(done: float, total: float) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        result = run_recordings_campaign(spec, args.out, workers=args.workers,
                                         reuse=not args.fresh, plots=not args.no_plots,
                                         progress=progress)
    finally:
        bar.close()
    elapsed = time.perf_counter() - started
    if args.json:
        from ._json import dumps

        doc = {**result.summary, "files": [str(f) for f in result.files], "elapsed_s": elapsed}
        print(dumps(doc))
    else:
        print(recordings_summary_text(result.summary))
        print("Results: " + ", ".join(str(f) for f in result.files))
        print(f"({elapsed:.1f} s)")
    return 0


def _pct(x: object) -> str:
    return "n/a" if x is None else f"{100.0 * float(x):.1f} %"


def _rate(x: object) -> str:
    return "n/a" if x is None else f"{float(x):.3g}"


def _sec(x: object) -> str:
    return "n/a" if x is None else f"{float(x):.2f} s"


def summary_text(summary: Mapping[str, object]) -> str:
    """The terminal table of a campaign summary (:func:`api.campaign.summarize`)."""
    c = summary["campaign"]
    mon = summary["monitor"]
    base = summary["baseline"]
    fa = summary["false_alarms"]
    lines = [
        f"Campaign: {c['runs']} scored runs ({c['healthy_runs']} healthy, {c['fault_runs']} "
        f"faulted in {c['scenarios'] - (1 if c['healthy_runs'] else 0)} fault scenarios), "
        f"{c['duration']:g} s each, monitored from {c['monitor_from']:g} s; seed {c['seed']}.",
        f"Monitor: bins of {mon['sample_period']:g} s, one false alarm per "
        f"{mon['false_alarm_hours']:g} h stated, smallest change {100 * mon['min_change']:g} %.",
        f"Baseline: per batch, {base['runs_per_batch']} healthy reference runs pooled "
        f"({base['minutes_per_batch']:.1f} min) x {c['batches']} batches.",
        "",
        f"{'scenario':28s} {'runs':>5s} {'detected':>9s} {'median delay':>13s} {'kind ok':>8s}",
    ]
    for name, s in summary["detection_rate"].items():
        delay = "-" if s["median_delay"] is None else f"{s['median_delay']:.2f} s"
        lines.append(f"{name:28s} {s['n']:5d} {_pct(s['rate']):>9s} {delay:>13s} "
                     f"{_pct(s['kind_correct']):>8s}")
    lines.append("(healthy: 'detected' is the share of runs with a false alarm)")
    lines.append("")
    lines.append(
        f"False alarms on healthy runs: {fa['count']} in {fa['exposure_hours']:.2f} h of exposure "
        f"({fa['healthy_runs']} runs) = {_rate(fa['per_hour'])} /h (stated "
        f"{fa['stated_per_hour']:.3g} /h; 95 % upper bound {_rate(fa['upper_95_per_hour'])} /h); "
        f"before the onset of faulted runs: {fa['pre_onset']['count']} in "
        f"{fa['pre_onset']['exposure_hours']:.2f} h"
    )
    after = fa.get("after_onset")
    if after is not None:
        lines.append(
            f"Extra alarms after the onset (besides the one that determines the fault; counted "
            f"as false alarms): {after['count']} in {after['runs_with_extra']} of "
            f"{after['fault_runs']} faulted runs"
        )
    d = summary["delay"]
    bk = d["by_kind"]
    lines.append(
        f"Detection delay (n = {d['n']}): median {_sec(d['median'])}, 90th percentile "
        f"{_sec(d['p90'])}; breaks {_sec(bk['break']['median'])} / {_sec(bk['break']['p90'])}, "
        f"wear {_sec(bk['wear']['median'])} / {_sec(bk['wear']['p90'])}"
    )
    o = summary["onset_error"]
    ok = o["by_kind"]
    lines.append(
        f"Onset-time error (estimate - true): median {_sec(o['median'])}, |error| median "
        f"{_sec(o['abs']['median'])}, 90th percentile {_sec(o['abs']['p90'])}; |error| breaks "
        f"{_sec(ok['break']['median'])} / {_sec(ok['break']['p90'])}, wear "
        f"{_sec(ok['wear']['median'])} / {_sec(ok['wear']['p90'])}"
    )
    lines.append("Confusion matrix (rows: true, columns: detected):")
    conf = summary["confusion"]
    classes = list(conf)
    detected = list(next(iter(conf.values()))) if conf else []
    lines.append("          " + "".join(f"{k:>8s}" for k in detected))
    for t in classes:
        lines.append(f"  {t:8s}" + "".join(f"{conf[t][p]:8d}" for p in detected))
    cl = summary["classification"]
    lines.append(f"Classification accuracy (break / wear / none): {_pct(cl['accuracy'])} of "
                 f"{cl['n']} runs; ramps too fast to tell from a step (counted as either): "
                 f"{cl['either']}")
    det = summary["determination"]
    lines.append(
        f"Correct determination (axis and parameter) of detected faults: {_pct(det['rate'])} "
        f"of {det['n']} (axis {_pct(det['axis'])}, parameter {_pct(det['parameter'])}; "
        f"by the first alarm instead: {_pct(det['first_alarm_rate'])})"
    )
    for w in summary.get("warnings", []):
        lines.append(f"warning: {w}")
    return "\n".join(lines)


__all__ = ["DEFAULT_OUT", "add_parser", "cmd_campaign", "summary_text"]
