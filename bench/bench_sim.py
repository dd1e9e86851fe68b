"""Speed of a closed-loop campaign (issue 2, "Speed"): a benchmark, not a test.

The campaign: the default Scenario() of api.scenario (the XY-table of plant.model.xy_table
on the paper's circle, the adaptive Slotine-Li controller of build_controller with the
full Gamma^-1 of task_gains and the physical projection bounds, theta_hat(0) nominal),
1 kHz control, the default n_substeps, log_every=10. One *run-step* is one control
period of one run: a controller step plus n_substeps plant sub-steps.

Printed, all in the same process and session:

1. the full campaign (default 1000 runs x 20 s) through the package's vectorized path
   (plant.sim.simulate + PlantSim(n_runs) + the batched SlotineLiController), in a worker
   process whose peak RSS is reset just before simulate() (peak memory = peak RSS during
   simulate() minus RSS before it); then the same campaign split over 2 worker processes
   (ProcessPoolExecutor, n_runs / 2 each; the workers return only a small summary);
2. the compiled reference loop of the same equations (bench/_reference_numba.py; numba,
   one thread, final state only), and a check that it computes the same numbers;
3. a per-run scipy.integrate.solve_ivp baseline of the same closed loop: the package's
   controller at 1 kHz, the plant ODE (rigid XY-table, Coulomb friction with a smooth
   sign tanh(v / V_SMOOTH)) integrated by RK45 over each control period (zero-order hold);
4. the ratios and a summary table.

Short measurements are repeated (median and min). The machine is shared: each measurement
says how many cores other processes kept busy meanwhile (from /proc/stat less this
process's own CPU time), and the last line the total; rerun when that is not about 0 (a
one-thread measurement suffers only once the others take more than the other core).
Usage (from the repository root)::

    python bench/bench_sim.py             # 1000 runs x 20 s, about a minute in all
    python bench/bench_sim.py --quick     # 200 runs x 5 s, smaller side measurements
    python bench/bench_sim.py --runs 400 --duration 10
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import resource
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:  # run as a script: make the packages importable
    sys.path.insert(0, str(_ROOT))

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from api.scenario import Scenario, build_controller, initial_theta  # noqa: E402
from plant.sim import PlantSim, simulate  # noqa: E402

LOG_EVERY = 10
V_SMOOTH = 1e-4  # smooth-sign velocity scale of the solve_ivp plant [m/s]
RTOL, ATOL = 1e-6, 1e-9  # solve_ivp tolerances (RK45)


# -- the package's vectorized path ----------------------------------------------------------
def _campaign(n_runs: int, *, q0=None, theta0=None, sequential_gamma=False):
    """(scenario, sim, controller) of the benchmark campaign, built as run_scenario does."""
    scenario = Scenario(log_every=LOG_EVERY)
    structure = scenario.structure()
    if theta0 is None:
        theta0 = np.broadcast_to(initial_theta(scenario, structure), (n_runs, structure.n_params))
    controller = build_controller(scenario, structure, theta0)
    if sequential_gamma:  # diagnostic only, see _SequentialMatmul
        gains = controller.gains
        object.__setattr__(gains, "gamma_inv", gains.gamma_inv.view(_SequentialMatmul))
    start_q, start_dq = scenario.start()
    sim = PlantSim(
        scenario.plant,
        n_runs=n_runs,
        dt=scenario.dt,
        n_substeps=scenario.n_substeps,
        q0=start_q if q0 is None else q0,
        dq0=start_dq,
        seed=scenario.seed,
    )
    return scenario, sim, controller


def _time_vectorized(n_runs: int, duration: float) -> float:
    """Wall time [s] of simulate() alone (set-up excluded)."""
    scenario, sim, controller = _campaign(n_runs)
    t0 = time.perf_counter()
    simulate(sim, controller, scenario.trajectory, duration, log_every=LOG_EVERY)
    return time.perf_counter() - t0


def _status_bytes(field: str) -> int:
    """VmRSS / VmHWM of this process from /proc/self/status [bytes] (Linux)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    msg = f"{field} not in /proc/self/status"
    raise RuntimeError(msg)


def _reset_peak_rss() -> str:
    """Reset the peak-RSS mark to the current RSS; returns the method used."""
    try:
        Path("/proc/self/clear_refs").write_text("5")  # Linux >= 4.0: reset VmHWM
        return "VmHWM"
    except OSError:
        return "ru_maxrss"


