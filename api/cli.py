"""The ``torquewatch`` command: demo, simulate (and the commands of later modules).

``main(argv)`` returns an exit code so that tests can call it; bad input (a
ValueError from any layer) prints one clear line and returns 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from ._json import dumps


def print_json(doc: object) -> None:
    """Print `doc` as strict JSON on stdout (numpy values, paths and NaN converted)."""
    print(dumps(doc))


def _progress_bar(desc: str, total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(
        total=total, desc=desc, unit="step", disable=not enabled, file=sys.stderr, leave=False
    )


# -- demo ---------------------------------------------------------------------------------
def _cmd_demo(args: argparse.Namespace) -> int:
    from .service import run_demo

    started = time.perf_counter()
    show = not args.json and not args.quiet
    if show:
        print(
            "Reproducing de Jager (1994), Figs. 2-4, on the simulated XY-table ...", file=sys.stderr
        )

    def done(name: str) -> None:
        if show:
            print(f"  {name} done ({time.perf_counter() - started:.1f} s)", file=sys.stderr)

    report = run_demo(None if args.no_plots else args.out, workers=args.workers, on_done=done)
    if args.json:
        print_json(report.summary)
        return 0
    s2, s3, s4 = (report.summary[k] for k in ("fig2", "fig3", "fig4"))
    lines = [
        "",
        "Fig. 2  circle tracking, start at 80 % of nominal parameters (y axis, last 25 %)",
        f"        RMS error without adaptation   {s2['rms_without'] * 1e3:10.4f} mm",
        f"        RMS error with adaptation      {s2['rms_with'] * 1e3:10.4f} mm"
        f"   (ratio {s2['ratio']:.1f})",
        "Fig. 3  estimates from zero on the realistic plant",
        f"        RMS error with adaptation      {s3['rms_with'] * 1e3:10.4f} mm",
        "        relative error at the end      "
        + ", ".join(f"{k} {v:+.1%}" for k, v in s3["param_error_final"].items()),
        "        friction curve error           "
        + ", ".join(f"{k} {v:.1%}" for k, v in s3["friction_curve_error"].items()),
        f"Fig. 4  y Coulomb friction x{s4['factor']:g} at t = {s4['t_fault']:g} s"
        " (bearing failure)",
        "        true Coulomb before / after    "
        f"{s4['coulomb_true_before']:.3f} / {s4['coulomb_true_after']:.3f} N",
        "        estimate before / after        "
        f"{s4['coulomb_hat_before']:.3f} / {s4['coulomb_hat_after']:.3f} N",
        f"        settles within 10 % after      {s4['settle_s']:.2f} s",
        f"        peak error after / before      {s4['error_peak_ratio']:.1f}",
    ]
    if report.plots:
        lines.append("Plots: " + ", ".join(str(p) for p in report.plots))
    lines.append(f"({time.perf_counter() - started:.1f} s)")
    print("\n".join(lines))
    return 0


# -- simulate -----------------------------------------------------------------------------
def _cmd_simulate(args: argparse.Namespace) -> int:
    from plant.faults import load_faults

    from .scenario import Scenario, load_scenario
    from .service import run_simulation

    scenario = load_scenario(args.config) if args.config else Scenario()
    changes: dict[str, object] = {}
    if args.duration is not None:
        changes["duration"] = args.duration
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.faults:
        changes["faults"] = scenario.faults + load_faults(args.faults)
    if changes:
        from dataclasses import replace

        scenario = replace(scenario, **changes)
    n_steps = int(round(scenario.duration / scenario.dt))
    with _progress_bar("simulate", n_steps, not args.json and not args.quiet) as bar:
        last = [0]

        def progress(k: int, n: int) -> None:
            bar.update(k - last[0])
            last[0] = k

        report = run_simulation(scenario, recording=args.out, plot=args.plot, progress=progress)
    summary = dict(report.summary)
    summary["recording"] = str(report.recording) if report.recording else None
    if args.json:
        print_json(summary)
    else:
        rms = ", ".join(
            f"{a} {v * 1e3:.4f} mm" for a, v in summary["rms_error_last_quarter"].items()
        )
        print(
            f"simulated {summary['duration']:g} s ({summary['n_samples']} samples); "
            f"RMS error (last 25 %): {rms}"
        )
        if report.recording:
            print(f"recording: {report.recording}")
        if report.plot:
            print(f"plot: {report.plot}")
    return 0


#: Modules that register one subcommand each with ``add_parser(subparsers)``.
_SUBCOMMAND_MODULES: tuple[str, ...] = ("cli_campaign", "cli_analyze", "cli_serve", "cli_explain")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="torquewatch",
        description="Fault and wear detection from adaptively estimated friction and "
        "disturbance parameters.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="reproduce the paper's Figs. 2-4 on the simulated XY-table")
    p.add_argument("--out", default="torquewatch-out/demo", help="folder for the PNG plots")
    p.add_argument("--no-plots", action="store_true", help="do not write plots")
    p.add_argument(
        "--json", action="store_true", help="print the figures as JSON (keys fig2, fig3, fig4)"
    )
    p.add_argument("--workers", type=int, default=None, help="processes (default: usable cores)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("simulate", help="simulate one scenario and write its recording")
    p.add_argument(
        "config", nargs="?", help="scenario TOML (default: the paper's XY-table on the circle)"
    )
    p.add_argument("--out", help="recording to write (.csv or .parquet)")
    p.add_argument("--plot", help="PNG of the tracking error")
    p.add_argument("--faults", help="TOML file with [[fault]] tables, added to the scenario's")
    p.add_argument("--duration", type=float, help="simulated time [s]")
    p.add_argument("--seed", type=int, help="noise seed")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_simulate)

    import importlib

    for module in _SUBCOMMAND_MODULES:
        importlib.import_module(f"{__package__}.{module}").add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, FileNotFoundError) as exc:
        print(f"torquewatch {args.command}: error: {exc}", file=sys.stderr)
        return 2
