"""Desired trajectories: analytic derivatives and shapes."""

from __future__ import annotations

import numpy as np
import pytest

from plant.trajectories import Circle, Mixed, MultiSine, PointToPoint, VaryingCircle


@pytest.mark.parametrize(
    "trajectory",
    [
        Circle(),
        PointToPoint(),
        MultiSine(),
        Circle(radius=0.1, angular_velocity=-2.0),
        VaryingCircle(swing_period=3.0),
        VaryingCircle(swing=4.0, swing_period=2.5),  # reverses direction
        Mixed(segments=((Circle(), 2.0), (MultiSine(), 1.5), (PointToPoint(), 2.5))),
        Mixed(),
    ],
)
def test_derivatives_match_finite_differences(trajectory) -> None:
    t = (
        np.linspace(0.05, 40.0, 40001)
        if isinstance(trajectory, Mixed)
        else np.linspace(0.05, 6.0, 4001)
    )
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
        (lambda: VaryingCircle(swing_period=0.0), "swing_period must be > 0"),
        (lambda: VaryingCircle(angular_velocity=0.0, swing=0.0), "would not move"),
        (lambda: Mixed(segments=((Circle(), 0.5),)), "duration must be > blend_time"),
        (
            lambda: Mixed(
                segments=((Circle(), 2.0), (MultiSine(amplitude=(0.1,), center=(0.5,)), 2.0))
            ),
            "has 1 axes",
        ),
        (lambda: Mixed(segments=((Circle(),),)), r"must be \(trajectory, duration\)"),
        (lambda: Mixed(blend_time=0.0), "blend_time must be > 0"),
    ],
)
def test_bad_trajectories(factory, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        factory()


def test_time_must_be_a_vector() -> None:
    with pytest.raises(ValueError, match=r"t must have shape \(n_samples,\)"):
        Circle().sample(np.zeros((2, 2)))


def test_varying_circle_keeps_its_radius_and_swings_its_speed() -> None:
    c = VaryingCircle(radius=0.15, angular_velocity=2.0, swing=1.0, swing_period=10.0)
    t = np.linspace(0, 20, 2001)
    q, dq, ddq = c.sample(t)
    np.testing.assert_allclose(np.hypot(q[:, 0] - 0.5, q[:, 1] - 0.5), 0.15, rtol=1e-14)
    speed = np.hypot(dq[:, 0], dq[:, 1])
    np.testing.assert_allclose(speed, 0.15 * (2.0 + np.sin(2 * np.pi * t / 10.0)), rtol=1e-12)
    assert speed.min() == pytest.approx(0.15, rel=1e-4)  # w from 1 to 3 rad/s
    assert speed.max() == pytest.approx(0.45, rel=1e-4)
    # with no swing it is the plain circle
    q0, dq0, ddq0 = VaryingCircle(swing=0.0).sample(t)
    qc, dqc, ddqc = Circle().sample(t)
    np.testing.assert_allclose(
        np.concatenate([q0, dq0, ddq0]), np.concatenate([qc, dqc, ddqc]), rtol=0, atol=1e-12
    )


def test_mixed_is_continuous_at_every_hand_over_and_follows_each_segment() -> None:
    segments = ((Circle(), 5.0), (PointToPoint(), 6.0), (MultiSine(seed=3), 4.0))
    m = Mixed(segments=segments, blend_time=0.8)
    assert m.cycle_time == 15.0
    eps = 1e-7
    for boundary in (5.0, 11.0, 15.0, 20.0, 26.0):
        before = m.sample(np.array([boundary - eps]))
        after = m.sample(np.array([boundary + eps]))
        for a, b, scale in zip(before, after, (1e-5, 1e-4, 1e-3), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=scale)
    # away from the blends each segment runs on its own clock
    t = np.array([3.0, 8.0, 13.0, 18.0])  # inside segment 0, 1, 2, then 0 again
    q, dq, ddq = m.sample(t)
    expected = [
        segments[0][0].sample(np.array([3.0])),
        segments[1][0].sample(np.array([3.0])),
        segments[2][0].sample(np.array([2.0])),
        segments[0][0].sample(np.array([3.0])),
    ]
    for i, (qe, dqe, ddqe) in enumerate(expected):
        np.testing.assert_allclose(q[i], qe[0], rtol=0, atol=1e-14)
        np.testing.assert_allclose(dq[i], dqe[0], rtol=0, atol=1e-14)
        np.testing.assert_allclose(ddq[i], ddqe[0], rtol=0, atol=1e-13)
    assert m.segment_at(t).tolist() == [0, 1, 2, 0]
