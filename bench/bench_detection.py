"""Detection benchmarks on fault-injection campaigns (issue 3, "Benchmarks"): figures, no
assertions.

Two campaigns of the simulated XY-table on the paper's circle (api.campaign):

A. the built-in default campaign (932 scored runs: 500 healthy, steps and ramps of +10,
   +20, +50 % on coulomb, viscous and the periodic amplitude of x and y);
B. Coulomb steps only (+3, +5, +10, +20 % on x and y, 24 runs each) among 2800
   healthy runs (78 h of healthy exposure; no ramps, so the batches run at full speed).

Printed:

1. Campaign A's summary: detection rates, false alarms per hour, delays, onset errors,
   the break / wear / none confusion matrix, classification accuracy (target >= 95 %)
   and the number of ramps too fast to tell from a step (separability below
   chi2_{1, 0.95} at the alarm's last assessment, counted as either); then, for the
   ramps, the kind at their *first* detection (the monitor replayed up to that bin)
   and how many were inseparable at that moment.
2. False alarms on B's healthy runs at the stated rate of the campaign (one per 10 h)
   and, with the same simulation monitored again, at one per hour: measured against
   stated.
3. Coulomb steps (B): the monitor's median detection delay against an oracle CUSUM on
   the same series of 2 s bin means of the Coulomb estimate. The oracle knows the
   pre-change mean mu0 (mean of the healthy runs), the post-change mean mu1 (mean of the
   faulted runs from 10 s after the onset), and the noise: the long-run variance
   sigma_lr^2 of the bin means, measured on the healthy runs by batch means (one run
   = one batch of 50 bins). Its statistic is Page's CUSUM of the log-likelihood ratio
   with the long-run variance, S_k = max(0, S_{k-1} + (Delta / sigma_lr^2)(x_k - mu0 -
   Delta / 2)), Delta = mu1 - mu0, restarted after an alarm. Its threshold is set so
   that its false alarms counted on the same healthy runs equal the monitor's counted
   on that channel (when the monitor has none: the largest value the oracle's
   statistic reaches on the healthy runs, the most aggressive oracle with no false
   alarm, which makes the ratio an upper bound). Both delays are measured the same
   way: from the onset to the end of the bin whose mean crossed. Also printed:
   Lorden's asymptotic delay log(ARL0) / I, I = Delta^2 / (2 sigma_lr^2) per bin, with
   the monitor's per-channel design ARL0.
   Printed at the campaign's smallest change (10 %) and the stated one false alarm
   per 10 h and per 2 h (at one per hour the periodic channels' CUSUM design reaches
   threshold 0, which the monitor cannot run), then with the monitor designed for
   each step (min_change = the estimate's relative change, as the oracle knows it).
   A second oracle runs on the same bins prewhitened by an AR(<=5) model fitted to the
   healthy runs (the CUSUM that is optimal for a mean shift in an AR process), which
   is the stricter reference for autocorrelated estimates.
4. Ramps (A): the median delay against the cube-root law D ~ (6 ln(ARL0) / beta^2)^(1/3)
   bins, beta the slope of the estimate (measured on the faulted runs, least squares
   from the onset) in sigma_lr units per bin, ARL0 the per-channel design value.

Usage (from the repository root)::

    python bench/bench_detection.py              # about 5 minutes on 2 cores
    python bench/bench_detection.py --quick      # smaller campaigns, about 2 minutes
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:  # run as a script: make the packages importable
    sys.path.insert(0, str(_ROOT))

import numpy as np  # noqa: E402
from scipy.stats import chi2  # noqa: E402

from api.campaign import (  # noqa: E402
    CampaignResult,
    batch_baseline,
    default_campaign,
    monitor_campaign,
    quick_campaign,
    run_campaign,
)
from api.cli_campaign import summary_text  # noqa: E402
from monitor import (  # noqa: E402
    channel_values,
    fit_reference,
    monitored_channels,
    replay_monitor,
    whiten,
)


def _lag(result: CampaignResult) -> float:
    """Half the span of a bin [s]: bin mean time -> time of its last sample."""
    spec = result.spec
    return 0.5 * (spec.bin_samples - 1) * spec.log_period


def _channels(result: CampaignResult) -> tuple[list[str], np.ndarray]:
    """Channel keys and values (n_runs, n_bins, n_channels) of every scored run."""
    est = result.estimates
    chans = monitored_channels(est.labels, result.spec.monitor.parameters)
    return [c.key for c in chans], channel_values(chans, est.theta)


def _design_arl0(result: CampaignResult, key: str) -> float:
    """The monitor's per-channel design ARL0 [bins] (batch 0's baseline)."""
    return float(result.baselines[0]["channels"][key]["arl0_samples"])


# -- 1. ramps at their first detection ------------------------------------------------
def first_detection_kinds(result: CampaignResult) -> dict[str, object]:
    """Kind and separability of every detected ramp at its first detection."""
    spec = result.spec
    est = result.estimates
    settings = replace(spec.monitor, sample_period=None)
    lag = _lag(result)
    crit = float(chi2.ppf(spec.monitor.confidence, 1))
    bases = [batch_baseline(est.t, est.theta_reference[b], est.labels, est.excitation, settings)
             for b in range(spec.batches)]
    n_wear = n_either = n = 0
    for plan, row in zip(result.plans, result.rows, strict=True):
        if plan.case.kind != "ramp" or not row["detected"]:
            continue
        k = int(np.searchsorted(est.t + lag, row["detected_at"] - 1e-9))
        res = replay_monitor(est.t[:k + 1], est.theta[plan.run, :k + 1], est.labels,
                             excitation=est.excitation[:k + 1], settings=settings,
                             baseline=bases[plan.batch])
        after = [a for a in res.alarms if a.detected_at + lag >= plan.onset]
        if not after:
            continue
        first = min(after, key=lambda a: a.detected_at)
        n += 1
        n_wear += str(first.kind) == "wear"
        key = f"{plan.case.parameter}_{plan.case.axis}"
        age = first.detected_at + lag - plan.onset
        mean = abs(bases[plan.batch].channel(key).reference.mean)
        rise = abs(plan.case.size) * age / spec.ramp_duration * mean
        n_either += bases[plan.batch].separability(key, rise, age, sustained=True) < crit
    return {"n": n, "wear": n_wear, "inseparable": n_either}


# -- 3. the oracle CUSUM ----------------------------------------------------------------
def _oracle_stat(x: np.ndarray, mu0: float, delta: float, var: float,
                 h: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Oracle CUSUM over runs x (n_runs, n_bins): (alarm flags, statistic without restarts).

    S_k = max(0, S_{k-1} + (delta / var)(x_k - mu0 - delta / 2)); with h given, an
    alarm when S_k > h, and S restarts at 0.
    """
    s = np.zeros(x.shape[0])
    raw = np.zeros(x.shape[0])
    alarms = np.zeros(x.shape, dtype=bool)
    sup = np.zeros(x.shape)
    for k in range(x.shape[1]):
        inc = (delta / var) * (x[:, k] - mu0 - 0.5 * delta)
        raw = np.maximum(0.0, raw + inc)
        sup[:, k] = raw
        if h is not None:
            s = np.maximum(0.0, s + inc)
            alarms[:, k] = s > h
            s = np.where(alarms[:, k], 0.0, s)
    return alarms, sup


