"""analyze on a mix of motions: the monitor compares like with like (monitor.motion)."""

from __future__ import annotations

import math

import pytest

from api.analysis import analyze
from api.machine_config import machine_config_from_mapping
from api.testset import RecordingCase, RecordingFault, generate_recording
from plant.recording import write_recording

#: The test set's machine geometry: one periodic cycle per 0.12 m pulley turn.
GEOMETRY = {"model": {"spatial_frequency": 2.0 * math.pi / 0.12}}
BREAK = RecordingFault(kind="break", axis="y", parameter="coulomb", onset=75.0, size=0.4)


@pytest.fixture(scope="module")
def mixes(tmp_path_factory):
    """120 s of the test set's mix (circle, moves, multi-sine; a 40-s cycle) under PID +
    feed-forward, seed 1 (not a recording of the scored set): healthy, and with y's
    Coulomb friction up 40 % from 75 s."""
    folder = tmp_path_factory.mktemp("mix")
    out = {}
    for name, fault in (("healthy", None), ("break", BREAK)):
        case = RecordingCase(controller="pid_ff", trajectory="mixed", duration=120.0,
                             seed=1, fault=fault)
        samples, _ = generate_recording(case)
        out[name] = folder / f"{name}.parquet"
        write_recording(samples, out[name])
    return out


@pytest.mark.slow
def test_a_break_on_a_mix_is_found_where_the_segments_scatter_would_hide_it(mixes):
    config = machine_config_from_mapping(GEOMETRY)
    report = analyze([mixes["break"]], machine_config=config, workers=1)
    assert [(a["axis"], a["parameter"], a["kind"]) for a in report.alarms] == [
        ("y", "coulomb", "break")]
    assert abs(report.alarms[0]["onset"] - BREAK.onset) <= 3.0
    assert report.status["y"] == "break"
    corrected = report.baseline["motion_corrected"]
    # the estimates follow the segment: corrected, the long-run std falls to 0.11 of
    # the uncorrected one (measured; coulomb_x 0.17, viscous_y 0.14)
    assert corrected["coulomb_y"]["long_run_std_ratio"] < 0.3
    assert set(corrected["coulomb_y"]["sources"]) <= {"coulomb_y", "viscous_y", "periodic_y"}
    # without the correction the baseline cannot resolve the break: no alarm, and y says
    # so instead of "healthy"
    off = machine_config_from_mapping({**GEOMETRY, "monitor": {"motion_correction": False}})
    plain = analyze([mixes["break"]], machine_config=off, workers=1)
    assert plain.alarms == ()
    assert plain.status["y"] == "not_enough_baseline"
    assert plain.baseline["motion_corrected"] == {}


@pytest.mark.slow
def test_the_healthy_mix_raises_no_alarm_and_y_says_what_it_resolves(mixes):
    config = machine_config_from_mapping(GEOMETRY)
    report = analyze([mixes["healthy"]], machine_config=config, workers=1)
    assert report.alarms == ()
    assert report.status["y"] == "healthy"
    # "healthy" covers changes of the smallest size (10 %): measured 0.52 N on 5.2 N
    coulomb = report.health["y"]["parameters"]["coulomb"]
    assert coulomb["detectable_change"] <= 1.5 * coulomb["min_change"]
    # x's periodic amplitude and viscous scatter too much for a 40-s baseline: said so
    assert report.status["x"] == "not_enough_baseline"


@pytest.mark.slow
def test_a_correction_that_follows_weakly_excited_windows_is_not_kept(tmp_path):
    """A healthy 60-s varying-speed circle (PID, plain table; bench_analyze --shortest):
    the 19-s baseline holds one speed swing. Fitted on it, y's viscous estimate follows
    the viscous excitation (long-run std ratio 0.56), but the fit leans on weakly
    excited windows: its leave-one-out error is 0.79 of the mean's. Kept, it raised a
    7.7 N s/m "wear" at 53 s; refused, there is no alarm."""
    from api.scenario import ControllerConfig, Scenario, run_scenario
    from plant.faults import AbruptFault
    from plant.model import xy_table
    from plant.recording import Samples
    from plant.trajectories import VaryingCircle

    plant = xy_table(force_noise_x=0.5, force_noise_y=0.5, encoder_resolution_x=1e-6,
                     encoder_resolution_y=1e-6)
    sc = Scenario(plant=plant, trajectory=VaryingCircle(), duration=60.0, seed=13,
                  controller=ControllerConfig(kind="pid"))
    # the bench's batch: the healthy run beside a faulted one (the same noise draw)
    res = run_scenario(sc, faults_per_run=((), (AbruptFault(axis="x", parameter="coulomb",
                                                            t_start=20.0, factor=1.5),)))
    s = res.to_samples(0)
    keep = s.t < 60.0
    path = tmp_path / "circle.parquet"
    write_recording(Samples(t=s.t[keep], q=s.q[keep], f=s.f[keep], axis_names=s.axis_names),
                    path)
    report = analyze([path], workers=1)
    assert report.alarms == ()
    assert "viscous_y" not in report.baseline["motion_corrected"]
    assert report.status == {"x": "healthy", "y": "healthy"}
