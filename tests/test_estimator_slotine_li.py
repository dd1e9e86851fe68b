"""The Slotine-Li controller: gains (seed section 3.5), the law (eqs. 2-4), convergence."""

from __future__ import annotations

import numpy as np
import pytest

from api.scenario import ControllerConfig, Scenario, run_scenario
from api.truth import friction_curve_error, nominal_theta
from estimator.regressor import ModelStructure
from estimator.slotine_li import (
    SlotineLiController,
    SlotineLiGains,
    default_gains,
    physical_bounds,
    task_gains,
)
from plant.model import two_link_arm
from plant.trajectories import Circle, MultiSine

ONE_AXIS = ModelStructure(axis_names=("x",), spatial_frequency=(50.0,))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"k_v": [[1.0, 2.0], [2.0, 1.0]]},
            r"k_v must be positive definite \(seed section 3.5\), got smallest eigenvalue -1",
        ),
        ({"lam": -3.0}, r"lam must be positive definite .* smallest eigenvalue -3"),
        ({"k_v": [[1.0, 0.5], [0.0, 1.0]]}, "k_v must be symmetric"),
        (
            {"gamma_inv": np.diag([1.0] * 11 + [0.0])},
            "gamma_inv must be positive definite .* smallest eigenvalue 0",
        ),
        ({"k_v": [1.0, 2.0, 3.0]}, r"k_v as a diagonal must have shape \(2,\)"),
    ],
)
def test_gains_must_be_symmetric_positive_definite(kwargs: dict, match: str) -> None:
    values = {"lam": 20.0, "k_v": [300.0, 100.0], "gamma_inv": np.ones(12), "n_dof": 2} | kwargs
    with pytest.raises(ValueError, match=match):
        SlotineLiGains(**values)


def test_controller_checks_dimensions() -> None:
    gains = default_gains(ModelStructure())
    with pytest.raises(
        ValueError, match="gains are for n_dof=2, n_params=12; the model has n_dof=1, n_params=6"
    ):
        SlotineLiController(ONE_AXIS, gains, dt=1e-3, theta0=np.zeros(6))
    with pytest.raises(ValueError, match=r"theta0 must have shape \(12,\)"):
        SlotineLiController(ModelStructure(), gains, dt=1e-3, theta0=np.zeros(5))
    with pytest.raises(ValueError, match="dt must be > 0"):
        SlotineLiController(ModelStructure(), gains, dt=0.0, theta0=np.zeros(12))


def test_without_adaptation_and_estimates_it_is_a_pd_law() -> None:
    gains = SlotineLiGains(lam=[20.0, 30.0], k_v=[300.0, 100.0], gamma_inv=np.ones(12), n_dof=2)
    ctl = SlotineLiController(ModelStructure(), gains, dt=1e-3, theta0=np.zeros(12), adapt=False)
    rng = np.random.default_rng(0)
    q, dq = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    q_d, dq_d, ddq_d = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
    out = ctl.step(0.0, q, dq, q_d, dq_d, ddq_d)
    # f = K_v s, s = de + lam e
    expected = np.array([300.0, 100.0]) * ((dq_d - dq) + np.array([20.0, 30.0]) * (q_d - q))
    np.testing.assert_allclose(out.f, expected, rtol=1e-14)
    np.testing.assert_array_equal(out.theta_hat, 0.0)


def test_one_adaptation_step_by_hand() -> None:
    """theta_hat(+) = theta_hat + dt Gamma^-1 Y^T s, f = Y theta_hat + K_v s (eqs. 3, 4)."""
    rng = np.random.default_rng(1)
    s = ModelStructure()
    a = rng.normal(size=(12, 12))
    gamma_inv = a @ a.T + 12 * np.eye(12)
    gains = SlotineLiGains(lam=25.0, k_v=[200.0, 80.0], gamma_inv=gamma_inv, n_dof=2)
    theta0 = rng.uniform(0.5, 5.0, 12)
    ctl = SlotineLiController(s, gains, dt=1e-3, theta0=theta0)
    q, dq = np.array([0.4, 0.6]), np.array([0.1, -0.2])
    q_d, dq_d, ddq_d = np.array([0.41, 0.59]), np.array([0.12, -0.25]), np.array([1.0, -2.0])
    out = ctl.step(0.0, q, dq, q_d, dq_d, ddq_d)
    e, de = q_d - q, dq_d - dq
    sl = de + 25.0 * e
    y = s.regressor(q, dq, dq_d + 25.0 * e, ddq_d + 25.0 * de)
    np.testing.assert_allclose(out.s, sl, rtol=1e-14)
    np.testing.assert_allclose(out.f, y @ theta0 + np.array([200.0, 80.0]) * sl, rtol=1e-13)
    np.testing.assert_allclose(out.theta_hat, theta0 + 1e-3 * gamma_inv @ (y.T @ sl), rtol=1e-13)


def test_batched_controller_equals_one_controller_per_run() -> None:
    rng = np.random.default_rng(2)
    s = ModelStructure()
    for gains in (default_gains(s, k_v=[300.0, 100.0]), _circle_gains(s)):
        theta0 = rng.uniform(0, 5, (4, 12))
        batch = SlotineLiController(s, gains, dt=1e-3, theta0=theta0, bounds="physical")
        singles = [
            SlotineLiController(s, gains, dt=1e-3, theta0=theta0[i], bounds="physical")
            for i in range(4)
        ]
        for _ in range(20):
            q, dq = rng.normal(size=(4, 2)), rng.normal(size=(4, 2))
            target = rng.normal(size=(3, 2))
            out = batch.step(0.0, q, dq, *target)
            for i, ctl in enumerate(singles):
                one = ctl.step(0.0, q[i], dq[i], *target)
                np.testing.assert_allclose(out.f[i], one.f, rtol=1e-12, atol=1e-12)
                np.testing.assert_allclose(out.theta_hat[i], one.theta_hat, rtol=1e-12, atol=1e-12)


