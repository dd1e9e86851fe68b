"""analyze at its defaults on the recordings people have (issue 7): one 60-s recording,
someone else's controller, a trajectory it was not built with.

The new user's case: a two-axis XY-table recorded for 60 s at 1 kHz (t, q, f per axis),
a PID with nominal feed-forward (plant.controllers via api.scenario, kind "pid"), a
circle whose angular speed swings slowly (plant.trajectories.VaryingCircle), 0.5 N
force noise and a 1 um encoder. One batch, seed 21: run 0 has the Coulomb friction of
x rising by half (8 -> 12 N) at t = 31 s, run 1 is healthy, run 2 has the same rise at
t = 12 s, inside the first third that is the baseline.

Measured here (seeded): window 0.6 s chosen (20 excited estimates of every monitored
parameter in the first 20 s), baseline until 20 excited estimates (13.7 s); run 0: one
alarm, x coulomb break, onset 31.5 s (tolerance 3 s, the test set's), magnitude 3.80 N
(true 4 N, tolerance 15 %); y healthy. Run 1: no alarm, both axes healthy.
Run 2: x not_enough_baseline with the baseline's step (+4.0 N at 12.3 s, z = 55; the
smallest change is 1.0 N), no alarm.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from api.analysis import (
    RESOLUTION_FACTOR,
    _one_cycle_undated,
    _undated_in_baseline,
    _wear_from_baseline_end,
    analyze,
)
from api.cli_analyze import _alarm_lines, summary_text
from plant.recording import Samples, write_recording
from tests._testset_cases import analyzed_alone

ONSET = 31.0  # [s]
EARLY = 12.0  # [s], inside the baseline


def _pid_runs(trajectory: object, duration: float, seed: int, faults_per_run: tuple):
    """Runs of the XY-table with 0.5 N force noise and a 1 um encoder under PID."""
    from api.scenario import ControllerConfig, Scenario, run_scenario
    from plant.model import xy_table

    plant = xy_table(force_noise_x=0.5, force_noise_y=0.5, encoder_resolution_x=1e-6,
                     encoder_resolution_y=1e-6)
    scenario = Scenario(plant=plant, trajectory=trajectory,
                        controller=ControllerConfig(kind="pid"), duration=duration, seed=seed)
    return run_scenario(scenario, faults_per_run=faults_per_run)


def _healthy_circle(path: Path, duration: float, seed: int) -> Path:
    """A healthy varying-speed circle (no q_ref columns) written to `path`."""
    from plant.trajectories import VaryingCircle

    s = _pid_runs(VaryingCircle(), duration, seed, ((),)).to_samples(0)
    write_recording(Samples(t=s.t, q=s.q, f=s.f, axis_names=s.axis_names), path)
    return path


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    from plant.faults import AbruptFault
    from plant.trajectories import VaryingCircle

    faults = ((AbruptFault(axis="x", parameter="coulomb", t_start=ONSET, factor=1.5),), (),
              (AbruptFault(axis="x", parameter="coulomb", t_start=EARLY, factor=1.5),))
    res = _pid_runs(VaryingCircle(), 60.0, 21, faults)
    root = tmp_path_factory.mktemp("newuser")
    out = {}
    for k, name in enumerate(("break", "healthy", "early")):
        s = res.to_samples(k)
        path = root / f"{name}.csv"
        write_recording(Samples(t=s.t, q=s.q, f=s.f, q_ref=s.q_ref, axis_names=s.axis_names),
                        path)
        out[name] = path
    s = res.to_samples(0)  # the break run's first 30 s: healthy, half a speed swing
    keep = s.t < 30.0
    path = root / "first30.csv"
    write_recording(Samples(t=s.t[keep], q=s.q[keep], f=s.f[keep], q_ref=s.q_ref[keep],
                            axis_names=s.axis_names), path)
    out["first30"] = path
    return out


@pytest.mark.slow
def test_new_user_recording_gives_the_break_at_defaults(recordings) -> None:
    r = analyze([recordings["break"]], workers=1)
    assert [(a["axis"], a["parameter"], a["kind"], a["direction"]) for a in r.alarms] == [
        ("x", "coulomb", "break", "up")]
    a = r.alarms[0]
    assert abs(a["onset"] - ONSET) <= 3.0  # measured 0.5 s late
    np.testing.assert_allclose(a["magnitude"], 4.0, rtol=0.15)  # measured 3.80 N
    assert r.status == {"x": "break", "y": "healthy"}
    chosen = r.to_json_dict()["settings"]["chosen"]
    w = chosen["window"]
    assert w["value"] == r.config.window and 0.3 <= w["value"] <= 1.0
    assert "excited estimates" in w["reason"] and len(w["candidates"]) >= 2
    # the baseline lies in the first third (20 s) and holds the monitor's 20 estimates
    assert chosen["baseline"]["t_end"] <= 20.0
    assert min(chosen["baseline"]["excited_estimates"].values()) >= 20
    assert "first third" in chosen["baseline"]["reason"]
    for h in r.health.values():
        assert h["t_trusted"] is not None and h["stale"] is False and h["stale_after"] > 0
        assert h["model_check"]["fits"] is True


@pytest.mark.slow
def test_a_30_s_varying_circles_break_dated_across_a_hand_over_stays_a_break(tmp_path):
    """bench_analyze --shortest's 30-s varying circle, Coulomb of x x1.5 from 20 s:
    the break is placed next to set-aside estimates and dated across compared ones
    (monitor._book._dating_span). Weighing the stretch's misfit into the break-or-wear
    ratio once more (the compared samples are in it already) read it as a wear dated
    11.0 s early; the kind stays the compared samples' (measured: a break, +0.25 s)."""
    from plant.faults import AbruptFault
    from plant.trajectories import VaryingCircle

    fault = (AbruptFault(axis="x", parameter="coulomb", t_start=20.0, factor=1.5),)
    s = _pid_runs(VaryingCircle(), 60.0, 13, ((), fault)).to_samples(1)
    keep = s.t < 30.0
    path = tmp_path / "varying_circle_30.parquet"
    write_recording(Samples(t=s.t[keep], q=s.q[keep], f=s.f[keep], axis_names=s.axis_names),
                    path)
    r = analyze([path], workers=1)
    assert [(a["axis"], a["parameter"], a["kind"]) for a in r.alarms] == [
        ("x", "coulomb", "break")]
    assert abs(r.alarms[0]["onset"] - 20.0) <= 1.0


