"""Conventional controllers: PID / PD with nominal feed-forward on the simulated plant."""

from __future__ import annotations

import numpy as np
import pytest

from plant.controllers import PDController, PIDController
from plant.model import inverse_dynamics, two_link_arm, xy_table, xy_table_realistic
from plant.sim import PlantSim, simulate
from plant.trajectories import Circle, VaryingCircle

KP, KD, KI = (9000.0, 3000.0), (300.0, 100.0), (90000.0, 30000.0)


def _run(controller, params, *, duration: float = 4.0, trajectory=None, n_runs: int = 1):
    traj = trajectory or Circle()
    sim = PlantSim(params, n_runs=n_runs, q0=traj.sample(np.zeros(1))[0][0], seed=3)
    res = simulate(sim, controller, traj, duration)
    return res.t, res.error()


def test_pd_and_pid_track_the_circle_with_a_bounded_error() -> None:
    for ctl in (PDController(kp=KP, kd=KD), PIDController(kp=KP, ki=KI, kd=KD)):
        t, e = _run(ctl, xy_table())
        settled = t >= 1.0
        # measured 5.4 mm (PD) and 3.9 mm (PID) at most: friction 8-18 N over K_p 9000 N/m
        assert np.abs(e[:, settled]).max() < 8e-3
        assert np.all(np.isfinite(e))


def test_integral_removes_a_constant_offset() -> None:
    plant = xy_table(offset_x=15.0, offset_y=-5.0)  # a cable carrier, a tilt [N]
    _, e_pd = _run(PDController(kp=KP, kd=KD), plant, duration=6.0)
    t, e_pid = _run(PIDController(kp=KP, ki=KI, kd=KD), plant, duration=6.0)
    last = t >= 2.0  # two whole turns of the circle
    mean_pd = e_pd[0, last].mean(axis=0)
    mean_pid = e_pid[0, last].mean(axis=0)
    # PD: the offset (a load force) stays as a mean error near offset / K_p
    # (measured 1.64 mm and -1.68 mm against 1.67 mm)
    np.testing.assert_allclose(mean_pd, [15.0 / 9000.0, -5.0 / 3000.0], rtol=0.05)
    # PID: the integral supplies the offset; the mean error falls by > 20 x (measured
    # 0.05 mm on x, where the friction of the circle is not symmetric in the turn, 0 on y)
    assert np.all(np.abs(mean_pid) < np.abs(mean_pd) / 20.0)


@pytest.mark.slow
def test_nominal_feed_forward_reduces_the_tracking_error() -> None:
    for traj in (Circle(), VaryingCircle(swing_period=4.0)):
        # the feed-forward uses the nominal (rigid, model-matched) table; the plant is
        # the realistic one, so the feed-forward is good but not exact
        plant = xy_table_realistic()
        t, e_pd = _run(PDController(kp=KP, kd=KD), plant, trajectory=traj, duration=3.0)
        _, e_ff = _run(
            PDController(kp=KP, kd=KD, params=xy_table()), plant, trajectory=traj, duration=3.0
        )
        settled = t >= 1.0
        rms_pd = np.sqrt(np.mean(e_pd[:, settled] ** 2))
        rms_ff = np.sqrt(np.mean(e_ff[:, settled] ** 2))
        # measured ratio ~0.15 on the circle
        assert rms_ff < 0.35 * rms_pd


def test_runs_are_independent_and_vectorized() -> None:
    ctl = PIDController(kp=KP, ki=KI, kd=KD, params=xy_table())
    q = np.array([[0.0, 0.0], [0.01, -0.02], [0.0, 0.0]])
    zero = np.zeros(2)
    q_d = np.array([0.005, 0.0])
    for _ in range(3):
        out = ctl.step(0.0, q, np.zeros_like(q), q_d, zero, zero)
    assert out.f.shape == (3, 2)
    np.testing.assert_allclose(out.f[0], out.f[2], rtol=0, atol=0)
    # I after 3 periods = 3 dt e, per run
    np.testing.assert_allclose(ctl.integral, 3e-3 * (q_d - q), rtol=1e-12)
    ctl.reset()
    np.testing.assert_allclose(ctl.integral, 0.0, atol=0)
    # a single (n_dof,) run gives (n_dof,) forces, the same as the batched first run
    single = PIDController(kp=KP, ki=KI, kd=KD, params=xy_table())
    for _ in range(3):
        one = single.step(0.0, q[0], np.zeros(2), q_d, zero, zero)
    assert one.f.shape == (2,)
    np.testing.assert_allclose(one.f, out.f[0], rtol=1e-12)


def test_anti_windup_stops_the_integral_while_saturated() -> None:
    ctl = PIDController(kp=1000.0, ki=1000.0, kd=0.0, dt=0.01, force_limit=5.0)
    z = np.zeros(1)
    for _ in range(50):  # e = 0.1 m: f = 100 N wants far more than 5 N
        out = ctl.step(0.0, z, z, np.array([0.1]), z, z)
    assert out.f[0] == 5.0
    assert ctl.integral[0] == 0.0  # never grew in the saturating direction
    out = ctl.step(0.0, z, z, np.array([-0.001]), z, z)  # e < 0 unwinds even when saturated
    assert ctl.integral[0] == pytest.approx(-1e-5)
    clamp = PIDController(kp=0.0, ki=100.0, kd=0.0, dt=0.1, integral_limit=2.0)
    for _ in range(100):
        out = clamp.step(0.0, z, z, np.array([1.0]), z, z)
    assert out.f[0] == pytest.approx(2.0)  # |K_i I| <= integral_limit
    assert clamp.integral[0] == pytest.approx(0.02)


@pytest.mark.parametrize("params", [xy_table(), xy_table_realistic(offset_x=2.0), two_link_arm()])
def test_feed_forward_is_the_nominal_inverse_dynamics(params) -> None:
    ctl = PDController(kp=0.0, kd=0.0, params=params)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, dq, ddq = rng.normal(size=(3, 2))
        np.testing.assert_allclose(
            ctl.feed_forward(q, dq, ddq), inverse_dynamics(params, q, dq, ddq), rtol=1e-12
        )
    batch = rng.normal(size=(3, 7, 2))
    np.testing.assert_allclose(
        ctl.feed_forward(*batch), inverse_dynamics(params, *batch), rtol=1e-12
    )
    np.testing.assert_allclose(PDController(kp=1.0, kd=1.0).feed_forward(*batch), 0.0, atol=0)


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: PDController(kp=-1.0, kd=1.0), "kp must be finite and >= 0"),
        (lambda: PDController(kp=1.0, kd=float("nan")), "kd must be"),
        (lambda: PDController(kp=(1.0, 2.0, 3.0), kd=1.0, params=xy_table()), "number of axes"),
        (lambda: PIDController(kp=1.0, ki=1.0, kd=1.0, dt=0.0), "dt must be > 0"),
        (lambda: PIDController(kp=1.0, ki=1.0, kd=1.0, force_limit=0.0), "force_limit must be"),
        (lambda: PIDController(kp=(1.0, 2.0), ki=(1.0, 2.0, 3.0), kd=1.0), "number of axes"),
        (lambda: PDController(kp=1.0, kd=1.0, params="xy"), "params must be PlantParams"),
    ],
)
def test_bad_settings_are_refused(factory, match: str) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        factory()
