"""Desired trajectories: analytic derivatives and shapes."""

from __future__ import annotations

import numpy as np
import pytest

from plant.trajectories import Circle, MultiSine, PointToPoint


@pytest.mark.parametrize(
    "trajectory", [Circle(), PointToPoint(), MultiSine(), Circle(radius=0.1, angular_velocity=-2.0)]
)
def test_derivatives_match_finite_differences(trajectory) -> None:
    t = np.linspace(0.05, 6.0, 4001)
    h = 1e-6
    q, dq, ddq = trajectory.sample(t)
    q_p, dq_p, _ = trajectory.sample(t + h)
    q_m, dq_m, _ = trajectory.sample(t - h)
    scale_v = np.abs(dq).max()
    scale_a = np.abs(ddq).max()
    np.testing.assert_allclose((q_p - q_m) / (2 * h), dq, rtol=0, atol=1e-6 * scale_v + 1e-9)
    np.testing.assert_allclose((dq_p - dq_m) / (2 * h), ddq, rtol=0, atol=1e-5 * scale_a + 1e-8)
    assert q.shape == (t.size, trajectory.n_dof)


def test_circle_keeps_its_radius_and_speed() -> None:
    c = Circle(radius=0.2, angular_velocity=np.pi, center=(0.5, 0.5))
    q, dq, _ = c.sample(np.linspace(0, 2, 50))
    np.testing.assert_allclose(np.hypot(q[:, 0] - 0.5, q[:, 1] - 0.5), 0.2, rtol=1e-14)
    np.testing.assert_allclose(np.hypot(dq[:, 0], dq[:, 1]), 0.2 * np.pi, rtol=1e-14)


def test_point_to_point_rests_at_waypoints() -> None:
    p = PointToPoint(waypoints=((0.0, 0.0), (0.2, -0.1)), move_time=0.5, dwell_time=0.25)
    q, dq, ddq = p.sample(np.array([0.5, 0.6, 0.75, 1.25]))
    np.testing.assert_allclose(q[:3], [[0.2, -0.1]] * 3, atol=1e-15)
    np.testing.assert_allclose(dq[:3], 0.0, atol=1e-15)
    np.testing.assert_allclose(q[3], [0.0, 0.0], atol=1e-15)  # back at the start after the cycle


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: Circle(radius=-1.0), "radius must be > 0"),
        (lambda: PointToPoint(waypoints=((0.0,),)), "waypoints must be >= 2"),
        (lambda: MultiSine(frequencies=(0.0,)), "frequencies must be > 0"),
    ],
)
def test_bad_trajectories(factory, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        factory()


def test_time_must_be_a_vector() -> None:
    with pytest.raises(ValueError, match=r"t must have shape \(n_samples,\)"):
        Circle().sample(np.zeros((2, 2)))