@pytest.mark.slow
def test_new_user_healthy_recording_is_healthy(recordings) -> None:
    r = analyze([recordings["healthy"]], workers=1)
    assert r.alarms == ()
    # the baseline holds one whole speed swing (20 s, the speed's autocorrelation), over
    # which y's Coulomb estimate swings with the speed (the fitted model is approximate):
    # its noise model is persistent, and the baseline resolves only changes of 9 N on a
    # level of 4 N (measured 8.99 N, 22 smallest changes; viscous 7.02 N s/m, 5.05 of
    # its smallest changes, over RESOLUTION_FACTOR 5): no alarm is not "healthy"
    assert r.status == {"x": "healthy", "y": "not_enough_baseline"}
    assert 18.0 < r.chosen["baseline"]["duration"] <= 20.0  # measured 19.1 s
    cycle = re.search(r"repeats every ([\d.]+) s", r.chosen["baseline"]["reason"])
    assert cycle is not None and 19.0 < float(cycle.group(1)) < 21.0  # the 20-s swing
    y = r.health["y"]["unresolved"]
    assert "coulomb" in y and set(y) <= {"coulomb", "viscous"}
    assert y["coulomb"]["detectable_change"] > 10.0 * y["coulomb"]["min_change"]
    assert all(u["detectable_change"] > RESOLUTION_FACTOR * u["min_change"] for u in y.values())
    # "healthy" says what it covers: x's parameters would show a change of at most
    # RESOLUTION_FACTOR smallest changes (measured 2.6 and 2.5)
    for name, p in r.health["x"]["parameters"].items():
        limit = RESOLUTION_FACTOR * p["min_change"]
        assert p["min_change"] <= p["detectable_change"] <= limit, name
    assert r.health["y"]["parameters"]["coulomb"]["detectable_change"] == pytest.approx(
        y["coulomb"]["detectable_change"])
    # the last window of the file is not excited: the last trusted status stands
    for h in r.health.values():
        assert 59.0 - r.config.window <= h["t_trusted"] <= 60.0


@pytest.mark.slow
def test_fault_inside_the_baseline_is_said_not_hidden(recordings) -> None:
    # x's Coulomb friction up 50 % at 12 s, inside the default baseline (the first 20 s):
    # the baseline's step test finds it, and the stretch before the step decides it
    r = analyze([recordings["early"]], workers=1)
    x = r.health["x"]
    change = x["baseline_change"]["coulomb"]
    assert change["change"] > 2.0 and change["z"] > 5.0  # measured +3.9 N
    # placed at the first estimate at the new level (measured 12.3 s; the largest |z|
    # placed it at 14.1 s, and the 13.7 s before it held the step's start and did not
    # decide: not_enough_baseline)
    assert EARLY < change["at"] < EARLY + 1.0
    step = r.chosen["before_step"]["x"]
    assert step["taken"] and step["duration"] < EARLY  # measured 11.86 s
    assert x["status"] == "break" and x["decided_by"] == "before_step"
    assert "before the step found inside the default one" in x["reason"]
    [alarm] = [a for a in r.alarms if a["axis"] == "x"]
    assert (alarm["parameter"], alarm["kind"], alarm["direction"]) == ("coulomb", "break", "up")
    assert abs(alarm["onset"] - EARLY) < 3.0  # measured 11.55 s
    np.testing.assert_allclose(alarm["magnitude"], 4.0, rtol=0.25)
    # y is healthy and says not_enough_baseline, as on its healthy twin. Its Coulomb
    # estimate follows the speed's swing; with the correction for motion (monitor.motion,
    # viscous-y excitation as descriptor, fitted on 30 estimates) it moved by +0.67 N,
    # 1.7 smallest changes (measured), below the 2 an alarm needs on a baseline under
    # 20 s; without it the baseline resolves only changes of 9 N (unresolved)
    y = r.health["y"]
    assert y["status"] == "not_enough_baseline"
    assert "coulomb" in (y.get("unresolved") or {}) or "little of the motion" in y["reason"]


@pytest.mark.slow
def test_a_break_inside_the_default_baseline_is_found_from_the_stretch_before_it(
        tmp_path_factory) -> None:
    # 90 s of point-to-point moves under PD + feed-forward at 500 Hz, x's periodic
    # amplitude up 105 % at 25.6 s, inside the default baseline (the first third, to
    # 31 s): the seed-5 set's recording 34 made alone
    report, truth = analyzed_alone(tmp_path_factory, 5, 6, 34)
    assert (truth["kind"], truth["axis"], truth["parameter"]) == ("break", "x", "periodic")
    assert report.chosen["baseline"]["t_end"] > truth["onset"]
    step = report.chosen["before_step"]["x"]
    assert step["taken"] and abs(step["t_step"] - truth["onset"]) < 2.0  # measured 25.0 s
    assert step["duration"] < step["t_step"]  # measured 23.7 s, a 2-s window
    x = report.health["x"]
    assert (x["status"], x["decided_by"]) == ("break", "before_step")
    assert x["baseline_change"]["periodic"]["change"] > 0.5  # measured +1.17 N
    [alarm] = report.alarms
    assert (alarm["axis"], alarm["parameter"], alarm["kind"]) == ("x", "periodic", "break")
    assert abs(alarm["onset"] - truth["onset"]) < 3.0  # measured 24.5 s
    assert report.health["y"]["status"] == "healthy"
    # the text report says which baseline judged x (not only the default one)
    text = summary_text(report)
    assert f"axis x is judged from its own baseline: the {step['duration']:.3g} s before" in text
    assert "axis y is judged" not in text


@pytest.mark.slow
def test_an_alarm_after_a_step_inside_the_baseline_is_dated_from_before_the_step(
        tmp_path_factory) -> None:
    # 90 s of point-to-point moves under PD + feed-forward, x's periodic amplitude up
    # 53 % at 31.6 s, inside the default baseline (to 36.9 s): in the set, the alarm
    # raised after the baseline dated the break at 34.65 s, 3.1 s late, and the stretch
    # before the step at 31.0 s (the seed-5 set's recording 106)
    report, truth = analyzed_alone(tmp_path_factory, 5, 6, 106)
    assert report.chosen["baseline"]["t_end"] > truth["onset"] + 3.0
    x = report.health["x"]
    assert x["decided_by"] == "before_step"
    # made alone (its own noise) the 28 estimates before the step do not tell break
    # from wear ("change", onset 31.50 s), never "wear"; and that stretch resolves only
    # changes of 0.72 N, which the change's interval (measured +0.66 N, 0.54-0.78 N)
    # reaches below: no alarm, and the axis says so with the figures
    # (_withhold_unresolved_changes)
    assert report.alarms == ()
    assert x["status"] == "not_enough_baseline"
    seen = x["withheld"]["periodic"]
    assert 0.5 < seen["change"] < seen["detectable_change"] + 0.2
    assert 0.0 < seen["interval"][0] < seen["detectable_change"] < seen["interval"][1] + 0.2
    assert "break or wear not told apart" in x["reason"]


@pytest.mark.slow
def test_a_step_the_stretch_before_it_does_not_confirm_leaves_the_axis_undecided(
        tmp_path_factory) -> None:
    # 60 s of point-to-point moves under PID + feed-forward, 500 Hz, no q_ref; y's
    # viscous friction up 48 % at 21.8 s, 20 s before the default baseline's end: the
    # 19.5 s before the step do not resolve it (the seed-5 set's recording 79)
    report, truth = analyzed_alone(tmp_path_factory, 5, 6, 79)
    assert (truth["axis"], truth["parameter"]) == ("y", "viscous")
    step = report.chosen["before_step"]["y"]
    assert not step["taken"] and "not the step found" in step["reason"]
    y = report.health["y"]
    assert y["status"] == "not_enough_baseline" and y.get("decided_by") is None
    assert y["baseline_change"]["viscous"]["change"] > 2.0  # measured +5.4 N s/m
    assert report.alarms == ()