def _circle_gains(s: ModelStructure) -> SlotineLiGains:
    q, dq, ddq = Circle().sample(np.linspace(0, 2, 400))
    return task_gains(s, s.regressor(q, dq, dq, ddq), k_v=[300.0, 100.0])


def test_task_gains_whiten_the_task_information() -> None:
    """Gamma^-1 R = rate (1 + ridge) D^-1 (C + ridge)^-1 C D: near rate on C's strong directions."""
    s = ModelStructure()
    q, dq, ddq = Circle().sample(np.linspace(0, 2, 400))
    y = s.regressor(q, dq, dq, ddq)
    g = task_gains(s, y, k_v=[300.0, 100.0], adaptation_rate=2.0, ridge=0.05)
    k_inv = np.diag([1 / 300.0, 1 / 100.0])
    r = np.einsum("nki,kl,nlj->ij", y, k_inv, y) / y.shape[0]
    rates = np.sort(np.linalg.eigvals(g.gamma_inv @ r).real)
    assert rates[-1] < 2.0 * 1.05 + 1e-9
    assert np.sum(rates > 1.5) >= 8  # 8 of the 12 directions converge at > 1.5 1/s
    assert rates[0] > 0


def test_projection_keeps_estimates_physical() -> None:
    s = ModelStructure()
    ctl = SlotineLiController(s, _circle_gains(s), dt=1e-3, theta0=np.zeros(12), bounds="physical")
    lower, _ = physical_bounds(s)
    rng = np.random.default_rng(3)
    moved = np.zeros(12, dtype=bool)
    for _ in range(300):  # adversarial inputs that push every estimate around
        out = ctl.step(
            0.0, rng.normal(size=(8, 2)), rng.normal(size=(8, 2)), *rng.normal(size=(3, 2))
        )
        assert np.all(out.theta_hat >= lower - 1e-12)
        moved |= np.any(out.theta_hat != 0, axis=0)
    assert moved.all()


def test_task_gains_refuse_an_unexcited_task() -> None:
    s = ONE_AXIS
    z = np.zeros((10, 1))
    with pytest.raises(ValueError, match="does not excite inertia_x"):
        task_gains(s, s.regressor(z, z, z, z))


@pytest.mark.slow
def test_adaptation_converges_under_persistent_excitation() -> None:
    """From zero on a multisine, 30 s: the well-determined parameters converge and the
    tracking error shrinks; the sqrt coefficient (1/VIF about 0.006 on this motion) is
    the exception, so it is checked through the friction curve instead.

    Measured: inertia within 0.7 %, Coulomb 10 %, viscous 10 %, periodic 9 %, friction
    curve 1.1 %, RMS error 15x smaller in the last quarter than in the first.
    """
    sc = Scenario(
        trajectory=MultiSine(),
        controller=ControllerConfig(initial="zero"),
        duration=30.0,
        log_every=10,
    )
    res = run_scenario(sc)
    s = sc.structure()
    theta_nom, _ = nominal_theta(sc.plant, s, sc.trajectory, duration=30.0)
    final = res.sim.theta_hat[0, -1]
    rel = dict(zip(s.param_labels, (final - theta_nom) / np.abs(theta_nom), strict=True))
    for axis in ("x", "y"):
        assert abs(rel[f"inertia_{axis}"]) < 0.02
        assert abs(rel[f"coulomb_{axis}"]) < 0.15
        assert abs(rel[f"viscous_{axis}"]) < 0.15
        assert abs(rel[f"periodic_sin_{axis}"]) < 0.15 and abs(rel[f"periodic_cos_{axis}"]) < 0.15
    curve = friction_curve_error(sc.plant, s, final, np.abs(res.sim.dq_ref[0]).max(axis=0))
    assert max(curve.values()) < 0.02
    e = res.sim.error()[0]
    n = e.shape[0]
    assert np.sqrt((e[-n // 4 :] ** 2).mean()) < np.sqrt((e[: n // 4] ** 2).mean()) / 10


@pytest.mark.slow
def test_adaptive_control_of_the_two_link_arm() -> None:
    """The interface is general: the arm's inertial parameters converge too (rate 1/s).

    Measured after 20 s from zero: link parameters within 10 %, gravity within 1 %,
    rotor inertia of j2 within 20 %.
    """
    sc = Scenario(
        plant=two_link_arm(),
        trajectory=MultiSine(center=(0.3, 0.8), amplitude=(0.6, 0.6)),
        controller=ControllerConfig(
            initial="zero", k_v=(20.0, 20.0), lam=20.0, adaptation_rate=1.0
        ),
        duration=20.0,
        log_every=10,
    )
    res = run_scenario(sc)
    s = sc.structure()
    theta_nom, _ = nominal_theta(sc.plant, s, sc.trajectory, duration=20.0)
    rel = dict(
        zip(s.param_labels, (res.sim.theta_hat[0, -1] - theta_nom) / np.abs(theta_nom), strict=True)
    )
    for name in ("link_inertia_1", "link_inertia_2", "link_coupling"):
        assert abs(rel[name]) < 0.15, name
    assert abs(rel["link_gravity_1"]) < 0.02 and abs(rel["link_gravity_2"]) < 0.02
    assert abs(rel["rotor_inertia_2"]) < 0.3
    e = res.sim.error()[0]
    n = e.shape[0]
    assert np.sqrt((e[-n // 4 :] ** 2).mean()) < np.sqrt((e[: n // 4] ** 2).mean()) / 5