def _calibrate(x_healthy: np.ndarray, mu0: float, delta: float, var: float,
               target: int) -> tuple[float, int]:
    """Threshold whose alarm count on the healthy runs is `target` (or the nearest below)."""
    _, sup = _oracle_stat(x_healthy, mu0, delta, var, None)
    hi = float(sup.max())
    if target == 0:
        return hi, 0
    lo = 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        count = int(_oracle_stat(x_healthy, mu0, delta, var, mid)[0].sum())
        if count > target:
            lo = mid
        else:
            hi = mid
    return hi, int(_oracle_stat(x_healthy, mu0, delta, var, hi)[0].sum())


def _median_with_misses(delays: list[float]) -> float:
    """Median delay over all runs, a missed detection counted as infinitely late."""
    return float(np.median([d if math.isfinite(d) else math.inf for d in delays]))


def _oracle_delays(xh: np.ndarray, xf: np.ndarray, onset: np.ndarray, t_end: np.ndarray,
                   mu0: float, delta: float, var: float, target: int) -> tuple[list[float], int]:
    """Calibrate on the healthy runs `xh`, then the delays on the faulted runs `xf`."""
    h, got = _calibrate(xh, mu0, delta, var, target)
    alarms, _ = _oracle_stat(xf, mu0, delta, var, h)
    out = []
    for i in range(xf.shape[0]):
        hit = np.nonzero(alarms[i] & (t_end >= onset[i]))[0]
        out.append(float(t_end[hit[0]] - onset[i]) if hit.size else math.nan)
    return out, got


