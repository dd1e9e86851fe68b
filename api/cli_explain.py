"""The ``torquewatch explain`` subcommand (api.discrepancy.explain).

``add_parser(subparsers)`` registers it on the main parser of :mod:`api.cli`. It only
parses, calls :func:`api.discrepancy.explain`, writes the report and plots and prints
the text report or the ``--json`` document.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_OUT = "torquewatch-out/explain"


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``explain`` on `subparsers` (the main parser's ``add_subparsers()``)."""
    p = subparsers.add_parser(
        "explain",
        help="locate and name what the model leaves out of recordings, and show the fit improve",
        description=(
            "Identify the model on the recordings, locate where its residual force is "
            "concentrated, name the missing physics from the catalog (stribeck, offset, "
            "periodic, position_friction, compliance, backlash, delay, coupling, drift, "
            "asymmetry, or unknown), model it and report the held-out fit before and after."
        ),
    )
    p.add_argument("paths", nargs="+", metavar="RECORDING",
                   help="recordings to fit (.csv, .parquet, EMPS or KUKA .mat, Schunk folders)")
    p.add_argument("--heldout", nargs="+", default=(), metavar="OTHER",
                   help="other recordings of the same machine to test the fits on "
                        "(default: held-out time blocks of the fitting data)")
    p.add_argument("--machine-config", metavar="MODEL.toml",
                   help="the axes' model and filters (default: built-in defaults)")
    p.add_argument("--axis", action="append", metavar="A",
                   help="explain only this axis (repeatable; default all)")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"report folder (default {DEFAULT_OUT})")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p.add_argument("--json", action="store_true", help="print the document as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="print nothing but the result")
    p.set_defaults(func=cmd_explain)
    return p


def cmd_explain(args: argparse.Namespace) -> int:
    """Run explain for parsed arguments; returns the exit code."""
    from ._json import dumps
    from .discrepancy import explain

    if not args.quiet and not args.json:
        print(f"explaining {len(args.paths)} path(s) ...", file=sys.stderr)
    result = explain(args.paths, heldout=args.heldout, machine_config=args.machine_config,
                     axes=args.axis)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "explain.json").write_text(dumps(result.document) + "\n", encoding="utf-8")
    (out / "explain.txt").write_text(result.report + "\n", encoding="utf-8")
    plots: tuple[Path, ...] = ()
    if not args.no_plots:
        from .discrepancy_plots import plot_explain

        plots = plot_explain(result.traces, result.document, out)
    if args.json:
        print(dumps(result.document))
        return 0
    print(result.report)
    if not args.quiet:
        print(f"Report: {out / 'explain.txt'}" + (f"; plots: {len(plots)} PNG in {out}"
                                                   if plots else ""))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run ``explain`` alone (for tests and scripts)."""
    parser = argparse.ArgumentParser(prog="torquewatch")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["explain", *(argv or [])])
    return args.func(args)
