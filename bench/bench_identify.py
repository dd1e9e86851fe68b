"""Benchmark of offline identification: EMPS figures and a 1-hour recording in chunks.

Prints measured figures only (no assertions):

1. EMPS (Janot, Gautier, Brunot 2019), when ../shared/data/real/emps exists: the
   IDIM-LS parameters [ddq, dq, sign(dq), 1] on DATA_EMPS and the relative force
   errors (estimation, and cross-test on DATA_EMPS_PULSES) next to the published ones.
2. A synthetic recording of `--hours` (default 1 h) at 1 kHz with 2 axes (3.6 million
   rows: t, q, v, f per axis, the merged model's force plus 0.5 N noise, 1 um encoder)
   written to a temporary Parquet file in row groups, then analysed `--repeats` times
   (default 3), each in a fresh process: read in chunks (plant.recording.iter_recording)
   and identified in one pass (estimator.identify.IdentificationStream: batch, 5-s
   windows, RLS trajectory with tau = 5 s every 0.1 s). Reported: wall time (median),
   rows per second, peak resident memory of the analysing process (ru_maxrss,
   interpreter and libraries included) and, from one more run under tracemalloc, the
   peak of the traced allocations.
3. The cost of leaving samples at rest out of the fit (FilterSettings.rest_speed): CPU
   time per sample of a stream fed in 1000-sample batches (the service's way; 10 min,
   2 axes, 0.3-s windows) with the default rest speed and with ``rest_speed = 0``,
   alternated, medians of `--repeats` each.

Run: ``python bench/bench_identify.py`` (``--hours 0.1`` for a quick look).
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

from estimator.identify import (  # noqa: E402
    FilterSettings,
    IdentificationStream,
    RegressorSpec,
    identify,
    relative_force_error,
)
from estimator.regressor import ModelStructure  # noqa: E402
from estimator.terms import OFFSET  # noqa: E402
from plant.datasets import read_emps  # noqa: E402
from plant.recording import iter_recording  # noqa: E402

REAL = ROOT.parent / "shared" / "data" / "real"
STRUCTURE = ModelStructure(axis_names=("x", "y"), spatial_frequency=(50.0, 50.0))
THETA = np.array([20.0, 5.0, 2.0, 30.0, 1.5, -0.8, 8.0, 4.0, 1.0, 15.0, 0.6, 0.4])
DT = 1e-3


def emps_figures() -> None:
    """Print the EMPS IDIM-LS figures next to the published ones."""
    folder = REAL / "emps"
    if not folder.is_dir():
        print(f"EMPS: data not found at {folder}, skipped")
        return
    est = read_emps(folder / "DATA_EMPS.mat")
    val = read_emps(folder / "DATA_EMPS_PULSES.mat")
    structure = ModelStructure(
        axis_names=("x",), spatial_frequency=(1.0,), periodic=False, v_eps=1e-4
    )
    spec = RegressorSpec(
        structure=structure, labels=("inertia_x", "coulomb_x", "viscous_x"), terms=(OFFSET,)
    )
    t0 = time.perf_counter()
    res = identify(est.t, est.q, est.f, spec)
    cross = relative_force_error(val.t, val.q, val.f, res.theta, spec)
    wall = time.perf_counter() - t0
    published = {
        "inertia_x": (95.1089, "kg"),
        "viscous_x": (203.5034, "N s/m"),
        "coulomb_x": (20.3935, "N"),
        "offset_x": (-3.1648, "N"),
    }
    print("EMPS IDIM-LS (Janot, Gautier, Brunot 2019), 4th-order Butterworth 100 Hz, D = 10:")
    got = res.to_dict()
    for label, (value, unit) in published.items():
        std = res.std[res.labels.index(label)]
        print(
            f"  {label:10s} {got[label]:10.4f} +- {std:.3f} {unit:6s} published {value:10.4f}"
            f"  ({100 * (got[label] / value - 1):+.2f} %)"
        )
    print(f"  relative force error, estimation (DATA_EMPS): {100 * res.relative_error:.2f} %"
          f"  (published 4.08 %)")  # fmt: skip
    print(f"  relative force error, cross-test (PULSES):    {100 * cross:.2f} %"
          f"  (published 5.98 %)")  # fmt: skip
    print(f"  wall time for both records: {wall * 1e3:.0f} ms")


def synthesize(path: Path, hours: float, rows_per_group: int = 360_000) -> int:
    """Write the synthetic 2-axis recording in row groups (flat memory); rows written."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    n = round(hours * 3600.0 / DT)
    rng = np.random.default_rng(2024)
    w = 2.0 * np.pi * np.array([0.23, 0.61, 1.17, 1.9])
    phase = rng.uniform(0.0, 2.0 * np.pi, (2, w.size))
    amp = 0.1 / w.size
    units = {"t": "s", "q_x": "m", "v_x": "m/s", "f_x": "N", "q_y": "m", "v_y": "m/s", "f_y": "N"}
    writer = None
    try:
        for k0 in range(0, n, rows_per_group):
            k = np.arange(k0, min(n, k0 + rows_per_group))
            t = k * DT
            arg = t[:, None, None] * w + phase
            q = np.sum(amp * np.sin(arg), -1)
            dq = np.sum(amp * w * np.cos(arg), -1)
            ddq = -np.sum(amp * w * w * np.sin(arg), -1)
            f = STRUCTURE.regressor(q, dq, dq, ddq) @ THETA + rng.normal(0.0, 0.5, q.shape)
            q_meas = np.round(q / 1e-6) * 1e-6
            cols = {"t": t}
            for i, a in enumerate(("x", "y")):
                cols |= {f"q_{a}": q_meas[:, i], f"v_{a}": dq[:, i], f"f_{a}": f[:, i]}
            table = pa.table(cols)
            if writer is None:
                meta = {b"PANDAS_ATTRS": json.dumps({"units": units}).encode()}
                writer = pq.ParquetWriter(path, table.schema.with_metadata(meta))
            writer.write_table(table)
    finally:
        if writer is not None:
            writer.close()
    return n