def oracle_table(result: CampaignResult,
                 sizes: tuple[float, ...] | None = None) -> list[dict[str, object]]:
    """Per axis and step size: monitor vs oracle delays (module docstring, item 3).

    Two oracles: on the bin means with the long-run variance (the issue's), and on the
    same bins prewhitened by an AR model fitted to the healthy runs (the CUSUM that is
    optimal for a mean shift in an AR process: the innovations shift by
    Delta / sigma_lr once the change is older than the AR order).
    """

    keys, values = _channels(result)
    lag = _lag(result)
    t_end = result.estimates.t + lag          # decision time of each bin [s]
    healthy = np.array([p.case.kind == "healthy" for p in result.plans])
    out = []
    for axis in result.spec.axes:
        key = f"coulomb_{axis}"
        c = keys.index(key)
        xh = values[healthy, :, c]
        mu0 = float(xh.mean())
        n_bins = xh.shape[1]
        var_lr = float(n_bins * np.var(xh.mean(axis=1), ddof=1))   # batch means
        ref = fit_reference(list(xh), max_order=5)
        zh = whiten(ref, xh)
        exposure_h = healthy.sum() * n_bins * result.spec.monitor.sample_period / 3600.0
        m_fa = sum(1 for p in result.plans if p.case.kind == "healthy"
                   for a in result.alarms[p.run]
                   if (a["axis"], a["parameter"]) == (axis, "coulomb"))
        for size in sorted({p.case.size for p in result.plans if p.case.kind == "step"}):
            runs = [p for p in result.plans if p.case.kind == "step" and p.case.axis == axis
                    and p.case.parameter == "coulomb" and p.case.size == size]
            if not runs or (sizes is not None and size not in sizes):
                continue
            xf = values[[p.run for p in runs], :, c]
            onset = np.array([p.onset for p in runs])
            settled = result.estimates.t[None, :] >= onset[:, None] + 10.0
            delta = float(xf[settled].mean() - mu0)
            d_raw, got_raw = _oracle_delays(xh, xf, onset, t_end, mu0, delta, var_lr, m_fa)
            d_w = delta / ref.long_run_std                 # shift of the innovations
            d_white, got_white = _oracle_delays(zh, whiten(ref, xf), onset, t_end, 0.0, d_w,
                                                1.0, m_fa)
            d_mon = [float(result.rows[p.run]["delay"]) for p in runs]
            info = delta * delta / (2.0 * var_lr)
            arl0 = _design_arl0(result, key)
            out.append({
                "axis": axis, "size": size, "n": len(runs), "delta": delta,
                "delta_sigma": delta / math.sqrt(var_lr), "sigma_lr": math.sqrt(var_lr),
                "monitor": _median_with_misses(d_mon), "oracle": _median_with_misses(d_raw),
                "oracle_white": _median_with_misses(d_white),
                "missed": (int(np.sum(~np.isfinite(d_mon))), int(np.sum(~np.isfinite(d_raw))),
                           int(np.sum(~np.isfinite(d_white)))),
                "false_alarms": (m_fa, got_raw, got_white), "exposure_h": exposure_h,
                "lorden": math.log(arl0) / info * result.spec.monitor.sample_period,
                "relative": delta / abs(mu0),
            })
    return out


