"""torquewatch explain (api.discrepancy): concealed effects found on the right axis with
their parameters, nothing found on clean recordings, bad input refused, EMPS held out.

The recordings come from the seeded concealed set of tests/test_api_explain_cases.py;
the tolerances below are the measured errors with a margin (see the README table).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from test_api_explain_cases import Case, generate

from api.discrepancy import GAIN_MIN, controller_from_config, explain
from api.machine_config import machine_config_from_mapping
from estimator.candidates import prepare
from estimator.identify import FilterSettings, regression_data
from plant.recording import Samples

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"


def _findings(doc: dict) -> list[tuple[str, str]]:
    return [(f["axis"], f["physics"]) for f in doc["findings"]]


@pytest.fixture(scope="module")
def concealed() -> dict[str, tuple[Samples, dict]]:
    cases = {
        "clean_pid": Case(controller="pid_ff", task="varying_circle", seed=11, duration=12.0),
        "clean_pd": Case(controller="pd", task="point_to_point", seed=12, duration=12.0),
        "clean_adaptive": Case(controller="adaptive", task="mixed", seed=13, duration=12.0),
        "periodic_x": Case(controller="pd", task="varying_circle", seed=14, duration=12.0,
                           effects=(("periodic", "x", 1.0),)),
        "two": Case(controller="adaptive", task="varying_circle", seed=15, duration=12.0,
                    effects=(("position_friction", "x", 1.0), ("drift", "y", 1.0))),
        "offset_y": Case(controller="pid_ff", task="varying_circle", seed=16, duration=12.0,
                         effects=(("offset", "y", 1.0),)),
        "delay_y": Case(controller="pid_ff", task="varying_circle", seed=17, duration=12.0,
                        effects=(("delay", "y", 1.0),)),
    }
    runs = generate(list(cases.values()))
    return dict(zip(cases, runs, strict=True))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["clean_pid", "clean_pd", "clean_adaptive"])
def test_no_finding_on_clean_recordings(concealed, name) -> None:
    doc = explain([concealed[name][0]]).document
    assert doc["findings"] == []
    # the held-out error is what the nominal model leaves: noise and smooth-sign effects
    assert doc["heldout"]["relative_error_after"] == doc["heldout"]["relative_error_before"]


@pytest.mark.slow
def test_periodic_found_with_its_pitch_and_amplitude(concealed) -> None:
    s, truth = concealed["periodic_x"]
    doc = explain([s]).document
    assert _findings(doc) == [("x", "periodic")]
    f = doc["findings"][0]
    tr = truth[("periodic", "x")]
    assert f["parameters"]["spatial_frequency"] == pytest.approx(tr["spatial_frequency"],
                                                                 rel=0.01)
    assert f["parameters"]["amplitude"] == pytest.approx(tr["amplitude"], rel=0.1)
    assert f["evidence"]["heldout_gain"] > GAIN_MIN
    assert f["fit"]["heldout_rms_after"] < 0.8 * f["fit"]["heldout_rms_before"]
    assert doc["heldout"]["relative_error_after"] < doc["heldout"]["relative_error_before"]


@pytest.mark.slow
def test_two_effects_on_two_axes_are_both_found(concealed) -> None:
    s, truth = concealed["two"]
    doc = explain([s]).document
    found = dict(_findings(doc))
    assert found == {"x": "position_friction", "y": "drift"}
    pf = next(f for f in doc["findings"] if f["axis"] == "x")["parameters"]
    tr = truth[("position_friction", "x")]
    assert pf["start"] == pytest.approx(tr["start"], abs=0.02)  # one interval edge [m]
    assert pf["end"] == pytest.approx(tr["end"], abs=0.02)
    assert pf["friction_change"] == pytest.approx(tr["friction_change"], rel=0.2)
    dr = next(f for f in doc["findings"] if f["axis"] == "y")["parameters"]
    assert dr["parameter"] == "coulomb"
    assert dr["rate"] == pytest.approx(truth[("drift", "y")]["rate"], rel=0.2)


@pytest.mark.slow
def test_offset_and_asymmetry_are_reported_ambiguous_when_the_motion_cannot_tell(
        concealed) -> None:
    """While the axis moves, a constant force and a Coulomb difference between the
    directions are the same column; at rest friction is set-valued. So: both names."""
    s, truth = concealed["offset_y"]
    doc = explain([s]).document
    assert len(doc["findings"]) == 1
    f = doc["findings"][0]
    assert (f["axis"], f["physics"]) == ("y", "ambiguous")
    assert set(f["candidates"]) == {"offset", "asymmetry"}
    value = f["parameters"].get("offset", f["parameters"].get("coulomb_difference", 0) / 2)
    assert value == pytest.approx(truth[("offset", "y")]["offset"], rel=0.1)


@pytest.mark.slow
def test_actuator_lag_found_with_its_time_constant(concealed) -> None:
    s, truth = concealed["delay_y"]
    doc = explain([s]).document
    assert _findings(doc) == [("y", "delay")]
    tau = doc["findings"][0]["parameters"]["time_constant"]
    assert tau == pytest.approx(truth[("delay", "y")]["time_constant"], rel=0.15)


def test_json_document_has_the_issue_keys(concealed) -> None:
    doc = explain([concealed["periodic_x"][0]], candidates=["periodic"]).document
    assert set(doc) >= {"findings", "nominal", "final", "heldout", "simulation"}
    f = doc["findings"][0]
    assert set(f) >= {"axis", "physics", "where", "parameters", "evidence", "fit"}
    assert set(f["fit"]) == {"rms_before", "rms_after", "heldout_rms_before",
                             "heldout_rms_after"}
    assert 0 < doc["nominal"]["relative_error"] < 1  # a fraction
    json.dumps(doc)  # plain JSON


def test_too_short_recording_is_refused_with_the_reason(concealed) -> None:
    s = concealed["clean_pid"][0]
    short = s.rows(0, 3000)
    with pytest.raises(ValueError, match="too short to explain"):
        explain([short])


def test_unexciting_recording_names_the_parameters() -> None:
    """Constant speed one way: Coulomb and viscous friction are the same constant."""
    t = np.arange(0.0, 12.0, 0.001)
    q = np.stack((0.1 + 0.05 * t, 0.2 + 0.03 * t), axis=1)
    rng = np.random.default_rng(0)
    f = 5.0 + 20.0 * 0.05 + 0.1 * rng.standard_normal((t.size, 2))
    s = Samples(t=t, q=q, f=f, axis_names=("x", "y"), source="constant_speed.csv")
    with pytest.raises(ValueError, match=r"cannot be identified.*coulomb_x") as exc:
        explain([s])
    assert "viscous_x" in str(exc.value) and "does not excite" in str(exc.value)


def test_prepared_columns_equal_the_identification_regressor(concealed) -> None:
    from api.machine_config import MachineConfig, model_plan

    s = concealed["clean_pid"][0]
    spec = model_plan(MachineConfig(), s.axis_names, ("m", "m")).spec()
    rec = prepare(s.t, s.q, s.f, axis_names=s.axis_names, filters=FilterSettings())
    ref = regression_data(s.t, s.q, s.f, spec)
    y = rec.filtered(spec.columns(rec.q, rec.dq, rec.ddq))
    np.testing.assert_allclose(rec.t_out, ref.t, rtol=0, atol=1e-12)
    # the identification leaves an axis's samples at rest out (zero rows), by the rule
    # explain applies with its own share
    from estimator.identify import REST_FRACTION

    moving = rec.moving(FilterSettings().rest_speed_for(spec.structure.v_eps), REST_FRACTION)
    np.testing.assert_array_equal(ref.moving, moving)
    assert 0.5 < moving.mean() < 1.0  # the PID record rests at its reversals
    np.testing.assert_allclose(y * moving[..., None], ref.y, rtol=1e-9,
                               atol=1e-9 * np.abs(ref.y).max())
    np.testing.assert_allclose(rec.f_out * moving, ref.f, rtol=1e-9,
                               atol=1e-9 * np.abs(ref.f).max())


@pytest.mark.slow
@pytest.mark.skipif(not (REAL / "emps").is_dir(), reason="shared/data/real/emps is absent")
def test_emps_found_model_beats_nominal_on_the_held_out_record() -> None:
    """Fit on DATA_EMPS.mat, test on DATA_EMPS_PULSES.mat (the benchmark's cross-test).
    Published IDIM-LS cross-test error with offset: 5.98 %; measured here 3.3 %."""
    config = machine_config_from_mapping({"controller": {
        "kind": "cascade_pp", "kp": 160.18, "kv": 243.45, "force_gain": 35.15065188,
        "saturation": 10.0}})  # the EMPS loop of its SOURCE.md
    doc = explain([REAL / "emps" / "DATA_EMPS.mat"],
                  heldout=[REAL / "emps" / "DATA_EMPS_PULSES.mat"],
                  machine_config=config).document
    held = doc["heldout"]
    assert held["kind"] == "recordings"
    assert held["relative_error_after"] < 0.8 * held["relative_error_before"]
    assert held["relative_error_after"] < 0.0598
    assert doc["findings"] and all(f["axis"] == "x" for f in doc["findings"])
    assert math.isfinite(doc["final"]["relative_error"])
    # simulation check: the model under the EMPS cascade loop, driven by the reference
    sim = doc["simulation"]
    assert sim["after"]["force_relative_error"] < sim["before"]["force_relative_error"]
    assert sim["after"]["force_relative_error"] < 0.058  # published simulation: 5.8 %
    assert sim["after"]["position_relative_error"] < 1.38e-4  # published: 0.0138 %


@pytest.mark.parametrize(("table", "match"), [
    ({"kind": "pi", "kp": 1.0}, "kind must be one of"),
    ({"kind": "cascade_pp", "kp": 1.0}, "needs kv"),
    ({"kind": "pid", "kp": 1.0, "kv": 2.0}, r"unknown key\(s\) \['kv'\]"),
    ({"kind": "pid", "kp": -1.0}, "kp must be >= 0"),
    ({"kind": "pid", "kp": [1.0, 2.0, 3.0]}, "must be a number or 2 numbers"),
])
def test_controller_table_is_validated(table, match) -> None:
    with pytest.raises(ValueError, match=match):
        controller_from_config(table, 2)


def test_simulation_check_reproduces_a_model_matched_recording() -> None:
    """A recording made by the model itself under the configured PID: the simulation
    check's position and force errors are ~0 (the integrator's, 1e-6)."""
    dt, n = 1e-3, 6000
    t = np.arange(n) * dt
    q_ref = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.05 * np.sin(2 * np.pi * 1.3 * t))[:, None]
    m, fc, fv, kp, kd = 4.0, 5.0, 15.0, 4000.0, 120.0
    q, v, qp = np.zeros(n), 0.0, 0.0
    f = np.zeros(n)
    x = q_ref[0, 0]
    dq_ref = np.gradient(q_ref[:, 0], dt)
    for k in range(n):  # the same discretization as the check
        dq_m = (x - qp) / dt if k else 0.0
        f[k] = kp * (q_ref[k, 0] - x) + kd * (dq_ref[k] - dq_m)
        q[k] = x
        acc = (f[k] - fc * np.tanh(v / 1e-3) - fv * v) / m
        qp = x
        v += dt * acc
        x += dt * v
    s = Samples(t=t, q=q[:, None], f=f[:, None], q_ref=q_ref, axis_names=("x",),
                source="model.csv")
    config = machine_config_from_mapping({"controller": {"kind": "pid", "kp": kp, "kd": kd}})
    doc = explain([s], machine_config=config).document
    sim = doc["simulation"]
    assert sim["before"]["position_relative_error"] < 1e-3
    assert sim["before"]["force_relative_error"] < 0.05


@pytest.mark.slow
def test_cli_explain_writes_report_json_and_plots(concealed, tmp_path, capsys) -> None:
    from api.cli import main

    s = concealed["periodic_x"][0]
    path = tmp_path / "rec.csv"
    s.to_frame().to_csv(path, index=False)
    out = tmp_path / "out"
    assert main(["explain", str(path), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [(f["axis"], f["physics"]) for f in doc["findings"]] == [("x", "periodic")]
    assert (out / "explain.txt").read_text().startswith("Nominal model")
    assert {p.name for p in out.glob("*.png")} == {"explain_residual_x.png",
                                                    "explain_residual_y.png",
                                                    "explain_fit.png"}


def test_structured_residual_no_candidate_explains_is_reported_unknown() -> None:
    """1 N more friction only in the speed band 0.15..0.25 m/s: no catalog physics has
    that shape, so explain says "unknown", where (that band) and how big, not a name."""
    dt = 1e-3
    t = np.arange(0.0, 16.0, dt)
    rng = np.random.default_rng(1)
    q = 0.5 + 0.1 * np.sin(2 * np.pi * 0.4 * t) + 0.05 * np.sin(2 * np.pi * 0.9 * t + 1.0)
    dq = np.gradient(q, dt)
    ddq = np.gradient(dq, dt)
    band = (np.abs(dq) > 0.15) & (np.abs(dq) < 0.25)
    f = (4.0 * ddq + 5.0 * np.tanh(dq / 1e-3) + 15.0 * dq + 1.0 * np.sign(dq) * band
         + 0.05 * rng.standard_normal(t.size))
    s = Samples(t=t, q=q[:, None], f=f[:, None], axis_names=("x",), source="band.csv")
    doc = explain([s]).document
    assert [(f["axis"], f["physics"]) for f in doc["findings"]] == [("x", "unknown")]
    lo, hi = doc["findings"][0]["where"]["velocity"]
    assert 0.1 < lo < 0.2 and 0.2 < hi < 0.3  # the band, to one velocity bin
    assert 0.4 < doc["findings"][0]["where"]["mean_residual"] < 1.0  # [N]


@pytest.mark.slow
def test_compliance_found_with_its_resonance_and_load() -> None:
    """A 12 Hz belt behind the x drive (13 kg load, 8 N load friction), PID with
    feed-forward: compliance on x, resonance within 15 %, load mass within 20 %."""
    (s, truth), = generate([Case(controller="pid_ff", task="varying_circle", seed=18,
                                 duration=12.0, effects=(("compliance", "x", 1.0),))])
    doc = explain([s]).document
    first = doc["findings"][0]
    # named, or ambiguous within the transmission family with compliance the best fit
    assert first["axis"] == "x"
    assert first["physics"] == "compliance" or (
        first["physics"] == "ambiguous" and first["best_candidate"] == "compliance"
        and set(first["candidates"]) == {"compliance", "backlash"})
    # no second finding on x mimicking what the two-mass fit leaves
    assert [f["axis"] for f in doc["findings"]] == ["x"]
    tr = truth[("compliance", "x")]
    p = first["parameters"]
    assert p["resonance_frequency"] == pytest.approx(tr["resonance_frequency"], rel=0.15)
    assert p["load_mass"] == pytest.approx(tr["load_mass"], rel=0.2)


_TRANSMISSION = {"compliance", "backlash"}


@pytest.mark.slow
def test_backlash_is_named_backlash_or_ambiguous_with_backlash_never_a_wrong_name() -> None:
    """A 0.5 mm play in the y belt (PID with feed-forward): every finding on y is backlash
    or ambiguous with backlash among transmission names only; nothing on x."""
    (s, _), = generate([Case(controller="pid_ff", task="varying_circle", seed=19,
                             duration=12.0, effects=(("backlash", "y", 1.0),))])
    doc = explain([s]).document
    assert doc["findings"], "the play was not found"
    for f in doc["findings"]:
        assert f["axis"] == "y"
        names = set(f["candidates"]) if f["physics"] == "ambiguous" else {f["physics"]}
        assert "backlash" in names and names <= _TRANSMISSION, names
    assert doc["heldout"]["relative_error_after"] < 0.8 * doc["heldout"]["relative_error_before"]