def test_an_alarm_after_a_baseline_that_holds_its_change_says_its_onset_is_not_dated(
        ) -> None:
    # the seed-7 set's recording 71 (a 120-s mix, x periodic +67 % at 28.6 s inside the
    # 40-s default baseline; the 38 s before the step found at 38.5 s do not resolve
    # it) had its alarm after the baseline dated 10.4 s late at 39.0 s. Such an alarm
    # now bounds its onset instead; one in the other direction, or of another
    # parameter or axis, is another change and keeps its date
    hits = {"periodic": {"change": 0.558, "at": 38.5, "z": 9.0}}
    alarms = [{"axis": "x", "parameter": "periodic", "magnitude": 0.675, "onset": 39.0,
               "onset_interval": [38.5, 41.5], "onset_dated": True},
              {"axis": "x", "parameter": "periodic", "magnitude": -0.4, "onset": 70.0,
               "onset_dated": True},
              {"axis": "x", "parameter": "coulomb", "magnitude": 2.0, "onset": 50.0,
               "onset_dated": True},
              {"axis": "y", "parameter": "periodic", "magnitude": 0.5, "onset": 45.0,
               "onset_dated": True}]
    out = _undated_in_baseline(alarms, "x", hits, 0.268)
    assert out[0]["onset_dated"] is False and out[0]["onset_interval"] == [0.268, 39.0]
    assert out[0]["onset"] == 39.0 and "inside the baseline" in out[0]["onset_note"]
    assert out[1:] == alarms[1:] and alarms[0]["onset_dated"] is True  # a copy
    lines = _alarm_lines({**out[0], "kind": "break", "direction": "up", "run": "r.csv",
                          "value_before": 1.06, "value_after": 1.74, "status": "open",
                          "part": "drive"}, "N")
    assert any(line.strip().startswith("onset not dated: the change began inside")
               for line in lines)


@pytest.mark.slow
def test_a_break_in_a_dwell_of_the_baseline_is_dated_from_before_its_first_new_value(
        tmp_path_factory) -> None:
    # 120 s of the mix under PD + feed-forward, x's periodic amplitude up 79 % at 22.6 s,
    # inside the default baseline (to 40 s) and in a stretch where few estimates are
    # excited (the seed-13 set's recording 117): the step test placed the step at 28.75
    # s, the stretch before it held the break, and the alarm was dated 4.9 s late
    report, truth = analyzed_alone(tmp_path_factory, 13, 6, 117)
    assert (truth["axis"], truth["parameter"], truth["kind"]) == ("x", "periodic", "break")
    step = report.chosen["before_step"]["x"]
    assert step["taken"] and truth["onset"] < step["t_step"] < truth["onset"] + 1.0
    assert step["duration"] < truth["onset"]
    [alarm] = [a for a in report.alarms if a["axis"] == "x"]
    assert (alarm["parameter"], alarm["kind"]) == ("periodic", "break")
    assert abs(alarm["onset"] - truth["onset"]) < 3.0   # measured -1.6 s


def _stepped_again(t_at: float | None, onset: float) -> object:
    """What analyze says of the stretch before a step (the fields _before_the_step
    reads): x's periodic amplitude broke up at `onset`, with a step inside that
    stretch's own baseline at `t_at` (None: steady)."""
    from types import SimpleNamespace

    alarm = {"axis": "x", "parameter": "periodic", "kind": "break", "direction": "up",
             "magnitude": 1.1, "onset": onset, "onset_interval": [onset - 0.5, onset],
             "onset_dated": True}
    inner = {} if t_at is None else {"baseline_change": {
        "periodic": {"change": 1.15, "at": t_at, "z": 19.0}}}
    return SimpleNamespace(
        health={"x": {"status": "break", **inner}}, alarms=(alarm,),
        config=SimpleNamespace(window=0.5), baseline={"t_end": onset - 2.0},
        estimates=SimpleNamespace(baseline=np.ones(40, dtype=bool)), trends={},
        monitor_result=None)


@pytest.mark.parametrize("inner_steps", [[22.75, None], [22.75, 22.75], [22.75, 15.0, 10.0]])
def test_a_stretch_before_the_step_that_holds_a_step_too_is_judged_before_that_one(
        inner_steps) -> None:
    # the stretch before the step found at 28.75 s holds a step of the same parameter
    # at 22.75 s (the default baseline's step test placed the step late): judged again
    # from the stretch before 22.75 s. Where that one holds a step at the same time, or
    # each of the 1 + EARLIER_STEPS stretches tried holds an earlier one, the axis keeps
    # its alarm with the onset not dated
    from types import SimpleNamespace

    from api.analysis import EARLIER_STEPS, _before_the_step
    from api.machine_config import MachineConfig

    assert EARLIER_STEPS == 2
    t = 0.75 + 0.5 * np.arange(200)
    table = SimpleNamespace(t_start=t - 0.5, t_end=t + 0.5, t_history=t)
    hits = {"periodic": {"change": 1.1, "at": 28.75, "z": 20.0}}
    asked: list[float] = []

    def again(duration: float) -> object:
        asked.append(duration)
        return _stepped_again(inner_steps[len(asked) - 1], 22.9)

    base_info: dict = {}
    late = {"axis": "x", "parameter": "periodic", "kind": "break", "direction": "up",
            "magnitude": 1.1, "onset": 40.5, "onset_dated": True}
    health, alarms, _, series = _before_the_step(
        {"x": hits}, {"x": {"status": "break"}}, [late], {}, base_info, table,
        SimpleNamespace(window=0.5), MachineConfig(), (), again)
    entry = base_info["before_step"]["x"]
    assert len(asked) == len(inner_steps) and 27.0 < asked[0] < 28.75
    assert 21.0 < asked[1] < 22.75 and asked[2:] in ([], [14.5])
    assert entry["t_step"] == (15.0 if len(asked) == 3 else 22.75)
    assert entry["steps_found"] == [28.75, 22.75][:len(asked) - 1]
    [out] = alarms
    if inner_steps[-1] is None:
        assert entry["taken"] and health["x"]["decided_by"] == "before_step"
        assert out["onset"] == 22.9 and out["onset_dated"] is True and "x" in series
        assert "held an earlier step, at about t = 22.75 s" in health["x"]["reason"]
    else:
        assert not entry["taken"] and "not steady either" in entry["reason"]
        assert out["onset"] == 40.5 and out["onset_dated"] is False and series == {}
        assert health["x"] == {"status": "break"}


def test_a_wear_from_the_end_of_the_baseline_before_a_step_is_not_dated() -> None:
    # the seed-5 set's recording 61 (a 180-s multi-sine, x periodic wearing from 29.9 s):
    # the default baseline's step test saw the change at 57.3 s, the 55 s before it were
    # the baseline, and the wear's ramp started where they end, 54.4 s. A wear starting
    # later, or a break there, keeps its date
    alarms = [{"axis": "x", "parameter": "periodic", "kind": "wear", "onset": 54.44,
               "onset_interval": [54.44, 79.9], "onset_dated": True},
              {"axis": "x", "parameter": "coulomb", "kind": "wear", "onset": 70.0,
               "onset_dated": True},
              {"axis": "x", "parameter": "viscous", "kind": "break", "onset": 54.9,
               "onset_dated": True},
              {"axis": "y", "parameter": "periodic", "kind": "wear", "onset": 54.44,
               "onset_dated": True}]
    out = _wear_from_baseline_end(alarms, "x", 54.3, 1.41, 0.7, 57.26)
    assert out[0]["onset_dated"] is False and out[0]["onset_interval"] == [0.7, 54.44]
    assert "slow rise" in out[0]["onset_note"] and out[0]["onset"] == 54.44
    assert out[1:] == alarms[1:]