# -- 4. the cube-root law ---------------------------------------------------------------
def wear_table(result: CampaignResult) -> list[dict[str, object]]:
    """Per ramp scenario: median delay against (6 ln ARL0 / beta^2)^(1/3) bins."""
    keys, values = _channels(result)
    est = result.estimates
    period = result.spec.monitor.sample_period
    healthy = np.array([p.case.kind == "healthy" for p in result.plans])
    out = []
    names = sorted({p.case.name for p in result.plans if p.case.kind == "ramp"})
    for name in names:
        runs = [p for p in result.plans if p.case.name == name]
        key = f"{runs[0].case.parameter}_{runs[0].case.axis}"
        c = keys.index(key)
        xh = values[healthy, :, c]
        sigma = math.sqrt(xh.shape[1] * np.var(xh.mean(axis=1), ddof=1))
        slopes = []
        for p in runs:
            sel = est.t >= p.onset
            if sel.sum() >= 3:
                slopes.append(np.polyfit(est.t[sel], values[p.run, sel, c], 1)[0])
        slope = float(np.mean(slopes))                      # [unit/s] of the estimate
        beta = abs(slope) * period / sigma                  # sigma_lr units per bin
        arl0 = _design_arl0(result, key)
        law = (6.0 * math.log(arl0) / beta**2) ** (1.0 / 3.0) * period
        delays = [result.rows[p.run]["delay"] for p in runs]
        out.append({"scenario": name, "beta": beta, "law": law,
                    "measured": float(np.nanmedian(delays)), "n": len(runs)})
    return out


def _print_row(r: dict[str, object], note: str = "") -> None:
    fa_s = "/".join(str(x) for x in r["false_alarms"])
    miss = "/".join(str(x) for x in r["missed"])
    print(f"  {r['axis']:4s} {100 * r['size']:4.0f}% {r['n']:3d} {r['delta_sigma']:6.2f} "
          f"{fa_s:>12s} {r['monitor']:8.2f} {r['oracle']:7.2f} "
          f"{r['monitor'] / r['oracle']:6.2f} {r['oracle_white']:6.2f} "
          f"{r['monitor'] / r['oracle_white']:6.2f} {r['lorden']:7.2f} {miss:>9s} {note}")