def analyse(path: Path, chunk_rows: int) -> dict[str, float]:
    """One pass over the file: read in chunks, identify; returns figures."""
    t0 = time.perf_counter()
    stream = None
    rows = 0
    for chunk in iter_recording(path, chunk_rows=chunk_rows):
        if stream is None:
            stream = IdentificationStream(STRUCTURE, dt=chunk.dt, window=5.0, forgetting_time=5.0)
        stream.update(chunk.t, chunk.q, chunk.f)
        rows += chunk.n_samples
    run = stream.finish()
    wall = time.perf_counter() - t0
    return {
        "wall": wall,
        "rows": rows,
        "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "windows": run.windows.n_windows,
        "outputs": int(run.trajectory.t.shape[0]),
        "relative_error": run.batch.relative_error,
        "max_rel_param_error": float(np.max(np.abs(run.batch.theta / THETA - 1.0))),
    }


def _child(path: Path, chunk_rows: int, traced: bool) -> dict[str, float]:
    cmd = [sys.executable, __file__, "--analyse", str(path), "--chunk-rows", str(chunk_rows)]
    if traced:
        cmd.append("--traced")
    out = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def rest_cost(repeats: int, minutes: float = 10.0, batch: int = 1000) -> None:
    """CPU per sample of a batch-fed stream with and without the rest mask (section 3)."""
    n = round(minutes * 60.0 / DT)
    t = np.arange(n) * DT
    q = np.stack([0.1 * np.sin(2 * np.pi * 0.5 * t), 0.1 * np.cos(2 * np.pi * 0.37 * t)], 1)
    f = np.random.default_rng(0).normal(0.0, 1.0, q.shape)
    cost: dict[str, list[float]] = {"default (3 v_eps)": [], "rest_speed = 0": []}
    for _ in range(repeats):
        for name, rest in (("default (3 v_eps)", None), ("rest_speed = 0", 0.0)):
            stream = IdentificationStream(STRUCTURE, dt=DT, window=0.3, forgetting_time=None,
                                          filters=FilterSettings(rest_speed=rest))
            c0 = time.process_time()
            for k in range(0, n, batch):  # loop over batches, as the service receives them
                stream.update(t[k:k + batch], q[k:k + batch], f[k:k + batch])
                stream.take_windows()
            cost[name].append((time.process_time() - c0) / n * 1e6)
    print(f"\nrest mask, stream fed {batch}-sample batches ({minutes:g} min, 2 axes, 0.3-s "
          f"windows), CPU per sample, median of {repeats}:")
    for name, values in cost.items():
        print(f"  {name:18s} {statistics.median(values):.2f} us "
              f"[{', '.join(f'{v:.2f}' for v in values)}]")
    a, b = (statistics.median(v) for v in cost.values())
    print(f"  ratio {a / b:.3f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0, help="recording length [h]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--chunk-rows", type=int, default=100_000)
    parser.add_argument("--analyse", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--traced", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.analyse is not None:  # child process: one measured analysis
        if args.traced:
            tracemalloc.start()
        figures = analyse(args.analyse, args.chunk_rows)
        if args.traced:
            figures["traced_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
        print(json.dumps(figures))
        return 0

    emps_figures()
    with tempfile.TemporaryDirectory(prefix="bench_identify_") as tmp:
        path = Path(tmp) / "long.parquet"
        t0 = time.perf_counter()
        n = synthesize(path, args.hours)
        synth = time.perf_counter() - t0
        size_mb = path.stat().st_size / 2**20
        print(
            f"\nlong recording: {n:,} rows x 2 axes ({args.hours:g} h at 1 kHz), Parquet "
            f"{size_mb:.0f} MB (written in {synth:.1f} s), read in chunks of {args.chunk_rows:,} "
            f"rows; {os.cpu_count()} cores"
        )
        runs = [_child(path, args.chunk_rows, traced=False) for _ in range(args.repeats)]
        traced = _child(path, args.chunk_rows, traced=True)
    walls = [r["wall"] for r in runs]
    med = statistics.median(walls)
    last = runs[-1]
    print(f"  wall time, read + identify (median of {len(walls)}): {med:.2f} s "
          f"[{', '.join(f'{w:.2f}' for w in walls)}]")  # fmt: skip
    print(f"  rows per second: {last['rows'] / med:,.0f}")
    rss = max(r["maxrss_mb"] for r in runs)
    print(f"  peak resident memory of the analysing process: {rss:.0f} MB "
          "(interpreter and libraries included)")  # fmt: skip
    print(f"  peak traced allocations (tracemalloc run, {traced['wall']:.2f} s): "
          f"{traced['traced_peak_mb']:.0f} MB")  # fmt: skip
    print(
        f"  estimates: {last['windows']} windows of 5 s, {last['outputs']:,} RLS outputs; "
        f"batch relative force error {100 * last['relative_error']:.2f} %, largest relative "
        f"parameter error {100 * last['max_rel_param_error']:.2f} %"
    )
    rest_cost(args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