def test_an_alarm_from_one_cycle_whose_onset_reaches_its_baseline_is_not_dated() -> None:
    # the seed-10 set's recording 91 (a 120-s mix, x viscous wearing from 25.9 s, inside
    # the reference cycle) was answered `change` with the interval [50.5, 81.0] s from
    # a one-cycle baseline ending at 50.5 s; a later onset interval, or an axis the
    # one-cycle baseline did not decide, keeps its date
    alarms = [{"axis": "x", "parameter": "viscous", "kind": "change", "onset": 80.5,
               "onset_interval": [50.5, 81.0], "onset_dated": True},
              {"axis": "x", "parameter": "coulomb", "kind": "wear", "onset": 72.0,
               "onset_interval": [71.0, 72.5], "onset_dated": True},
              {"axis": "y", "parameter": "viscous", "kind": "break", "onset": 50.9,
               "onset_interval": [50.5, 51.2], "onset_dated": True}]
    out = _one_cycle_undated(alarms, ["x"], 50.49, 1.0, 0.27)
    assert out[0]["onset_dated"] is False and out[0]["onset_interval"] == [0.27, 80.5]
    assert "one cycle" in out[0]["onset_note"] and out[0]["onset"] == 80.5
    assert out[1:] == alarms[1:]


@pytest.mark.slow
def test_too_short_recording_says_what_is_needed(recordings, tmp_path) -> None:
    from plant.recording import read_recording

    s = read_recording(recordings["healthy"])
    keep = s.t < 6.0  # overlapping windows decide from 8 s on (measured)
    short = tmp_path / "short.csv"
    write_recording(Samples(t=s.t[keep], q=s.q[keep], f=s.f[keep], axis_names=s.axis_names),
                    short)
    r = analyze([short], workers=1)
    assert r.alarms == ()
    for h in r.health.values():
        assert h["status"] == "not_enough_baseline"
        # measured: about 2 s more baseline, a recording of about 10 s
        assert 0.5 < h["baseline_needed"] < 60.0
        assert 6.0 < h["recording_needed"] < 120.0
        assert "more of healthy" in h["reason"]


def _moving_then_still(path: Path, *, moving: float, still: float) -> Path:
    """1 axis: f = 4 ddq + 5 tanh(dq / 1e-3) + 20 dq + 0.2 N noise on a two-sine motion
    for `moving` seconds, then standing still (q held exactly, f noise only) for `still`."""
    t = np.arange(0.0, moving + still, 0.001)
    tm = np.minimum(t, moving)  # the position stays where the motion ends
    q = (0.1 * np.sin(2 * np.pi * 0.5 * tm) + 0.02 * np.sin(2 * np.pi * 2.1 * tm))[:, None]
    dq = np.gradient(q, t, axis=0)
    f = 4.0 * np.gradient(dq, t, axis=0) + 5.0 * np.tanh(dq / 1e-3) + 20.0 * dq
    f = f + np.random.default_rng(7).normal(0.0, 0.2, f.shape)
    write_recording(Samples(t=t, q=q, f=f, axis_names=("x",)), path)
    return path


def test_short_stop_keeps_the_trusted_status_long_stop_is_not_excited(tmp_path) -> None:
    short = analyze([_moving_then_still(tmp_path / "short.parquet", moving=44.0, still=1.0)],
                    workers=1)
    h = short.health["x"]
    assert short.alarms == () and h["status"] == "healthy" and h["stale"] is False
    long = analyze([_moving_then_still(tmp_path / "long.parquet", moving=44.0, still=16.0)],
                   workers=1)
    h = long.health["x"]
    assert long.alarms == ()
    assert h["status"] == "not_excited" and h["stale"] is True
    # the stop begins at 44 s: the unexcited stretch starts there (within a window) and
    # the last trusted estimate is before it
    since = h["not_excited"]
    assert set(since) == {"coulomb", "viscous"}
    assert all(42.0 <= v <= 46.0 for v in since.values())
    assert 40.0 <= h["t_trusted"] <= 45.0 and h["stale_after"] < 16.0
    assert "not excited since" in (h["reason"] or "") or h["reason"]


@pytest.mark.slow
def test_baseline_step_test_compares_like_speeds(recordings) -> None:
    """The first 30 s of the break run (healthy: the break is at 31 s): the 10-s baseline
    spans half of the speed swing, and the Coulomb estimate of y moves with the speed
    (the fitted model is approximate). The step test compared it with all later values
    and read that as a step inside the baseline (+0.96 N at 2.8 s, z = 6.4, twice the
    smallest change: y not_enough_baseline); compared only at the speeds seen before
    each split (as the monitor compares), both axes are healthy."""
    r = analyze([recordings["first30"]], workers=1)
    assert r.alarms == ()
    assert r.status == {"x": "healthy", "y": "healthy"}
    assert all("baseline_change" not in h for h in r.health.values())


def test_information_floor_raises_only_variances_below_their_information() -> None:
    """A weakly excited window may not claim more information than its excitation gives:
    variance >= v_ref / e, v_ref the baseline's least variance x excitation."""
    from api.analysis import information_floor

    var = np.array([[2.0, 1.0], [1.5, 1.0], [1.8, 1.0], [2.3, 1.0], [40.0, 1.0]])
    exc = np.array([[1.0, 0.5], [1.0, 0.5], [0.9, 0.5], [0.07, 0.5], [0.02, 0.5]])
    bad = np.zeros(var.shape, dtype=bool)
    bad[4, 1] = True
    out = information_floor(var, exc, bad, 3, 0.05)
    # v_ref: min(2.0, 1.5, 1.62) = 1.5; 0.5 for the second column
    np.testing.assert_allclose(out[:, 0], [2.0, 1.5, 1.8, 1.5 / 0.07, 75.0])
    np.testing.assert_allclose(out[:, 1], [1.0, 1.0, 1.0, 1.0, 1.0])  # none below 0.5 / 0.5


