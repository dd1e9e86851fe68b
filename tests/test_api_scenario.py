"""Scenarios: estimates come with their excitation, which falls while the axes dwell."""

from __future__ import annotations

import numpy as np
import pytest

from api.scenario import ControllerConfig, Scenario, run_scenario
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


def test_conventional_controllers_and_new_trajectories_from_a_scenario_file(tmp_path) -> None:
    from api.scenario import load_scenario
    from plant.controllers import PDController, PIDController
    from plant.trajectories import Mixed, VaryingCircle

    path = tmp_path / "pid.toml"
    path.write_text(
        """
[trajectory]
kind = "mixed"
blend_time = 0.5
segments = [
  {kind = "varying_circle", duration = 2.0, swing_period = 4.0},
  {kind = "point_to_point", duration = 1.5, move_time = 0.5, dwell_time = 0.2},
]
[controller]
kind = "pid"
ki = [50000.0, 20000.0]
[simulation]
duration = 3.0
log_every = 10
"""
    )
    scenario = load_scenario(path)
    assert isinstance(scenario.trajectory, Mixed)
    assert isinstance(scenario.trajectory.segments[0][0], VaryingCircle)
    assert scenario.trajectory.segments[1][1] == 1.5
    res = run_scenario(scenario)
    assert res.sim.theta_hat is None  # a conventional drive estimates nothing
    samples = res.to_samples(0)
    assert not any(k.startswith("theta_hat_") for k in samples.extra)
    # gains: kp = lam k_v = 9000 / 3000 N/m; the error stays within a few millimetres
    assert np.abs(samples.q_ref - samples.q)[50:].max() < 5e-3
    from api.scenario import build_controller, initial_theta

    structure = scenario.structure()
    ctl = build_controller(scenario, structure, initial_theta(scenario, structure))
    assert isinstance(ctl, PIDController)
    assert ctl.ki.tolist() == [50000.0, 20000.0] and ctl.kp.tolist() == [9000.0, 3000.0]
    pd = Scenario(controller=ControllerConfig(kind="pd_ff"), duration=1.0)
    ctl = build_controller(pd, structure, initial_theta(pd, structure))
    assert isinstance(ctl, PDController) and ctl.params is pd.plant


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('[controller]\nkind = "pi"', "controller.kind must be one of"),
        ('[controller]\nkind = "pid"\nkp = [-1.0, 2.0]', "controller.kp must be finite"),
        ('[controller]\nkind = "pid"\nkd = [1.0, 2.0, 3.0]', "controller.kd needs 1 or 2"),
        (
            '[trajectory]\nkind = "mixed"\nsegments = [{kind = "mixed", duration = 3.0}]',
            r"segments\[0\]: kind must be one of",
        ),
        (
            '[trajectory]\nkind = "mixed"\nsegments = [{kind = "circle"}]',
            r"segments\[0\]: duration \[s\] must be a number",
        ),
        (
            '[trajectory]\nkind = "mixed"\nsegments = [{kind = "circle", duration = 2.0, r = 1}]',
            r"segments\[0\]: unknown key\(s\) \['r'\]",
        ),
        ('[trajectory]\nkind = "varying_circle"\nswing_period = -1.0', "swing_period must be > 0"),
    ],
)
def test_bad_controller_and_trajectory_keys_name_the_key(tmp_path, text: str, match: str) -> None:
    from api.scenario import load_scenario

    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_scenario(path)