def _peak_rss(method: str) -> int:
    if method == "VmHWM":
        return _status_bytes("VmHWM")
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def _worker_campaign(n_runs: int, duration: float) -> dict[str, float]:
    """One campaign in this (worker) process: timings, peak-RSS growth, a summary."""
    t0 = time.perf_counter()
    scenario, sim, controller = _campaign(n_runs)
    method = _reset_peak_rss()
    rss0 = _status_bytes("VmRSS") if method == "VmHWM" else _peak_rss(method)
    t1 = time.perf_counter()
    res = simulate(sim, controller, scenario.trajectory, duration, log_every=LOG_EVERY)
    t2 = time.perf_counter()
    rss1 = _peak_rss(method)
    log_bytes = sum(
        getattr(res, n).nbytes for n in ("q", "v", "f", "q_ref", "dq_ref", "ddq_ref", "theta_hat")
    )
    return {
        "setup": t1 - t0,
        "wall": t2 - t1,
        "rss_before": rss0,
        "rss_peak": rss1,
        "rss_method": method,
        "log_bytes": log_bytes,
        "final_coulomb_y": float(np.mean(res.theta_hat[:, -1, 7])),
    }


def _worker_pid() -> int:
    time.sleep(0.05)  # long enough for the other worker to take the next task
    return os.getpid()


