"""Benchmark of the whole batch analysis (``torquewatch analyze``) at scale.

Prints measured figures only (no assertions):

1. One long recording: `--hours` (default 1 h) at 1 kHz with 2 axes (3.6 million rows:
   t, q, v, f per axis), the force of the cartesian model (inertia, Coulomb, viscous
   friction per axis) plus 0.5 N noise on a 1 um encoder, with the Coulomb friction of
   y raised by 50 % from 1 s after the middle of the record (inside a 5-s window, not
   on a window boundary). Written to a temporary Parquet
   (or `--format csv`) file in pieces, then analysed `--repeats` times (default 3),
   each in a fresh process, exactly as the CLI does: found, probed, read in chunks
   (plant.recording.iter_recording), identified (excitation reference pass, then
   batch + 5-s windows), monitored (monitor.replay_monitor), reported (report folder
   with JSON, CSV, Parquet and the PNG plots). Reported: wall time (median), rows per
   second, peak resident memory of the analysing process (``ru_maxrss`` of the child,
   interpreter and libraries included, plus its worker processes if any) and, from one
   more run under tracemalloc, the peak of the traced Python allocations; and what the
   analysis found (status, alarm, onset error).
2. Many recordings (`--runs`, default 8, of `--run-minutes` each, default 5 min):
   wall time with 1 worker process and with the usable cores, to show the local
   parallel speed-up (the results are identical; the tests check that).

Run: ``python bench/bench_analyze.py`` (``--hours 0.1 --repeats 1`` for a quick look).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from api.analysis import analyze  # noqa: E402

DT = 1e-3  # [s]
# per axis: inertia [kg], Coulomb [N], viscous [N s/m]
THETA = {"x": (20.0, 8.0, 30.0), "y": (8.0, 4.0, 15.0)}
STEP_FACTOR = 1.5  # Coulomb of y from the middle of the long record


def synthesize(path: Path, seconds: float, *, seed: int, step_at: float | None,
               rows_per_piece: int = 360_000) -> int:
    """Write a 2-axis recording of `seconds` in pieces (flat memory); rows written."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    n = round(seconds / DT)
    rng = np.random.default_rng(seed)
    w = 2.0 * np.pi * np.array([0.23, 0.61, 1.17, 1.9])
    phase = rng.uniform(0.0, 2.0 * np.pi, (2, w.size))
    amp = 0.1 / w.size
    units = {"t": "s", "q_x": "m", "v_x": "m/s", "f_x": "N", "q_y": "m", "v_y": "m/s",
             "f_y": "N"}
    csv = path.suffix == ".csv"
    writer = None
    try:
        for k0 in range(0, n, rows_per_piece):
            k = np.arange(k0, min(n, k0 + rows_per_piece))
            t = k * DT
            arg = t[:, None, None] * w + phase
            q = np.sum(amp * np.sin(arg), -1)
            dq = np.sum(amp * w * np.cos(arg), -1)
            ddq = -np.sum(amp * w * w * np.sin(arg), -1)
            cols = {"t": t}
            for i, a in enumerate(("x", "y")):
                m, fc, fv = THETA[a]
                if a == "y" and step_at is not None:
                    fc = np.where(t >= step_at, STEP_FACTOR * fc, fc)
                f = m * ddq[:, i] + fc * np.tanh(dq[:, i] / 1e-3) + fv * dq[:, i]
                f = f + rng.normal(0.0, 0.5, t.size)
                q_meas = np.round(q[:, i] / 1e-6) * 1e-6
                cols |= {f"q_{a}": q_meas, f"v_{a}": dq[:, i], f"f_{a}": f}
            if csv:
                frame = pd.DataFrame(cols)
                with path.open("a" if k0 else "w") as fh:
                    if not k0:
                        fh.write("# units: " + "; ".join(f"{c}={u}" for c, u in units.items())
                                 + "\n")
                    frame.to_csv(fh, index=False, header=not k0, lineterminator="\n")
                continue
            table = pa.table(cols)
            if writer is None:
                meta = {b"PANDAS_ATTRS": json.dumps({"units": units}).encode()}
                writer = pq.ParquetWriter(path, table.schema.with_metadata(meta))
            writer.write_table(table)
    finally:
        if writer is not None:
            writer.close()
    return n


def _peak_rss_mb() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(own, kids) / 1024.0  # Linux: KiB