def test_baseline_step_is_placed_where_the_new_level_begins() -> None:
    """The step test places a step inside the baseline at the split with the least
    absolute deviation about the two medians, not at the largest |z|: where excited
    estimates are sparse after a break (a dwell), |z| is flat over the sparse stretch
    and its maximum fell estimates after the first one at the new level (26.25 s or
    26.75 s here, for a break at 22.6 s first seen at 22.75 s; a 120-s mix's periodic
    break was placed 6 s late and dated 4.9 s late from the stretch before it)."""
    from types import SimpleNamespace

    from api.analysis import baseline_steadiness
    from api.machine_config import MachineConfig
    from monitor.channels import Channel

    t = 0.75 + 0.5 * np.arange(240)                  # an estimate every 0.5 s to 120 s
    sparse = [19.25, 22.75, 26.25, 26.75, 28.75, 29.25, 30.75, 31.25, 33.25, 36.25, 38.25]
    valid = (t < 16.0) | (t > 40.0) | np.isin(np.round(t, 2), sparse)
    ch = Channel(axis="x", parameter="periodic", sources=(3, 4))
    reference = SimpleNamespace(reference=SimpleNamespace(mean=1.5))
    at = []
    for seed in range(10):
        x = np.where(t < 22.6, 1.5, 2.6) + np.random.default_rng(seed).normal(0, 0.1, t.size)
        x[np.round(t, 2) == 26.75] = 1.9               # one estimate near the old level
        result = SimpleNamespace(
            baseline=SimpleNamespace(keys=("periodic_x",), channel=lambda k: reference),
            valid=valid[:, None], value=x[:, None], t=t)
        found = baseline_steadiness(result, [(0, ch)], 80, MachineConfig())
        assert set(found) == {"periodic"} and found["periodic"]["change"] > 0.9
        at.append(found["periodic"]["at"])
    assert at == [22.75] * 10


def test_operating_range_sets_aside_estimates_excited_less_than_the_baseline_saw() -> None:
    """A later estimate is compared only at a speed and an excitation the baseline saw:
    a parameter weakly excited (>= the threshold, < WEAK_EXCITATION) below the least
    excitation of the baseline's excited estimates over RANGE_TOLERANCE is set aside;
    others are not, nor a parameter not excited at all that the baseline too saw
    unexcited (the monitor's own gate; one it always saw excited: the pattern test)."""
    from types import SimpleNamespace

    from api.analysis import RANGE_TOLERANCE, WEAK_EXCITATION, outside_operating_range

    assert WEAK_EXCITATION == 0.5
    speed = np.array([0.4, 0.5, 0.6, 0.5, 0.45, 0.9, 0.5, 0.5])
    exc = np.array([[0.30, 1.0], [0.20, 0.04], [0.50, 0.9],       # baseline (3 rows)
                    [0.10, 0.9], [0.03, 0.9], [0.50, 0.9], [0.19, 0.6],
                    [0.20 / RANGE_TOLERANCE - 1e-9, 0.45]])
    table = SimpleNamespace(speed=speed, theta=np.zeros(exc.shape), n_rows=8,
                            t_history=np.arange(8.0), labels=("coulomb_x", "viscous_x"))
    mask, info = outside_operating_range(table, ("x",), 3, exc, 0.05)
    assert not mask[:3].any()                       # the baseline is always compared
    # row 3: 0.10 < 0.20 / 1.1; row 4: not excited, where every baseline estimate was
    # (the excitation pattern, below); row 5: 0.9 m/s outside [0.4 / 1.1, 0.6 x 1.1],
    # both parameters; row 6: 0.19 >= 0.182; row 7 just below
    assert mask[3:, 0].tolist() == [True, True, True, False, True]
    # viscous: the baseline's least excited estimate is 0.9 (0.04 is under the threshold);
    # 0.6 is below 0.9 / 1.1 but not weak (compared), 0.45 is weak and below (set aside);
    # row 4 lacks Coulomb, which every baseline estimate had excited (the pattern)
    assert mask[3:, 1].tolist() == [False, True, True, False, True]
    assert info["always_excited"] == ["coulomb_x"]
    assert info["excitation_low"] == pytest.approx({"coulomb_x": 0.20 / RANGE_TOLERANCE,
                                                    "viscous_x": 0.9 / RANGE_TOLERANCE})
    assert info["outside_share"] == pytest.approx(0.2)


def test_a_window_without_a_term_every_baseline_window_had_is_set_aside_on_its_axis() -> None:
    """The excitation pattern: where a parameter that every baseline estimate had excited
    is not excited in a later window, none of its axis's estimates of that window is
    compared (the fit without that term is another model); the other axis's are, and
    a parameter the baseline too saw unexcited at times sets nothing aside."""
    from types import SimpleNamespace

    from api.analysis import outside_operating_range

    labels = ("inertia_x", "coulomb_x", "periodic_sin_x", "coulomb_y", "viscous_y")
    # baseline (4 rows): x's three always excited; y's viscous unexcited once
    exc = np.array([[0.9, 0.8, 0.7, 0.8, 0.6], [0.2, 0.1, 0.5, 0.7, 0.0],
                    [1.0, 0.9, 0.9, 0.9, 0.8], [0.6, 0.7, 0.8, 0.8, 0.7],
                    # later: x's inertia and periodic unexcited, Coulomb at 0.08 (the
                    # healthy 30-s mix's point-to-point window); then y's viscous lost
                    [0.0, 0.08, 0.0, 0.9, 0.8], [0.9, 0.8, 0.9, 0.8, 0.0],
                    [0.9, 0.8, 0.04, 0.8, 0.8], [0.9, 0.9, 0.9, 0.9, 0.9]])
    table = SimpleNamespace(speed=None, theta=np.zeros(exc.shape), n_rows=8,
                            t_history=np.arange(8.0), labels=labels)
    mask, info = outside_operating_range(table, ("x", "y"), 4, exc, 0.05)
    assert not mask[:4].any()
    assert mask[4].tolist() == [True, True, True, False, False]
    assert not mask[5].any()                        # y's viscous: unexcited in the baseline too
    assert mask[6].tolist() == [True, True, True, False, False]
    assert not mask[7].any()
    assert info["always_excited"] == ["inertia_x", "coulomb_x", "periodic_sin_x", "coulomb_y"]
    # axis names with underscores (a robot's joints): the same masks
    joints = SimpleNamespace(**{**vars(table), "labels": tuple(
        k.replace("_x", "_joint_1").replace("_y", "_joint_2") for k in labels)})
    mask_j, _ = outside_operating_range(joints, ("joint_1", "joint_2"), 4, exc, 0.05)
    assert (mask_j == mask).all()


def test_a_window_whose_speed_varies_unlike_the_baselines_is_set_aside() -> None:
    """speed_spread: the coefficient of variation of the 0.1-s RMS speeds a window covers;
    a later window outside the baseline's spread range, widened by SPREAD_MARGIN (1 + the
    range), is not compared, all its parameters, whatever its RMS speed."""
    from types import SimpleNamespace

    from api.analysis import SPREAD_MARGIN, outside_operating_range, speed_spread

    # a profile of 0.1-s bins: steady 0.3 m/s for 2 s, then moves with dwell (0 / 0.6)
    prof = np.concatenate([np.full(20, 0.3), np.tile([0.0, 0.6], 10)])
    run = SimpleNamespace(n_windows=4, speed_profile=prof, profile_period=0.1, t_first=5.0,
                          window_t_start=5.0 + np.array([0.0, 1.0, 2.0, 3.0]),
                          window_t_end=5.0 + np.array([1.0, 2.0, 3.0, 4.0]))
    assert speed_spread(run) == pytest.approx([0.0, 0.0, 1.0, 1.0], abs=1e-6)  # std / mean
    assert np.isnan(speed_spread(SimpleNamespace(n_windows=0, speed_profile=None,
                                                 profile_period=None))).all()
    assert SPREAD_MARGIN == 0.1
    # baseline spreads 0.02..0.05 (a circle) admit up to 0.05 + 0.1 (1 + 0.03) = 0.153
    spread = np.array([0.02, 0.05, 0.03, 0.04, 0.15, 0.16, 0.40, np.nan])
    table = SimpleNamespace(speed=np.full(8, 0.3), speed_spread=spread, theta=np.zeros((8, 2)),
                            n_rows=8, t_history=np.arange(8.0), labels=("coulomb_x", "viscous_x"))
    mask, info = outside_operating_range(table, ("x",), 3, None, 0.05)
    assert mask[:, 0].tolist() == [False] * 3 + [False, False, True, True, False]
    assert (mask[:, 1] == mask[:, 0]).all()
    assert info["speed_spread_high"] == pytest.approx(0.05 + 0.1 * 1.03)
    assert info["spread_outside_share"] == pytest.approx(0.4)


