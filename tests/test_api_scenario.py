"""Scenarios: estimates come with their excitation, which falls while the axes dwell."""

from __future__ import annotations

import numpy as np

from api.scenario import Scenario, run_scenario
from plant.trajectories import PointToPoint


def test_excitation_is_reported_with_the_estimates_and_drops_at_standstill() -> None:
    traj = PointToPoint(dwell_time=2.0, move_time=1.0)
    res = run_scenario(Scenario(trajectory=traj, duration=6.0, log_every=10))
    samples = res.to_samples(0)
    exc = samples.extra["excitation_coulomb_x"]
    assert samples.extra["theta_hat_coulomb_x"].shape == exc.shape == (600,)
    t = samples.t
    moving = (t >= 4.0) & (t <= 4.2)  # the end of the second move (3 s to 4 s)
    dwelling = (t > 2.6) & (t < 3.0)  # 1.6 s into the first dwell: > 3 windows of 0.5 s
    assert exc[moving].min() > 0.9
    assert exc[dwelling].max() < 0.1
    assert np.all((exc >= 0) & (exc <= 1))
    # the inertia column needs acceleration, which the dwell lacks as well
    assert samples.extra["excitation_inertia_y"][dwelling].max() < 0.1
