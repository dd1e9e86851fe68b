"""Simulated recordings shared by the service tests (a break of y Coulomb friction)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

BREAK_SEGMENTS, BREAK_SEGMENT, BREAK_TRIM = 9, 14.0, 2.0  # [-], [s], [s]
BREAK_T = BREAK_SEGMENTS * BREAK_SEGMENT / 2.0  # 63 s
#: Machine config of the break recording: 2-s windows, baseline of the first 40 s.
BREAK_CONFIG = {"identification": {"window": 2.0}, "baseline": {"duration": 40.0}}


def break_recording(seed: int = 5):
    """126 s on the circle (XY-table, PD control, noisy force); y Coulomb doubles at 63 s.

    Simulated as 9 runs of 14 s in one batch (continuing the circle's periodic steady
    state), as tests/test_api_analysis.py does. Returns plant.recording.Samples.
    """
    from api.scenario import ControllerConfig, Scenario, run_scenario
    from plant.faults import AbruptFault
    from plant.model import xy_table
    from plant.recording import Samples
    from plant.trajectories import Circle

    plant = xy_table(force_noise_x=0.5, force_noise_y=0.5, encoder_resolution_x=1e-6,
                     encoder_resolution_y=1e-6)
    scenario = Scenario(plant=plant, trajectory=Circle(), controller=ControllerConfig(kind="pd"),
                        duration=BREAK_SEGMENT + BREAK_TRIM, seed=seed)
    faults = []
    for k in range(BREAK_SEGMENTS):
        lo = k * BREAK_SEGMENT
        if BREAK_T < lo:
            faults.append((AbruptFault(axis="y", parameter="coulomb", t_start=0.0, factor=2.0),))
        elif BREAK_T < lo + BREAK_SEGMENT:
            faults.append((AbruptFault(axis="y", parameter="coulomb",
                                       t_start=BREAK_TRIM + BREAK_T - lo, factor=2.0),))
        else:
            faults.append(())
    sim = run_scenario(scenario, faults_per_run=tuple(faults)).sim
    keep = sim.t >= BREAK_TRIM - 1e-9
    q = np.concatenate([sim.q[k][keep] for k in range(BREAK_SEGMENTS)])
    f = np.concatenate([sim.f[k][keep] for k in range(BREAK_SEGMENTS)])
    t = np.arange(q.shape[0]) * sim.dt
    return Samples(t=t, q=q, f=f, axis_names=sim.axis_names)


def cached_break_recording(folder: Path) -> Path:
    """The break recording as Parquet in `folder` (simulated once per folder)."""
    from plant.recording import write_recording

    path = folder / "break.parquet"
    if not path.exists():
        write_recording(break_recording(), path)
    return path


def batches(samples, size: int):
    """Samples-endpoint bodies of `size` samples each."""
    t = samples.t
    for k in range(0, t.shape[0], size):
        sl = slice(k, k + size)
        yield {"t": t[sl].tolist(),
               "axes": {a: {"q": samples.q[sl, j].tolist(), "f": samples.f[sl, j].tolist()}
                        for j, a in enumerate(samples.axis_names)}}


def synthetic_recording(path: Path, *, duration: float = 30.0, coulomb: float = 5.0,
                        seed: int = 0) -> Path:
    """A 1-axis recording of f = 4 ddq + Fc tanh(dq / 1e-3) + 20 dq + 0.2 N noise."""
    from plant.recording import Samples, write_recording

    t = np.arange(0.0, duration, 0.001)
    q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    dq = np.gradient(q, t, axis=0)
    f = 4.0 * np.gradient(dq, t, axis=0) + coulomb * np.tanh(dq / 1e-3) + 20.0 * dq
    f = f + np.random.default_rng(seed).normal(0.0, 0.2, f.shape)
    write_recording(Samples(t=t, q=q, f=f, axis_names=("x",)), path)
    return path


def step_estimates(seed: int = 4, *, duration: float = 240.0, t_step: float = 150.0):
    """Estimates at 10 Hz of a drive: coulomb_x 5 -> 6 N at t_step, viscous_x 20 N s/m."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 0.1)
    coulomb = 5.0 + rng.normal(0.0, 0.05, t.size) + 1.0 * (t >= t_step)
    viscous = 20.0 + rng.normal(0.0, 0.2, t.size)
    return t, {"coulomb_x": coulomb, "viscous_x": viscous}


#: Machine config of the estimates machines.
STEP_CONFIG = {"baseline": {"duration": 60.0}, "monitor": {"parameters": ["coulomb", "viscous"]}}
