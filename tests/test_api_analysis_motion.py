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