def full_campaign(n_runs: int, duration: float) -> dict[str, object]:
    """The campaign in one worker process, then split over 2 warm worker processes.

    Workers are forked (the default on Linux; numba is not imported yet), so they start
    with the packages imported; the peak-RSS mark is reset in each worker.
    """
    ctx = mp.get_context("fork")
    others = _Others()
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        one = pool.submit(_worker_campaign, n_runs, duration).result()
    note_1 = others.note()
    half = [n_runs // 2, n_runs - n_runs // 2]
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        t0 = time.perf_counter()
        # both workers up (packages imported) before the clock starts
        pids: set[int] = set()
        while len(pids) < 2:
            pids |= {f.result() for f in [pool.submit(_worker_pid) for _ in range(2)]}
        t_start = time.perf_counter() - t0
        t1, others = time.perf_counter(), _Others()  # (off by the warm-up's CPU, < 0.1 s)
        parts = [f.result() for f in [pool.submit(_worker_campaign, n, duration) for n in half]]
        wall_2 = time.perf_counter() - t1
    note_2 = others.note()  # after the pool is shut down: its workers' CPU time is ours
    return {
        "one": one,
        "parts": parts,
        "wall_2": wall_2,
        "pool_start": t_start,
        "pids": pids,
        "note_1": note_1,
        "note_2": note_2,
    }


# -- compiled reference -----------------------------------------------------------------------
def _desired(scenario: Scenario, n_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q_d, dq_d, ddq_d at the control instants, sampled exactly as simulate() samples them."""
    return scenario.trajectory.sample(np.arange(n_steps) * scenario.dt)


def _reference_inputs(scenario, sim, controller):
    import _reference_numba as ref

    plant_c = ref.plant_constants(scenario.plant, sim.dt, sim.n_substeps)
    return ref, plant_c, ref.controller_constants(controller)


def time_compiled(n_runs: int, duration: float, repeats: int, *, parallel: bool) -> list[float]:
    """ns per run-step of the compiled loop, `repeats` times (compiled beforehand)."""
    scenario, sim, controller = _campaign(n_runs)
    ref, plant_c, ctl_c = _reference_inputs(scenario, sim, controller)
    n_steps = int(round(duration / scenario.dt))
    q_d, dq_d, ddq_d = _desired(scenario, n_steps)
    state = sim.state
    theta0 = controller.theta_hat
    out = []
    ref.run_reference(plant_c, ctl_c, state["q"][:2], state["dq"][:2], theta0[:2], q_d[:10],
                      dq_d[:10], ddq_d[:10], parallel=parallel)  # fmt: skip  # compile / load
    for _ in range(repeats):
        t0 = time.perf_counter()
        ref.run_reference(plant_c, ctl_c, state["q"], state["dq"], theta0, q_d, dq_d, ddq_d,
                          parallel=parallel)  # fmt: skip
        out.append((time.perf_counter() - t0) / (n_runs * n_steps) * 1e9)
    return out


class _SequentialMatmul(np.ndarray):
    """Diagnostic only: Gamma^-1 @ (Y^T s) summed in index order, as the reference loop sums.

    Put in place of the controller's gains.gamma_inv (a view), it replaces the BLAS
    product of the adaptation step and nothing else, to show that BLAS's summation
    order (blocking, FMA) is the only difference between the two paths.
    """

    def __matmul__(self, other):
        a, b = np.asarray(self), np.asarray(other)
        out = np.zeros((a.shape[0], *b.shape[1:]))
        for j in range(a.shape[1]):
            out += a[:, j, None] * b[j]
        return out


def verify(n_runs: int, duration: float) -> dict[str, dict[str, float]]:
    """Max abs / relative difference of final q, dq, theta_hat: vectorized vs compiled.

    Runs start off the trajectory by up to +-2 mm, with theta_hat(0) from 0.7 to 1.3 times
    nominal (the bounds stay inactive), or with theta_hat(0) = 0 (on the bounds: the
    projection of the adaptation step is active).
    """
    scenario = Scenario(log_every=LOG_EVERY)
    structure = scenario.structure()
    rng = np.random.default_rng(1)
    q0 = scenario.start()[0] + rng.uniform(-2e-3, 2e-3, (n_runs, 2))
    nominal = initial_theta(scenario, structure) * rng.uniform(0.7, 1.3, (n_runs, 1))
    n_steps = int(round(duration / scenario.dt))
    q_d, dq_d, ddq_d = _desired(scenario, n_steps)
    out = {}
    cases = (
        ("theta_hat(0) ~ nominal", nominal, False),
        ("  sequential Gamma sum", nominal, True),
        ("theta_hat(0) = 0", np.zeros_like(nominal), False),
        ("  sequential Gamma sum", np.zeros_like(nominal), True),
    )
    for label, theta0, sequential in cases:
        _, sim, controller = _campaign(n_runs, q0=q0, theta0=theta0, sequential_gamma=sequential)
        ref, plant_c, ctl_c = _reference_inputs(scenario, sim, controller)
        state0, theta_start = sim.state, controller.theta_hat  # theta_hat(0) after the bounds
        simulate(sim, controller, scenario.trajectory, duration, log_every=LOG_EVERY)
        q, dq, theta, diverged = ref.run_reference(
            plant_c, ctl_c, state0["q"], state0["dq"], theta_start, q_d, dq_d, ddq_d
        )
        final = sim.state
        theta_pkg = controller.theta_hat
        row = {}
        pairs = (("q", final["q"], q), ("dq", final["dq"], dq), ("theta", theta_pkg, theta))
        for name, a, b in pairs:
            diff = np.abs(a - b)
            row[name + "_abs"] = float(diff.max())
            row[name + "_rel"] = float(diff.max() / np.abs(a).max())
            row[name + "_identical"] = float(np.array_equal(a, b))
        row["diverged"] = float(np.any(diverged >= 0))
        out[(len(out), label)] = row
    return out


# -- solve_ivp baseline -----------------------------------------------------------------------
def _plant_rhs_factory(params):
    """Continuous rigid XY-table, friction sgn(v) -> tanh(v / V_SMOOTH): y = [q, v]."""
    ax = params.axes
    m = np.array([a.mass for a in ax])
    b = np.array([a.rotor_inertia for a in ax])
    m_load = np.array([m[0] + m[1] + b[0], m[1] + b[1]])  # M = diag(m_x + m_y + b_x, m_y + b_y)
    fc = np.array([a.coulomb_pos for a in ax])
    fsq = np.array([a.sqrt_pos for a in ax])
    fv = np.array([a.viscous_pos for a in ax])
    a_sin = np.array([a.periodic_sin_pos for a in ax])
    a_cos = np.array([a.periodic_cos_pos for a in ax])
    w = np.array([a.spatial_frequency for a in ax])

    def rhs(t, y, f):
        q, v = y[:2], y[2:]
        # M ddq = f - (F_c tanh(v/v_s) + F_sqrt sqrt|v| sgn v + F_v v) - A_s sin(wq) - A_c cos(wq)
        friction = fc * np.tanh(v / V_SMOOTH) + fsq * np.copysign(np.sqrt(np.abs(v)), v) + fv * v
        ddq = (f - friction - a_sin * np.sin(w * q) - a_cos * np.cos(w * q)) / m_load
        return np.concatenate((v, ddq))

    return rhs


def time_solve_ivp(n_runs: int, duration: float) -> tuple[list[float], float, int]:
    """ns per run-step of each run, the max |q| difference to the vectorized path, nfev."""
    scenario = Scenario(log_every=LOG_EVERY)
    structure = scenario.structure()
    theta0 = initial_theta(scenario, structure)
    rhs = _plant_rhs_factory(scenario.plant)
    n_steps = int(round(duration / scenario.dt))
    q_d, dq_d, ddq_d = _desired(scenario, n_steps)
    start_q, start_dq = scenario.start()
    per_run, q_final, nfev = [], None, 0
    for _ in range(n_runs):
        controller = build_controller(scenario, structure, theta0[None])
        y = np.concatenate((start_q, start_dq))
        t0 = time.perf_counter()
        for k in range(n_steps):
            t = k * scenario.dt
            out = controller.step(t, y[None, :2], y[None, 2:], q_d[k], dq_d[k], ddq_d[k])
            sol = solve_ivp(rhs, (t, t + scenario.dt), y, method="RK45", rtol=RTOL, atol=ATOL,
                            args=(out.f[0],))  # fmt: skip
            y = sol.y[:, -1]
            nfev += sol.nfev
        per_run.append((time.perf_counter() - t0) / n_steps * 1e9)
        q_final = y[:2]
    # the same closed loop through the package (set-valued friction, sub-stepped Euler)
    _, sim, controller = _campaign(1)
    simulate(sim, controller, scenario.trajectory, duration, log_every=LOG_EVERY)
    q_diff = float(np.abs(sim.state["q"][0] - q_final).max())
    return per_run, q_diff, nfev // (n_runs * n_steps)


# -- report -----------------------------------------------------------------------------------
def _cpu_seconds() -> tuple[float, float]:
    """(CPU time of the whole machine, of this process and its reaped children) [s]."""
    fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    user, nice, system, _idle, _iowait, irq, softirq, steal = fields[:8]
    machine = (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return machine, me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _others_cpu() -> float:
    """CPU time used so far by processes other than this one and its reaped children [s]."""
    machine, mine = _cpu_seconds()
    return machine - mine


class _Others:
    """How many cores other processes kept busy, on average, since this was made."""

    def __init__(self) -> None:
        self.t, self.cpu = time.perf_counter(), _others_cpu()

    def cores(self) -> float:
        return (_others_cpu() - self.cpu) / max(time.perf_counter() - self.t, 1e-9)

    def note(self) -> str:
        cores = self.cores()
        return f"  [other processes: {cores:.2f} cores busy]" if cores >= 0.05 else ""


def machine_line() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba
    import scipy

    return (
        f"machine: {cpu}, {os.cpu_count()} logical cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}"
    )


def _med_min(xs: list[float]) -> str:
    return f"median {statistics.median(xs):8.1f}, min {min(xs):8.1f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 runs x 5 s, smaller side runs")
    ap.add_argument("--runs", type=int, default=None, help="runs of the full campaign (1000)")
    ap.add_argument("--duration", type=float, default=None, help="campaign length [s] (20)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the short measurements")
    args = ap.parse_args(argv)
    n_runs = args.runs or (200 if args.quick else 1000)
    duration = args.duration or (5.0 if args.quick else 20.0)
    short_runs, short_dur = (200, 1.0) if args.quick else (1000, 2.0)
    ivp_runs, ivp_dur = (2, 0.5) if args.quick else (3, 1.0)
    reps = args.repeats
    scenario = Scenario(log_every=LOG_EVERY)
    n_steps = int(round(duration / scenario.dt))
    short_steps = short_runs * int(round(short_dur / scenario.dt))
    short = f"{short_runs} x {short_dur:g} s"
    print(machine_line())
    machine0 = _cpu_seconds()[0]
    time.sleep(1.0)
    busy = _cpu_seconds()[0] - machine0
    print(f"other processes at start: {busy:.2f} cores busy (1 s sample; 0 = quiet machine)")
    wall0, (machine0, mine0) = time.perf_counter(), _cpu_seconds()
    print(
        f"campaign: Scenario() = XY-table on the circle (r = {scenario.trajectory.radius} m), "
        "adaptive Slotine-Li (task_gains: full 12x12 Gamma^-1, physical bounds),\n"
        f"  dt = {scenario.dt} s, n_substeps = {scenario.n_substeps}, log_every = {LOG_EVERY}; "
        "run-step = one control period of one run (controller + n_substeps plant sub-steps)"
    )

    # 1. the full campaign, 1 process and 2 workers
    print(f"\n[1] vectorized campaign, {n_runs} runs x {duration:g} s "
          f"({n_runs * n_steps:.3g} run-steps)")  # fmt: skip
    full = full_campaign(n_runs, duration)
    one, parts = full["one"], full["parts"]
    rs_one = n_runs * n_steps / one["wall"]
    mib = 2.0**20
    print(f"  1 process : simulate() {one['wall']:.2f} s wall, {rs_one / 1e6:.3f} M run-steps/s, "
          f"{1e9 / rs_one:.0f} ns/run-step (set-up {one['setup']:.2f} s not included)"
          f"{full['note_1']}")  # fmt: skip
    how = (
        "peak RSS during simulate() (VmHWM reset before it) minus RSS before"
        if one["rss_method"] == "VmHWM"
        else "ru_maxrss growth during simulate()"
    )
    peak = (one["rss_peak"] - one["rss_before"]) / mib
    print(f"              peak memory {peak:.0f} MiB: {how}, worker "
          f"process\n              (RSS before {one['rss_before'] / mib:.0f} MiB, mostly "
          f"imports; logged arrays {one['log_bytes'] / mib:.0f} MiB)")  # fmt: skip
    rs_two = n_runs * n_steps / full["wall_2"]
    mem2 = " / ".join(f"{(p['rss_peak'] - p['rss_before']) / mib:.0f}" for p in parts)
    in_sim = " / ".join(f"{p['wall']:.2f}" for p in parts)
    print(f"  2 workers : {full['wall_2']:.2f} s wall, {rs_two / 1e6:.3f} M run-steps/s "
          f"({len(full['pids'])} processes x {n_runs // 2} runs; simulate() {in_sim} s;\n"
          f"              includes per-worker set-up, excludes forking the pool "
          f"{full['pool_start']:.2f} s; peak memory {mem2} MiB per worker)"
          f"{full['note_2']}")  # fmt: skip

    # short vectorized runs, the size of the compiled ones
    _time_vectorized(short_runs, 0.2)  # warm-up
    others = _Others()
    vec = [_time_vectorized(short_runs, short_dur) / short_steps * 1e9 for _ in range(reps)]
    print(f"  {short:10s}: ns/run-step {_med_min(vec)} ({reps} repeats, 1 process)"
          f"{others.note()}")  # fmt: skip

    # the per-period cost that does not depend on the batch size (why 2 x 500 is not 2x)
    half_runs = short_runs // 2
    others = _Others()
    per_period = [_time_vectorized(1, 0.5) / 500 * 1e6 for _ in range(3)]
    vec_half = [
        _time_vectorized(half_runs, short_dur) / (short_steps // 2) * 1e9 for _ in range(3)
    ]
    print(f"  batch size: 1 run {statistics.median(per_period):.0f} us per period (the cost of "
          f"the numpy calls themselves); {half_runs} runs {statistics.median(vec_half):.0f} "
          f"ns/run-step{others.note()}")  # fmt: skip

    # 2. the compiled reference and the check that it computes the same numbers
    print(f"\n[2] compiled reference (numba, final state only), {short}")
    t0 = time.perf_counter()
    others = _Others()
    comp = time_compiled(short_runs, short_dur, reps, parallel=False)
    print(f"  1 thread  : ns/run-step {_med_min(comp)} ({reps} repeats; with compile or cache "
          f"load {time.perf_counter() - t0:.1f} s in all)"
          f"{others.note()}")  # fmt: skip
    others = _Others()
    comp2 = time_compiled(short_runs, short_dur, reps, parallel=True)
    print(f"  2 threads : ns/run-step {_med_min(comp2)} (prange over runs; wall / run-steps)"
          f"{others.note()}")  # fmt: skip
    print("  same numbers? 4 runs x 2 s (starts perturbed); final state, max |diff| "
          "(relative: / max |value|):")  # fmt: skip
    for (_, label), row in verify(4, 2.0).items():
        cells = []
        for n in ("q", "dq", "theta"):
            same = " identical" if row[n + "_identical"] else ""
            cells.append(f"{n} {row[n + '_abs']:.1e} ({row[n + '_rel']:.1e}){same}")
        print(f"    {label:24s}: {', '.join(cells)}{'  DIVERGED' if row['diverged'] else ''}")

    # 3. solve_ivp
    print(f"\n[3] solve_ivp baseline (RK45, rtol {RTOL:g}, atol {ATOL:g}, sgn(v) -> "
          f"tanh(v / {V_SMOOTH:g} m/s)), {ivp_runs} runs x {ivp_dur:g} s, run by run")  # fmt: skip
    others = _Others()
    ivp, q_diff, nfev = time_solve_ivp(ivp_runs, ivp_dur)
    print(f"  ns/run-step {_med_min(ivp)} over the runs; {nfev} RHS calls per period; "
          f"|q - q_package| {q_diff:.1e} m at {ivp_dur:g} s"
          f"{others.note()}")  # fmt: skip

    # 4. ratios and summary
    vec_med, comp_med, comp2_med, ivp_med = (statistics.median(x) for x in (vec, comp, comp2, ivp))
    full_ns = 1e9 / rs_one
    r_comp, r_ivp = vec_med / comp_med, ivp_med / vec_med
    scaled = full["wall_2"] * 20000 / n_steps
    print("\n[4] summary (ns per run-step; median over repeats where repeated)")
    rows = [
        ("vectorized, full campaign, 1 process", full_ns, f"{one['wall']:.2f} s wall"),
        ("vectorized, full campaign, 2 workers", 1e9 / rs_two, f"{full['wall_2']:.2f} s wall"),
        (f"vectorized, {short}, 1 process", vec_med, f"min {min(vec):.1f}"),
        (f"vectorized, {half_runs} x {short_dur:g} s, 1 process", statistics.median(vec_half),
         f"min {min(vec_half):.1f}"),  # fmt: skip
        (f"compiled (numba), {short}, 1 thread", comp_med, f"min {min(comp):.1f}"),
        (f"compiled (numba), {short}, 2 threads", comp2_med, f"min {min(comp2):.1f}"),
        (f"solve_ivp, {ivp_runs} x {ivp_dur:g} s, per run", ivp_med, f"min {min(ivp):.0f}"),
    ]
    print(f"  {'path':44s} {'ns/run-step':>12s} {'run-steps/s':>12s}  note")
    for name, ns, note in rows:
        print(f"  {name:44s} {ns:12.1f} {1e9 / ns:12.3g}  {note}")
    verdict = {True: "met", False: "NOT met"}
    print(f"  vectorized / compiled, 1 core each ({short}) : {r_comp:7.2f} x  "
          f"(target <= 5)    {verdict[r_comp <= 5]}")  # fmt: skip
    print(f"  full campaign (1 process) / compiled        : {full_ns / comp_med:7.2f} x")
    print(f"  solve_ivp / vectorized, per run-step        : {r_ivp:7.0f} x  "
          f"(target >= 1000) {verdict[r_ivp >= 1000]}")  # fmt: skip
    if n_runs == 1000:  # time is linear in the duration, not in the runs
        tag = "" if n_steps == 20000 else f", scaled from {duration:g} s"
        print(f"  1000 runs x 20 s on 2 cores (2 workers)     : {scaled:7.2f} s  "
              f"(target < 10 s)  {verdict[scaled < 10]}{tag}")  # fmt: skip
        print(f"    the same with forking the pool            : "
              f"{scaled + full['pool_start']:7.2f} s")  # fmt: skip
    else:
        print(f"  1000 runs x 20 s on 2 cores                 : not measured (--runs {n_runs}; "
              "the cost per run-step depends on the batch size)")  # fmt: skip
    machine1, mine1 = _cpu_seconds()
    others = (machine1 - machine0) - (mine1 - mine0)
    wall = time.perf_counter() - wall0
    print(f"  other processes used {others:.1f} core-s of CPU during the {wall:.0f} s run "
          "(0 = undisturbed)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
