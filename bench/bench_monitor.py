"""Throughput of the monitor (issue 3, "Benchmarks"): a benchmark, not a test.

Input: simulated estimates of an XY-table (two axes, 12 parameters of the merged model,
6 monitored channels: coulomb, viscous, periodic amplitude per axis) at 100 Hz, with
an excitation per parameter; estimates follow the true parameters through a
first-order lag (0.5 s) plus AR noise of 3 %, as an adaptive law's do. The baseline
is fitted once from a healthy 10-minute reference run. The monitored run has a
Coulomb step on x and a viscous ramp on y, so alarms, classification and their
updates are part of the work.

Printed (medians over repeats; the machine may be shared, rerun if disturbed):

1. streaming: Monitor.update per estimate sample (binning to 10 Hz, CUSUM and
   filterpy trend per channel, alarms), estimate samples per second;
2. batch: replay_monitor over the whole run, estimate samples per second, and the
   check that it gives the same alarms as the streaming path;
3. the one-off baseline fit (fit_baseline) and a state save + load (JSON).

Usage (from the repository root)::

    python bench/bench_monitor.py           # 2 min run streamed, 30 min batch
    python bench/bench_monitor.py --quick
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:  # run as a script: make the packages importable
    sys.path.insert(0, str(_ROOT))

import numpy as np  # noqa: E402
from scipy.signal import lfilter  # noqa: E402

from monitor import Monitor, fit_baseline, replay_monitor  # noqa: E402

DT = 0.01  # estimate sample period [s]
NAMES = ("inertia", "coulomb", "sqrt", "viscous", "periodic_sin", "periodic_cos")
NOMINAL = np.tile(np.array([4.0, 5.0, 1.0, 15.0, 0.6, 0.8]), 2)
LABELS = [f"{n}_{a}" for a in ("x", "y") for n in NAMES]


def _estimates(rng: np.random.Generator, t: np.ndarray, faults: bool) -> np.ndarray:
    truth = np.tile(NOMINAL, (t.size, 1))
    if faults:
        t_fault = 0.5 * t[-1]
        truth[t >= t_fault, 1] *= 1.3                                # coulomb_x breaks
        truth[:, 9] *= 1.0 + 0.005 * np.maximum(t - t_fault, 0.0)   # viscous_y wears
    a = np.exp(-DT / 0.5)
    resp = lfilter([1.0 - a], [1.0, -a], truth, axis=0, zi=(a * truth[0])[None, :])[0]
    noise = lfilter([1.0], [1.0, -a], rng.normal(size=truth.shape) * 0.03 * NOMINAL
                    * np.sqrt(1.0 - a * a), axis=0)
    return resp + noise


def _median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs and fewer repeats")
    args = parser.parse_args(argv)
    stream_s, batch_s, repeats = (30.0, 300.0, 3) if args.quick else (120.0, 1800.0, 5)
    rng = np.random.default_rng(0)
    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}; repeats: {repeats} (median)")

    t_ref = np.arange(0.0, 600.0, DT)
    theta_ref = _estimates(rng, t_ref, faults=False)
    exc_ref = np.ones_like(theta_ref)
    fit_time, baseline = _median_time(
        lambda: fit_baseline(t_ref, theta_ref, LABELS, excitation=exc_ref), repeats)
    print(f"baseline fit: {t_ref.size} samples x {len(LABELS)} parameters in "
          f"{fit_time * 1e3:.0f} ms ({len(baseline.channels)} channels)")

    t = np.arange(0.0, stream_s, DT)
    theta = _estimates(rng, t, faults=True)
    exc = np.clip(rng.normal(0.7, 0.2, theta.shape), 0.0, 1.0)

    def stream() -> Monitor:
        mon = Monitor(LABELS, baseline=baseline)
        for i in range(t.size):
            mon.update(t[i], theta[i], excitation=exc[i])
        mon.flush()
        return mon

    s_time, mon = _median_time(stream, repeats)
    print(f"streaming: {t.size} samples ({stream_s:.0f} s at 100 Hz) in {s_time:.2f} s -> "
          f"{t.size / s_time:,.0f} estimate samples/s ({t.size / s_time * DT:.0f}x real "
          f"time), {len(mon.alarms)} alarms")

    b_time, res = _median_time(
        lambda: replay_monitor(t, theta, LABELS, excitation=exc, baseline=baseline), repeats)
    same = [a.to_dict()["kind"] for a in res.alarms] == [a.to_dict()["kind"] for a in mon.alarms]
    same &= [a.onset for a in res.alarms] == [a.onset for a in mon.alarms]
    print(f"batch, same run: {b_time * 1e3:.0f} ms -> {t.size / b_time:,.0f} samples/s "
          f"({s_time / b_time:.0f}x streaming); same alarms as streaming: {same}")

    tb = np.arange(0.0, batch_s, DT)
    theta_b = _estimates(rng, tb, faults=True)
    exc_b = np.clip(rng.normal(0.7, 0.2, theta_b.shape), 0.0, 1.0)
    l_time, res_b = _median_time(
        lambda: replay_monitor(tb, theta_b, LABELS, excitation=exc_b, baseline=baseline),
        max(1, repeats // 2))
    print(f"batch, long run: {tb.size} samples ({batch_s / 60:.0f} min at 100 Hz) in "
          f"{l_time:.2f} s -> {tb.size / l_time:,.0f} estimate samples/s, "
          f"{len(res_b.alarms)} alarms")

    j_time, text = _median_time(mon.to_json, repeats)
    r_time, _ = _median_time(lambda: Monitor.from_json(text), repeats)
    print(f"state: {len(text) / 1024:.0f} KiB JSON, save {j_time * 1e3:.1f} ms, "
          f"load {r_time * 1e3:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