def measure(paths: list[Path], out: Path, workers: int | None) -> dict[str, object]:
    """One analysis as the CLI runs it; figures of this process."""
    t0 = time.perf_counter()
    report = analyze(paths, out_dir=out, workers=workers)
    wall = time.perf_counter() - t0
    doc = report.to_json_dict()
    alarm = next((a for a in doc["alarms"] if a["axis"] == "y"), None)
    return {
        "wall": wall,
        "rows": int(sum(r["n_samples"] for r in doc["runs"])),
        "estimates": doc["history"]["n_estimates"],
        "maxrss_mb": _peak_rss_mb(),
        "status": {a: h["status"] for a, h in doc["health"].items()},
        "alarm": None if alarm is None else {k: alarm[k] for k in (
            "axis", "parameter", "kind", "onset", "magnitude")},
        "n_alarms": len(doc["alarms"]),
    }


def _child(paths: list[Path], out: Path, workers: int | None, traced: bool) -> dict:
    cmd = [sys.executable, __file__, "--measure", *map(str, paths), "--out", str(out)]
    if workers is not None:
        cmd += ["--workers", str(workers)]
    if traced:
        cmd.append("--traced")
    res = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0, help="long recording [h]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    parser.add_argument("--runs", type=int, default=8, help="recordings of the parallel part")
    parser.add_argument("--run-minutes", type=float, default=5.0)
    parser.add_argument("--measure", nargs="+", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--workers", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--traced", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.measure is not None:  # child process: one measured analysis
        if args.traced:
            tracemalloc.start()
        figures = measure(args.measure, args.out, args.workers)
        if args.traced:
            figures["traced_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
        print(json.dumps(figures))
        return 0

    cores = _cores()
    with tempfile.TemporaryDirectory(prefix="bench_analyze_") as tmp:
        tmp = Path(tmp)
        seconds = args.hours * 3600.0
        path = tmp / f"long.{args.format}"
        t0 = time.perf_counter()
        step_at = seconds / 2 + 1.0
        n = synthesize(path, seconds, seed=2024, step_at=step_at)
        size_mb = path.stat().st_size / 2**20
        print(f"long recording: {n:,} rows x 2 axes ({args.hours:g} h at 1 kHz), "
              f"{args.format} {size_mb:.0f} MB (written in {time.perf_counter() - t0:.1f} s); "
              f"Coulomb of y x{STEP_FACTOR:g} from t = {step_at:g} s; {cores} usable cores")
        runs = [_child([path], tmp / f"out{k}", None, traced=False) for k in range(args.repeats)]
        traced = _child([path], tmp / "out_traced", None, traced=True)
        walls = [r["wall"] for r in runs]
        med = statistics.median(walls)
        last = runs[-1]
        print(f"  wall time of analyze (find, read, identify, monitor, report; median of "
              f"{len(walls)}): {med:.2f} s [{', '.join(f'{w:.2f}' for w in walls)}]")
        print(f"  rows per second: {last['rows'] / med:,.0f}")
        print(f"  peak resident memory of the analysing process: "
              f"{max(r['maxrss_mb'] for r in runs):.0f} MB (ru_maxrss, interpreter and "
              "libraries included)")
        print(f"  peak traced allocations (tracemalloc run, {traced['wall']:.2f} s): "
              f"{traced['traced_peak_mb']:.0f} MB")
        alarm = last["alarm"]
        found = "no alarm on y" if alarm is None else (
            f"{alarm['kind']} of {alarm['parameter']}_{alarm['axis']}, onset error "
            f"{alarm['onset'] - step_at:+.2f} s, magnitude {alarm['magnitude']:.2f} N "
            f"(true {THETA['y'][1] * (STEP_FACTOR - 1):.2f} N)")
        print(f"  {last['estimates']} estimates; status {last['status']}; {found}; "
              f"{last['n_alarms']} alarm(s) in all")

        if args.runs > 0:
            paths = []
            for k in range(args.runs):
                p = tmp / "many" / f"run_{k:03d}.parquet"
                p.parent.mkdir(exist_ok=True)
                synthesize(p, args.run_minutes * 60.0, seed=k, step_at=None)
                paths.append(p)
            rows = args.runs * round(args.run_minutes * 60.0 / DT)
            print(f"\n{args.runs} recordings of {args.run_minutes:g} min ({rows:,} rows in all):")
            for workers in (1, cores):
                r = _child([tmp / "many"], tmp / f"many_out{workers}", workers, traced=False)
                print(f"  {workers} worker process(es): {r['wall']:.2f} s, "
                      f"{r['rows'] / r['wall']:,.0f} rows/s, peak RSS {r['maxrss_mb']:.0f} MB "
                      f"(largest of the process and its workers)")
                if workers == cores:
                    break
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