@pytest.mark.slow
def test_a_baseline_of_one_speed_swing_learns_how_the_estimate_follows_the_motion(
        tmp_path_factory) -> None:
    # 90 s of the varying circle under PD + feed-forward, x's viscous friction up 66 % at
    # 21.8 s, just after the 20-s baseline (one speed swing, 28 excited estimates). The
    # viscous estimate follows the swing; uncorrected, its noise model was persistent,
    # the CUSUM resolved only 9 smallest changes, and the break was announced 5.4 s
    # after its onset with twice its size (25.2 N s/m). The baseline is too short for
    # the correction on all five descriptors (60 estimates), not for one: corrected by
    # the viscous excitation (monitor.motion), the alarm comes 0.4 s after the onset,
    # of the right size (the seed-7 set's recording 101)
    report, truth = analyzed_alone(tmp_path_factory, 7, 6, 101)
    assert (truth["kind"], truth["axis"], truth["parameter"]) == ("break", "x", "viscous")
    assert "viscous_x" in report.baseline["motion_corrected"]
    [alarm] = report.alarms
    assert (alarm["axis"], alarm["parameter"], alarm["kind"]) == ("x", "viscous", "break")
    assert abs(alarm["onset"] - truth["onset"]) < 1.0            # measured +0.08 s
    assert alarm["detected_at"] - truth["onset"] < 1.5            # measured 0.43 s
    size = truth["value_end"] - truth["value_before"]
    assert alarm["magnitude"] == pytest.approx(size, rel=0.15)    # measured 12.58 N s/m
    assert report.health["y"]["status"] == "healthy"


@pytest.mark.slow
def test_a_short_mix_is_not_judged_on_motion_its_baseline_never_held(tmp_path_factory) -> None:
    # 30 s of the 40-s mix under PD + feed-forward, 500 Hz, y's periodic amplitude up
    # 140 % at 20.2 s; the 10-s baseline holds only the circle. The point-to-point moves
    # and the multi-sine after 15 s were compared with it at the circle's RMS speeds,
    # and read as wear of the periodic amplitude from 15.5 s (the segment change), a
    # wrong alarm. Their speed varies unlike the circle's (spread 0.35-2.3 against
    # 0.01-0.05): not compared, and the axis says so (the mix-only set of seed 11, #59)
    report, truth = analyzed_alone(tmp_path_factory, 11, 12, 59, trajectories=("mixed",))
    assert (truth["kind"], truth["axis"], truth["parameter"]) == ("break", "y", "periodic")
    assert report.alarms == ()
    y = report.health["y"]
    assert y["status"] == "not_excited" and "outside its operating range" in y["reason"]
    assert report.baseline["operating_range"]["spread_outside_share"] > 0.6  # measured 0.78


@pytest.mark.slow
def test_long_varying_circle_healthy_has_no_alarm(tmp_path) -> None:
    """Healthy 120-s varying-speed circle, PID, seed 17 (h1's bench case): at the low-speed
    end of the 4th swing (t = 94.7 s) a window with viscous-y excitation 0.074 claimed
    std 1.51 N s/m, as at full excitation, for an estimate 60 % above the baseline;
    weighted at full weight it raised a viscous-y wear alarm (onset 91.3 s, cleared at
    108 s). With its variance floored by its information (std >= 4 N s/m there): no
    alarm, both axes healthy."""
    r = analyze([_healthy_circle(tmp_path / "vc120.parquet", 120.0, 17)], workers=1)
    assert r.alarms == ()
    # y's Coulomb estimate swings with the speed: its one-swing baseline resolves only
    # changes above 12.6 N (measured), so y says not_enough_baseline, not healthy
    assert r.status == {"x": "healthy", "y": "not_enough_baseline"}
    assert "coulomb" in r.health["y"]["unresolved"]


@pytest.mark.slow
def test_step_test_not_made_by_one_weak_estimate(tmp_path) -> None:
    """Healthy 30-s varying circle, PID, seed 13 (bench_analyze --shortest): the first
    excited Coulomb-y estimate (t = 1.9 s, excitation 0.05, at the threshold) is 1.4 N,
    the others about 4.4 N. With means, that one value made a "step" of +0.97 N at 3.6 s
    (z = 6.5, persistent at the same speeds): y not_enough_baseline. With medians (and the
    median's sqrt(pi/2) std), both axes are healthy."""
    r = analyze([_healthy_circle(tmp_path / "vc30.parquet", 30.0, 13)], workers=1)
    assert r.alarms == ()
    assert r.status == {"x": "healthy", "y": "healthy"}


@pytest.fixture(scope="module")
def dwell_recordings(tmp_path_factory) -> dict[str, Path]:
    """60 s of point-to-point moves with dwells (1 s moves, 0.8 s stops) under a PID
    controller: healthy, and with the Coulomb friction of y up by half at 35 s."""
    from api.testset import trajectory
    from plant.faults import AbruptFault

    res = _pid_runs(trajectory("point_to_point"), 60.0, 3, (
        (AbruptFault(axis="y", parameter="coulomb", t_start=35.0, factor=1.5),), ()))
    root = tmp_path_factory.mktemp("dwell")
    out = {}
    for k, name in enumerate(("break", "healthy")):
        s = res.to_samples(k)
        out[name] = root / f"{name}.csv"
        write_recording(Samples(t=s.t, q=s.q, f=s.f, q_ref=s.q_ref, axis_names=s.axis_names),
                        out[name])
    return out


