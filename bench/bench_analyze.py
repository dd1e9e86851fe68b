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

Two more measurements, for the defaults of issue 7 (each alone, with its flag):

* ``--model-check``: 60-s healthy simulated recordings of the XY-table (0.5 N force
  noise, 1 um encoder) under 4 controllers (PID and PD with nominal feed-forward,
  plain PD, the adaptive controller) on 4 trajectories (circle, circle at varying
  speed, point-to-point with dwell, multi-sine), seed 11: per recording the alarms,
  statuses and the model-check figures (relative and structured force error, least
  theta / std) of api.model_check; the largest of them set its thresholds.
* ``--shortest``: the shortest recording analyze decides on at its defaults. PID with
  feed-forward on the four trajectories, one healthy run and one with the Coulomb
  friction of x up by half at t = 20 s, each cut to T = 15 ... 60 s: per T the
  statuses, the chosen window and baseline, and the alarm (right axis and parameter,
  onset error).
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
    parser.add_argument("--model-check", action="store_true",
                        help="model-check figures on healthy simulated recordings")
    parser.add_argument("--shortest", action="store_true",
                        help="shortest recording analyze decides on at its defaults")
    args = parser.parse_args(argv)
    if args.model_check:
        return model_check_figures()
    if args.shortest:
        return shortest_figures()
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


def _noisy_plant():
    from plant.model import xy_table

    return xy_table(force_noise_x=0.5, force_noise_y=0.5, encoder_resolution_x=1e-6,
                    encoder_resolution_y=1e-6)


def _trajectories() -> dict[str, object]:
    from plant.trajectories import Circle, MultiSine, PointToPoint, VaryingCircle

    return {"circle": Circle(), "varying_circle": VaryingCircle(), "p2p": PointToPoint(),
            "multisine": MultiSine()}


def _write(res, k: int, path: Path, t_max: float | None = None) -> Path:
    from plant.recording import Samples, write_recording

    s = res.to_samples(k)
    keep = np.ones(s.t.size, dtype=bool) if t_max is None else s.t < t_max
    write_recording(Samples(t=s.t[keep], q=s.q[keep], f=s.f[keep], axis_names=s.axis_names),
                    path)
    return path


def model_check_figures() -> int:
    """Healthy recordings across controllers and trajectories: alarms, model check."""
    from api.analysis import analyze
    from api.scenario import ControllerConfig, Scenario, run_scenario

    worst = {"relative_error": (0.0, ""), "structured_error": (0.0, ""), "z": (np.inf, "")}
    n_alarms = 0
    with tempfile.TemporaryDirectory(prefix="bench_mc_") as tmp:
        for ctl in ("pid", "pd_ff", "pd", "adaptive"):
            for name, trajectory in _trajectories().items():
                sc = Scenario(plant=_noisy_plant(), trajectory=trajectory,
                              controller=ControllerConfig(kind=ctl), duration=60.0, seed=11)
                res = run_scenario(sc, faults_per_run=((),))
                r = analyze([_write(res, 0, Path(tmp) / f"{ctl}_{name}.parquet")], workers=1)
                n_alarms += len(r.alarms)
                figs = []
                for axis, h in r.health.items():
                    mc = h["model_check"]
                    for key in ("relative_error", "structured_error"):
                        if mc[key] > worst[key][0]:
                            worst[key] = (mc[key], f"{ctl} {name} {axis}")
                    figs.append(f"{axis}: e {mc['relative_error']:.3f} s "
                                f"{mc['structured_error']:.3f}")
                run = r.runs[0]
                z = run.theta / run.std
                k = int(np.argmin(z))
                if z[k] < worst["z"][0]:
                    worst["z"] = (float(z[k]), f"{ctl} {name} {run.labels[k]}")
                print(f"{ctl:8s} {name:15s} alarms {len(r.alarms)} status {r.status} "
                      f"window {r.config.window:.3g} s; " + "; ".join(figs), flush=True)
    print(f"alarms in all: {n_alarms}; largest relative error {worst['relative_error'][0]:.3f} "
          f"({worst['relative_error'][1]}), largest structured error "
          f"{worst['structured_error'][0]:.3f} ({worst['structured_error'][1]}), least "
          f"theta/std {worst['z'][0]:.1f} ({worst['z'][1]})")
    return 0


def shortest_figures() -> int:
    """Healthy and Coulomb-break recordings cut to T seconds, analysed at the defaults."""
    from api.analysis import analyze
    from api.scenario import ControllerConfig, Scenario, run_scenario
    from plant.faults import AbruptFault

    onset = 20.0
    fault = (AbruptFault(axis="x", parameter="coulomb", t_start=onset, factor=1.5),)
    with tempfile.TemporaryDirectory(prefix="bench_short_") as tmp:
        for name, trajectory in _trajectories().items():
            sc = Scenario(plant=_noisy_plant(), trajectory=trajectory,
                          controller=ControllerConfig(kind="pid"), duration=60.0, seed=13)
            res = run_scenario(sc, faults_per_run=((), fault))
            for t_max in (15.0, 20.0, 25.0, 30.0, 40.0, 60.0):
                out = []
                for k, label in ((0, "healthy"), (1, "break")):
                    path = _write(res, k, Path(tmp) / f"{name}_{k}_{t_max:g}.parquet", t_max)
                    r = analyze([path], workers=1)
                    alarm = "; ".join(
                        f"{a['kind']} {a['parameter']}_{a['axis']} onset "
                        f"{a['onset'] - onset:+.1f} s" for a in r.alarms) or "no alarm"
                    out.append(f"{label}: {r.status} {alarm}")
                chosen = r.chosen
                print(f"{name:15s} T = {t_max:4.0f} s window {r.config.window:.3g} s baseline "
                      f"{chosen['baseline']['duration']:.3g} s | " + " | ".join(out), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
