"""The batched closed-loop simulator: one step by hand, physics, batching, errors."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from plant.faults import AbruptFault
from plant.model import (
    AXIS_FIELDS,
    PlantParams,
    kinetic_energy,
    potential_energy,
    two_link_arm,
    xy_table,
    xy_table_realistic,
)
from plant.sim import PlantSim, SimulationDiverged, simulate
from plant.trajectories import Circle


class PD:
    """A plain PD law (the simulator only needs `.step(...).f`)."""

    def __init__(self, kp: float, kd: float) -> None:
        self.kp, self.kd = kp, kd

    def step(self, t, q, dq, q_d, dq_d, ddq_d):
        return type("Step", (), {"f": self.kp * (q_d - q) + self.kd * (dq_d - dq)})()


def frictionless(params: PlantParams) -> PlantParams:
    zero = {
        n: 0.0
        for n in AXIS_FIELDS
        if n.startswith(("coulomb", "viscous", "sqrt", "periodic_s", "periodic_c"))
    }
    return replace(params, axes=tuple(replace(a, **zero) for a in params.axes))


def test_one_step_equals_hand_computed_numbers() -> None:
    p = xy_table()
    x, y = p.axes
    sim = PlantSim(p, n_substeps=1, dt=1e-3)
    sim.advance(np.array([[20.0, 2.0]]))
    # x: m = 10 + 3 + 0.8; at q = 0 the periodic force is A_cos = 0.5 N; Coulomb 8 N is overcome:
    # v = h (20 - 0.5 - 8) / 13.8.  y: the periodic force at q = 0 is A_cos = -0.8 N, so
    # |2 + 0.8| = 2.8 N < 4 N static friction: y stays at rest.
    m_x = x.mass + y.mass + x.rotor_inertia
    v_x = 1e-3 * (20.0 - 0.5 - 8.0) / m_x
    st = sim.state
    np.testing.assert_allclose(st["dq"][0], [v_x, 0.0], rtol=1e-14, atol=0)
    np.testing.assert_allclose(st["q"][0], [1e-3 * v_x, 0.0], rtol=1e-14, atol=0)


def test_static_friction_holds_below_breakaway_exactly() -> None:
    p = xy_table(periodic_sin_x=0.0, periodic_cos_x=0.0, periodic_sin_y=0.0, periodic_cos_y=0.0)
    sim = PlantSim(p, q0=[0.5, 0.5])
    for _ in range(500):
        sim.advance(np.array([[7.9, -3.9]]))  # just under Coulomb 8 N and 4 N
    np.testing.assert_array_equal(sim.state["dq"], 0.0)
    np.testing.assert_array_equal(sim.state["q"], [[0.5, 0.5]])


class Zero:
    """No input at all."""

    def step(self, t, q, dq, q_d, dq_d, ddq_d):
        return type("Step", (), {"f": np.zeros_like(q)})()


class Hold:
    """A trajectory that stays put (the zero-input runs need one for the signature)."""

    n_dof = 2

    def sample(self, t: np.ndarray):
        z = np.zeros((t.size, 2))
        return z, z, z


@pytest.mark.slow
def test_frictionless_arm_conserves_energy_within_tolerance() -> None:
    """Symplectic Euler: energy error bounded and first order in h (measured 0.55 % / 0.14 %)."""
    arm = frictionless(two_link_arm())
    drift = {}
    for n_sub in (4, 16):
        sim = PlantSim(arm, q0=[0.3, 0.5], dq0=[1.0, -2.0], n_substeps=n_sub)
        res = simulate(sim, Zero(), Hold(), 3.0)  # 3 s swinging under gravity, no input
        energy = kinetic_energy(arm, res.q[0], res.v[0]) + potential_energy(arm, res.q[0])
        drift[n_sub] = float(np.abs(energy - energy[0]).max() / energy[0])
    assert drift[4] < 0.008
    assert drift[16] < 0.002
    assert drift[4] / drift[16] > 2.5  # first-order convergence in h


def test_friction_dissipates_and_the_axis_comes_to_rest() -> None:
    p = xy_table()
    sim = PlantSim(p, q0=[0.5, 0.5], dq0=[0.6, -0.4])
    energy = []
    for _ in range(3000):
        s = sim.state
        energy.append(float(kinetic_energy(p, s["q"][0], s["dq"][0])))
        sim.advance(np.zeros((1, 2)))
    energy = np.array(energy)
    # the periodic disturbance is conservative, so total energy may not be monotone, but the
    # kinetic energy must vanish for good (static friction exceeds the periodic force)
    assert energy[0] > 1.0
    np.testing.assert_array_equal(sim.state["dq"], 0.0)
    assert energy[-1] == 0.0


def test_batch_equals_run_by_run() -> None:
    p = xy_table()
    circle = Circle()
    q0 = circle.sample(np.zeros(1))[0][0]
    faults = [
        [],
        [AbruptFault(axis="y", parameter="coulomb", t_start=0.5, factor=2.0)],
        [AbruptFault(axis="x", parameter="viscous", t_start=0.2, delta=5.0)],
    ]
    batch = simulate(PlantSim(p, n_runs=3, q0=q0, faults=faults), PD(4000.0, 300.0), circle, 1.0)
    for run, f in enumerate(faults):
        single = simulate(PlantSim(p, q0=q0, faults=f), PD(4000.0, 300.0), circle, 1.0)
        np.testing.assert_allclose(batch.q[run], single.q[0], rtol=0, atol=1e-13)
        np.testing.assert_allclose(batch.f[run], single.f[0], rtol=0, atol=1e-9)
    assert np.abs(batch.q[1] - batch.q[0]).max() > 1e-5  # the fault made a difference


def test_substeps_converge() -> None:
    """Two sub-steps (the default) track the circle within 0.5 % of a 32-sub-step run."""
    p, circle = xy_table(), Circle()
    q0, dq0 = (a[0] for a in circle.sample(np.zeros(1))[:2])
    err = {}
    for n_sub in (2, 32):
        res = simulate(
            PlantSim(p, q0=q0, dq0=dq0, n_substeps=n_sub), PD(4000.0, 300.0), circle, 2.0
        )
        err[n_sub] = res.error()[0]
    rms = {k: float(np.sqrt((v**2).mean())) for k, v in err.items()}
    assert abs(rms[2] - rms[32]) / rms[32] < 0.005
    assert np.abs(err[2] - err[32]).max() < 0.02 * np.abs(err[32]).max()


def test_encoder_quantizes_and_velocity_is_a_backward_difference() -> None:
    p = xy_table(encoder_resolution_x=1e-5, encoder_resolution_y=1e-5)
    sim = PlantSim(p, q0=[0.5, 0.5], dq0=[0.3, 0.1])
    prev = sim.measure().q
    sim.advance(np.zeros((1, 2)))
    m = sim.measure()
    np.testing.assert_allclose(m.q / 1e-5, np.round(m.q / 1e-5), rtol=0, atol=1e-6)
    np.testing.assert_allclose(m.dq, (m.q - prev) / 1e-3, rtol=1e-12, atol=1e-12)


def test_noise_is_seeded() -> None:
    p = xy_table(force_noise_x=0.5, force_noise_y=0.5, velocity_noise_x=1e-3, velocity_noise_y=1e-3)

    def run(seed: int) -> np.ndarray:
        sim = PlantSim(p, n_runs=2, q0=[0.5, 0.5], seed=seed)
        out = []
        for _ in range(50):
            out.append(sim.measure().dq)
            sim.advance(np.full((2, 2), 10.0))
        return np.array(out)

    np.testing.assert_array_equal(run(7), run(7))
    assert np.abs(run(7) - run(8)).max() > 1e-4


def test_compliant_transmission_resonates_near_the_predicted_frequency() -> None:
    """Free motor-load oscillation of the belt: omega = sqrt(k (1/b + 1/m))."""
    p = frictionless(
        xy_table_realistic(
            encoder_resolution_x=0.0,
            encoder_resolution_y=0.0,
            force_noise_x=0.0,
            force_noise_y=0.0,
            damping_x=0.0,
            damping_y=0.0,
        )
    )
    sim = PlantSim(p, n_substeps=16)
    sim._theta = sim._theta + np.array([[1e-5, 0.0]])  # stretch the x belt by 10 um
    log = []
    for _ in range(400):
        log.append(sim.state["q_motor"][0, 0] - sim.state["q"][0, 0])
        sim.advance(np.zeros((1, 2)))
    x, y = p.axes
    omega = math.sqrt(x.stiffness * (1 / x.rotor_inertia + 1 / (x.mass + y.mass)))
    spectrum = np.abs(np.fft.rfft(np.array(log)))
    freq = np.fft.rfftfreq(len(log), 1e-3)
    assert abs(freq[np.argmax(spectrum)] - omega / (2 * math.pi)) < 3.0  # [Hz], 2.5 Hz bins


def test_too_long_substep_is_refused_with_the_limit() -> None:
    p = xy_table_realistic(stiffness_x=5e6)
    with pytest.raises(ValueError, match=r"n_substeps >= \d+"):
        PlantSim(p, n_substeps=1)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "dt must be > 0"),
        ({"n_substeps": 0}, "n_substeps must be an integer >= 1"),
        ({"q0": [np.nan, 0.0]}, "q0 must be finite"),
    ],
)
def test_bad_simulator_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PlantSim(xy_table(), **kwargs)


def test_divergence_stops_with_time_run_and_axis() -> None:
    circle = Circle()
    sim = PlantSim(xy_table(), n_runs=2, q0=circle.sample(np.zeros(1))[0][0])
    with pytest.raises(
        SimulationDiverged, match=r"diverged at t = [\d.]+ s in run \d, axis '[xy]'"
    ):
        simulate(sim, PD(1e9, 1e7), circle, 1.0)


def test_fault_changes_the_plant_at_its_time() -> None:
    sim = PlantSim(
        xy_table(), faults=[AbruptFault(axis="y", parameter="coulomb", t_start=0.0105, factor=3.0)]
    )
    for _ in range(10):
        sim.advance(np.zeros((1, 2)))
    assert sim.true_params().axis("y").coulomb_pos == 4.0  # t = 0.010 s
    sim.advance(np.zeros((1, 2)))
    assert sim.true_params().axis("y").coulomb_pos == 12.0  # t = 0.011 s


def _free_mass(**fields: float) -> PlantParams:
    """One frictionless independent axis of 2 kg (rotor 0.5 kg) with extra fields."""
    from plant.model import AxisParams

    axis = AxisParams.symmetric(mass=2.0, rotor_inertia=0.5, coulomb=0.0, viscous=0.0, **fields)
    return PlantParams(mechanism="independent", axis_names=("x",), axes=(axis,))


def test_backlash_lets_the_motor_move_without_the_load() -> None:
    p = _free_mass(stiffness=1e5, damping=0.0, backlash=2e-3)
    sim = PlantSim(p, n_substeps=8)
    for _ in range(20):  # 1 N on the 0.5 kg rotor: 0.4 mm in 20 ms, inside the 1 mm half-gap
        sim.advance(np.array([[1.0]]))
    s = sim.state
    assert 3e-4 < s["q_motor"][0, 0] < 1e-3
    assert s["q"][0, 0] == 0.0 and s["dq"][0, 0] == 0.0  # the load has not been touched
    for _ in range(200):  # through the gap: now the load follows
        sim.advance(np.array([[1.0]]))
    assert sim.state["q"][0, 0] > 1e-3


def test_actuator_lag_is_first_order() -> None:
    """v(t) = (f/m) (t - tau (1 - exp(-t/tau))) for a step command through the lag."""
    tau, f, m = 0.02, 5.0, 2.5
    sim = PlantSim(_free_mass(actuator_lag=tau), n_substeps=4)
    for _ in range(60):
        sim.advance(np.array([[f]]))
    t = 0.06
    expected = f / m * (t - tau * (1 - np.exp(-t / tau)))
    np.testing.assert_allclose(sim.state["dq"][0, 0], expected, rtol=0.01)


def test_force_saturation_limits_the_applied_and_logged_force() -> None:
    class Big:
        def step(self, t, q, dq, q_d, dq_d, ddq_d):
            return type("Step", (), {"f": np.full_like(q, 1e4)})()

    class Still:
        n_dof = 1

        def sample(self, t: np.ndarray):
            z = np.zeros((t.size, 1))
            return z, z, z

    res = simulate(PlantSim(_free_mass(force_limit=50.0)), Big(), Still(), 0.1)
    np.testing.assert_array_equal(res.f, 50.0)
    np.testing.assert_allclose(res.v[0, -1, 0], 50.0 / 2.5 * 0.099, rtol=1e-9)


def test_offset_and_second_spatial_frequency_act_on_the_load() -> None:
    w2 = 2 * np.pi / 0.05
    p = _free_mass(offset=2.0, periodic2_sin=0.0, periodic2_cos=1.5, spatial_frequency_2=w2)
    sim = PlantSim(p, n_substeps=1)
    sim.advance(np.array([[0.0]]))
    # at q = 0: load force = offset + A2_cos cos(0) = 3.5 N, opposing: v = -h 3.5 / 2.5
    np.testing.assert_allclose(sim.state["dq"][0, 0], -1e-3 * 3.5 / 2.5, rtol=1e-12)


def test_position_friction_and_coupling_act_in_the_simulation() -> None:
    """Sliding at constant force: the extra friction inside the interval and the coupling
    force from the other axis's velocity slow the axis by (force / mass) * time."""
    from plant.model import xy_table

    base = xy_table(periodic_sin_x=0.0, periodic_cos_x=0.0, periodic_sin_y=0.0,
                    periodic_cos_y=0.0, sqrt_x=0.0, sqrt_y=0.0)
    p = base.with_axis("y", position_friction=2.0, position_friction_start=0.0,
                       position_friction_end=1.0, coupling=10.0, coupling_axis=0.0)
    sims = [PlantSim(x, q0=[0.5, 0.5], dq0=[0.2, 0.3], n_substeps=4) for x in (base, p)]
    for sim in sims:
        for _ in range(20):
            sim.measure()
            sim.advance(np.array([[20.0, 20.0]]))
    dv = sims[1].state["dq"][0, 1] - sims[0].state["dq"][0, 1]
    m_y = 3.0 + 0.33
    # 2 N more friction and 10 N s/m * ~0.2 m/s coupling over 20 ms on 3.33 kg
    expected = -(2.0 + 10.0 * sims[0].state["dq"][0, 0]) / m_y * 0.02
    assert dv == pytest.approx(expected, rel=0.05)