@pytest.mark.slow
def test_dwell_motion_overlaps_windows_and_says_what_it_cannot_resolve(dwell_recordings) -> None:
    for name in ("break", "healthy"):
        r = analyze([dwell_recordings[name]], workers=1)
        window = r.chosen["window"]
        # a window must span moves (0.85 s measured), and 20 of them do not fit in the
        # first third: one estimate every half window
        assert window["step"] == pytest.approx(window["value"] / 2)
        assert "overlapping" in window["reason"]
        assert r.chosen["baseline"]["duration"] < 20.0  # measured 14.0 and 14.6 s
        # the windowed estimates scatter with the moves they hold: the default baseline
        # resolves only changes of 17 N (break) and 9.9 N (healthy) on x's Coulomb level
        # of 8.5 N, y's only 5.9 N and 13.4 N on 3.7 N (measured)
        for axis in ("x", "y") if name == "healthy" else ("x",):
            h = r.health[axis]
            assert h["status"] == "not_enough_baseline"
            coulomb = h["unresolved"]["coulomb"]
            assert coulomb["detectable_change"] > 2.0 * RESOLUTION_FACTOR * coulomb["min_change"]
            assert "no alarm does not mean healthy" in h["reason"]
            assert h["baseline_needed"] > 0
        if name == "healthy":
            assert r.alarms == ()
            continue
        # the moves repeat every 7.2 s: compared phase by phase from a baseline of two
        # cycles (api.cycle), y's +1.85 N break is found (measured: onset 34.65 s,
        # +1.82 N [1.63, 2.01])
        assert r.health["y"]["decided_by"] == "longer_baseline"
        [alarm] = r.alarms
        assert (alarm["axis"], alarm["parameter"], alarm["kind"]) == ("y", "coulomb", "break")
        assert abs(alarm["onset"] - 35.0) < 1.0
        low, high = alarm["magnitude_interval"]
        assert low < 0.5 * 3.7 < high


def test_window_step_needs_a_window_it_divides() -> None:
    from api.machine_config import MachineConfig

    assert MachineConfig(window=1.0, window_step=0.25).to_dict()["identification"][
        "window_step"] == 0.25
    with pytest.raises(ValueError, match="window_step needs a window"):
        MachineConfig(window_step=0.25)
    with pytest.raises(ValueError, match="window_step needs a window"):
        MachineConfig(window=1.0, window_step=0.3)


def test_motion_cycle_is_the_whole_repetition() -> None:
    """The period after which the motion repeats, from the windows' RMS speed: four
    unequal moves repeat every 7.2 s (each move alone nearly repeats every 1.8 s: not
    the cycle); no repetition in noise or in less than two cycles."""
    from types import SimpleNamespace

    from api.analysis import motion_cycle

    step = 0.25
    t_end = np.arange(1, 241) * step  # 60 s of estimates
    phase = np.mod(t_end, 7.2)
    move = np.floor(phase / 1.8)  # moves 0..3, each 1 s of motion then a 0.8-s dwell
    peak = np.array([0.5, 0.3, 0.4, 0.1])[move.astype(int)]
    speed = np.where(np.mod(phase, 1.8) < 1.0, peak, 0.01)

    def table(v: np.ndarray, t: np.ndarray) -> SimpleNamespace:
        return SimpleNamespace(speed=v, t_end=t, t_start=t - 2 * step)

    assert motion_cycle(table(speed, t_end)) == pytest.approx(7.2, abs=step)
    rng = np.random.default_rng(0)
    assert motion_cycle(table(rng.uniform(0.1, 0.5, t_end.size), t_end)) is None
    # 12 s hold less than two 7.2-s cycles: at most a part that repeats (two moves, 3.75 s
    # measured), never longer than half the stretch; the baseline rule only lengthens a
    # baseline to a cycle, so a part is harmless
    part = motion_cycle(table(speed[:48], t_end[:48]))
    assert part is None or part <= 6.0


@pytest.mark.parametrize("seed", range(8))
def test_a_trend_moved_below_the_detectable_change_is_not_called_healthy(seed) -> None:
    """A Coulomb estimate (10 N, AR(1) scatter of 0.5 N, phi 0.8) dropping by 2 N at
    35 s of a 60-s record, after a 20-s baseline: the CUSUM resolves only 1.7-5.2
    smallest changes (1 N) here, and raises an alarm in 3 of the 8 seeds (measured).
    Where it does not, the trend's level has moved by more than the smallest change,
    significantly: analyze must not read "healthy" (tuning 19 of the recordings set
    said healthy to a 27 % Coulomb drop). The healthy twin reports no drift."""
    from scipy.signal import lfilter

    from api.analysis import drifted_parameters
    from monitor import MonitorSettings, monitored_channels, replay_monitor

    settings = MonitorSettings(parameters=("coulomb",), sample_period=None,
                               baseline_duration=20.0)
    chans = list(enumerate(monitored_channels(["coulomb_x"], ("coulomb",))))
    rng = np.random.default_rng(seed)
    t = np.arange(0.25, 60.0, 0.5)
    noise = lfilter([0.6], [1.0, -0.8], rng.normal(0.0, 0.5, t.size))
    for drop in (0.0, 2.0):
        with warnings.catch_warnings():  # a short baseline's design may warn
            warnings.simplefilter("ignore", RuntimeWarning)
            res = replay_monitor(t, (10.0 + noise - drop * (t >= 35.0))[:, None],
                                 ["coulomb_x"], settings=settings)
        params = res.health.to_dict()["health"]["x"]["parameters"]
        drift = drifted_parameters(params, res, chans, 0.95)
        if drop == 0.0:
            assert res.alarms == () and drift == {}
        elif not res.alarms:
            # the trend lags the step: measured -1.04 to -2.0 N
            assert -2.7 < drift["coulomb"]["change"] < -drift["coulomb"]["min_change"]
            assert drift["coulomb"]["min_change"] == pytest.approx(1.0, rel=0.1)  # 10 % of the mean


def test_an_alarm_on_a_short_baseline_needs_two_smallest_changes() -> None:
    """Below 60 s (a baseline under 20 s) a change of 1.2 smallest changes is withheld
    and said (two healthy 30-s mixes raised such alarms from motion the baseline never
    held); one of 3 stands, and a 20-s baseline keeps both."""
    from api.analysis import _withhold_small_alarms
    from api.machine_config import MachineConfig
    from monitor.channels import Channel

    chans = (Channel(axis="y", parameter="coulomb", sources=(0,)),
             Channel(axis="x", parameter="coulomb", sources=(1,)))
    health = {"y": {"status": "wear", "reason": None}, "x": {"status": "break"}}
    alarms = [{"axis": "y", "parameter": "coulomb", "magnitude": -0.60, "baseline": 5.0},
              {"axis": "x", "parameter": "coulomb", "magnitude": 2.4, "baseline": 8.0}]
    config = MachineConfig()
    out, kept = _withhold_small_alarms(health, alarms, chans, config, 7.4)
    assert [a["axis"] for a in kept] == ["x"]
    assert out["x"]["status"] == "break"
    y = out["y"]
    assert y["status"] == "not_enough_baseline"
    assert y["withheld"]["coulomb"]["change"] == -0.60
    assert y["withheld"]["coulomb"]["needed"] == pytest.approx(1.0)  # 2 x 10 % of 5 N
    assert "1.2 smallest changes" in y["reason"] and "about 13 s more" in y["reason"]
    same, all_kept = _withhold_small_alarms(health, alarms, chans, config, 20.0)
    assert all_kept == alarms and same == health