def _coulomb_campaign(quick: bool):
    spec = default_campaign()
    if quick:
        return replace(spec, kinds=("step",), parameters=("coulomb",), step_sizes=(0.03, 0.1),
                       runs=6, healthy_runs=300)
    return replace(spec, kinds=("step",), parameters=("coulomb",),
                   step_sizes=(0.03, 0.05, 0.1, 0.2), runs=24, healthy_runs=2800)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller campaigns")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")

    spec_a = quick_campaign() if args.quick else default_campaign()
    t0 = time.perf_counter()
    res_a = run_campaign(spec_a, workers=args.workers)
    print(f"\n=== A. {'quick' if args.quick else 'default'} campaign "
          f"({time.perf_counter() - t0:.0f} s) ===")
    print(summary_text(res_a.summary))
    cl = res_a.summary["classification"]
    fa = res_a.summary["false_alarms"]
    print(f"-> classification accuracy {100 * cl['accuracy']:.2f} % (faulted runs only "
          f"{100 * cl['fault_accuracy']:.2f} %; target >= 95 %), false alarms "
          f"{fa['per_hour']:.3g} /h against {fa['stated_per_hour']:.3g} /h stated "
          f"(95 % upper bound {fa['upper_95_per_hour']:.3g} /h on {fa['exposure_hours']:.1f} h); "
          f"ramp scenarios with inseparable runs: {len(cl['either_scenarios'])} "
          f"({cl['either']} runs)")
    after = fa["after_onset"]
    print(f"-> extra alarms after the onset (false alarms since issue 7: one event, one alarm): "
          f"{after['count']} in {after['runs_with_extra']} of {after['fault_runs']} faulted runs")
    first = first_detection_kinds(res_a)
    if first["n"]:
        print(f"Ramps at their first detection: {first['wear']} of {first['n']} called wear "
              f"({100 * first['wear'] / first['n']:.1f} %), {first['inseparable']} inseparable "
              f"from a step at that moment (S < chi2_1,0.95); at the last assessment "
              f"{sum(r['kind_correct'] for r in res_a.rows if r['kind'] == 'wear')} of "
              f"{sum(r['kind'] == 'wear' for r in res_a.rows)} right")

    print("\nWear: median delay against the cube-root law (6 ln ARL0 / beta^2)^(1/3)")
    print(f"  {'scenario':24s} {'beta [sigma/bin]':>16s} {'law [s]':>8s} {'measured [s]':>13s} "
          f"{'ratio':>6s}")
    for w in wear_table(res_a):
        print(f"  {w['scenario']:24s} {w['beta']:16.3f} {w['law']:8.1f} {w['measured']:13.1f} "
              f"{w['measured'] / w['law']:6.2f}")

    spec_b = _coulomb_campaign(args.quick)
    t0 = time.perf_counter()
    res_b = run_campaign(spec_b, workers=args.workers)
    print(f"\n=== B. Coulomb steps among {spec_b.healthy_runs} healthy runs "
          f"({time.perf_counter() - t0:.0f} s) ===")
    # one per 2 h: a rate the 78 h can measure (at one per hour the periodic channels'
    # CUSUM design reaches threshold 0, which the monitor refuses; see api.campaign)
    header = (f"  {'axis':4s} {'step':>5s} {'n':>3s} {'D/s_lr':>6s} {'false alarms':>12s} "
              f"{'monitor':>8s} {'oracle':>7s} {'ratio':>6s} {'white':>6s} {'ratio':>6s} "
              f"{'Lorden':>7s} {'missed':>9s}")
    first_rows: list[dict[str, object]] = []
    for hours in (spec_b.monitor.false_alarm_hours, 2.0):
        res = res_b if hours == spec_b.monitor.false_alarm_hours else monitor_campaign(
            res_b, replace(spec_b.monitor, false_alarm_hours=hours), workers=args.workers)
        fa = res.summary["false_alarms"]
        n_steps = sum(r["kind"] == "break" for r in res.rows)
        print(f"\nStated one false alarm per {hours:g} h, min_change "
              f"{100 * spec_b.monitor.min_change:g} %: measured {fa['count']} in "
              f"{fa['exposure_hours']:.1f} h = {fa['per_hour']:.3g} /h (stated "
              f"{fa['stated_per_hour']:.3g} /h; 95 % upper bound "
              f"{fa['upper_95_per_hour']:.3g} /h); steps detected "
              f"{sum(r['detected'] for r in res.rows if r['kind'] == 'break')} of {n_steps}")
        print("  median delays [s] (a miss counts as infinitely late); false alarms on the "
              "channel's healthy runs: monitor / oracle / whitened oracle")
        print(header)
        rows = oracle_table(res)
        first_rows = first_rows or rows
        for r in rows:
            _print_row(r)
    # the monitor designed for the step it meets (min_change = the estimate's relative
    # change), the oracle's knowledge of Delta given to both
    print(f"\nStated one false alarm per {spec_b.monitor.false_alarm_hours:g} h, min_change "
          "= each step's relative change of the estimate (both detectors designed for it)")
    print(header)
    for size in sorted({p.case.size for p in res_b.plans if p.case.kind == "step"}):
        rel = float(np.mean([r["relative"] for r in first_rows if r["size"] == size]))
        try:
            res = monitor_campaign(res_b, replace(spec_b.monitor, min_change=round(rel, 4)),
                                   workers=args.workers)
        except ValueError as exc:       # a design the monitor cannot run (threshold 0)
            print(f"  {100 * size:4.0f}% (min_change {100 * rel:.1f} %): {exc}")
            continue
        for r in oracle_table(res, sizes=(size,)):
            _print_row(r, f"(min_change {100 * rel:.1f} %)")
    print(f"\n({time.perf_counter() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