def test_an_alarm_the_monitor_could_not_date_says_where_its_onset_may_lie() -> None:
    """The monitor's ``onset_dated`` False (a change among set-aside estimates that do
    not date it) reaches the report with a note naming the stretch, in the run's own
    time; a dated alarm gets no note."""
    from types import SimpleNamespace

    from api.analysis import _alarm_in_own_time

    src = SimpleNamespace(path="rec.parquet")
    runs = [SimpleNamespace(t_first=0.0, t_last=90.0, source=src)]
    undated = {"onset": 34.0, "onset_interval": [22.75, 40.75], "onset_dated": False,
               "detected_at": 41.25}
    out = _alarm_in_own_time(undated, None, runs, np.zeros(1))
    assert out["onset_dated"] is False
    assert "between t = 22.75 and 40.75 s" in out["onset_note"]
    dated = _alarm_in_own_time({**undated, "onset_dated": True}, None, runs, np.zeros(1))
    assert dated["onset_dated"] is True and "onset_note" not in dated


def test_a_change_the_baseline_cannot_resolve_is_withheld_and_its_axis_says_why() -> None:
    """A ``change`` alarm (break or wear not told) on a resolution-limited channel whose
    magnitude interval reaches below the change its baseline resolves is no alarm: the
    healthy 60-s mix of seed 20 (y viscous +2.74, interval 2.14-3.34, resolvable 2.56).
    Its axis says ``not_enough_baseline`` with the figures; a break or wear, an interval
    clearing the resolvable change, or a channel that resolves its smallest change,
    stands."""
    from api.analysis import _withhold_unresolved_changes

    def alarm(axis, kind, interval, *, limited=True, used=2.56, id_="y-1"):
        return {"id": id_, "axis": axis, "parameter": "viscous", "kind": kind,
                "magnitude": 0.5 * (interval[0] + interval[1]), "magnitude_interval": interval,
                "settings": {"resolution_limited": limited, "min_change_used": used}}

    health = {"y": {"status": "change", "open_alarms": ["y-1"],
                    "parameters": {"viscous": {"alarm_id": "y-1"}}},
              "x": {"status": "healthy", "open_alarms": [], "parameters": {}}}
    h, kept = _withhold_unresolved_changes(health, [alarm("y", "change", [2.14, 3.34])])
    assert kept == []
    assert h["y"]["status"] == "not_enough_baseline"
    assert h["y"]["withheld"]["viscous"]["detectable_change"] == 2.56
    assert "+2.74 (+2.14 to +3.34)" in h["y"]["reason"]
    assert h["y"]["open_alarms"] == [] and h["y"]["parameters"]["viscous"]["alarm_id"] is None
    assert health["y"]["status"] == "change"                 # the input is not changed
    assert h["x"] == health["x"]
    # a drop: the interval's end nearest zero counts
    _, kept = _withhold_unresolved_changes(health, [alarm("y", "change", [-3.34, -2.14])])
    assert kept == []
    for standing in (alarm("y", "break", [2.14, 3.34]), alarm("y", "wear", [2.14, 3.34]),
                     alarm("y", "change", [2.7, 3.3]),
                     alarm("y", "change", [2.14, 3.34], limited=False)):
        h, kept = _withhold_unresolved_changes(health, [standing])
        assert kept == [standing] and h is health
    # another alarm of the axis stands: its status stays
    other = {**alarm("y", "break", [4.0, 5.0], id_="y-2"), "parameter": "coulomb"}
    h, kept = _withhold_unresolved_changes(health, [alarm("y", "change", [2.14, 3.34]), other])
    assert kept == [other] and h["y"]["status"] == "change" and "viscous" in h["y"]["withheld"]


def test_an_alarm_that_came_and_went_is_a_transient_not_a_fault() -> None:
    """An alarm the monitor cleared and that then stayed cleared for longer than it had
    lasted is moved to its axis's ``transients`` (a healthy 30-s mix: y Coulomb -1.3 N
    at a switch of motion, 8.0 s, cleared at 9.5 s, 20 s left). One cleared just
    before the end (a 30-s circle's periodic wear, onset 23.2 s, cleared 29.0 s), one
    cleared and raised again soon, and an active one stand."""
    from api.analysis import _withhold_transients

    def alarm(id_, onset, cleared, *, parameter="coulomb"):
        return {"id": id_, "axis": "y", "parameter": parameter, "kind": "wear",
                "onset": onset, "onset_history": onset, "magnitude": -1.3,
                "status": "active" if cleared is None else "cleared",
                "cleared_at": cleared, "cleared_at_history": cleared}

    health = {"y": {"status": "not_enough_baseline",
                    "parameters": {"coulomb": {"alarm_id": "y-1"}}}}
    came_and_went = alarm("y-1", 8.0, 9.5)
    h, kept = _withhold_transients(health, [came_and_went], 29.5)
    assert kept == []
    (tr,) = h["y"]["transients"]
    assert tr["lasted"] == pytest.approx(1.5) and tr["stayed_cleared"] == pytest.approx(20.0)
    assert h["y"]["status"] == "not_enough_baseline"
    assert h["y"]["parameters"]["coulomb"]["alarm_id"] is None
    assert "transients" not in health["y"]                 # the input is not changed
    for standing in ([alarm("y-1", 23.2, 29.0)], [alarm("y-1", 8.0, None)],
                     [alarm("y-1", 8.0, 9.5), alarm("y-2", 10.5, None)]):
        h, kept = _withhold_transients(health, standing, 29.5)
        assert len(kept) == len(standing) and h is health
    # raised again later on another parameter: the first still came and went
    _, kept = _withhold_transients(
        health, [alarm("y-1", 8.0, 9.5), alarm("y-2", 10.5, None, parameter="viscous")], 29.5)
    assert [a["id"] for a in kept] == ["y-2"]


def test_the_text_report_says_what_came_and_went_and_what_nothing_confirms() -> None:
    """analyze's text report prints an axis's transients and a parameter's unconfirmed
    last estimate, in the words a maintenance engineer reads."""
    from types import SimpleNamespace

    doc = {
        "history": {"n_runs": 1, "n_estimates": 117, "ordering": "file_name",
                    "baseline": {"runs": ["rec.parquet"], "run_end": "rec.parquet",
                                 "n_estimates": 20, "t_end": 5.25}},
        "runs": [{"relative_error": 0.049, "source": "rec.parquet"}],
        "model": {"axes": ["y"]},
        "settings": {"identification": {"window": 0.5, "window_step": 0.25}, "chosen": {}},
        "health": {"y": {"status": "healthy", "t_trusted": 29.5, "parameters": {
            "coulomb": {"kind": "none", "level": 6.0, "baseline": 6.07,
                        "unconfirmed": {"t": 29.68, "onset": 29.25, "change": -2.2}}},
            "transients": [{"parameter": "coulomb", "kind": "change", "onset": 8.0,
                            "cleared_at": 9.5, "magnitude": -1.33, "lasted": 1.5,
                            "stayed_cleared": 20.0, "alarm_id": "y-1"}]}},
        "trends": {"y": {"coulomb": {"unit": "N", "relative_change": -0.01}}},
        "alarms": [], "warnings": [], "files": [], "skipped_runs": [],
    }
    text = summary_text(SimpleNamespace(to_json_dict=lambda: doc))
    assert ("transient coulomb: -1.33 N at t = 8 s, back at the baseline from t = 9.5 s "
            "(lasted 1.5 s, then 20 s at the baseline): no fault") in text
    assert ("the last estimate (t = 29.68 s) is -2.2 N off the baseline, alone: no alarm, "
            "nothing later confirms it") in text
    assert "No alarms." in text
