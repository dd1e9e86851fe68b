"""Fault-injection campaigns (api.campaign, api.cli_campaign): spec, layout, scoring, the
command end to end, determinism across worker counts.

Measured figures quoted in comments come from the committed code on the 2-core
development machine (seed 0 unless stated).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from api.campaign import (
    CampaignSpec,
    FaultCase,
    RunPlan,
    campaign_from_mapping,
    campaign_layout,
    case_faults,
    default_campaign,
    load_campaign,
    monitor_campaign,
    quick_campaign,
    run_campaign,
    score_run,
)
from api.cli import build_parser
from api.cli import main as campaign_main
from api.cli_campaign import add_parser, summary_text
from monitor import Alarm, MonitorSettings, fit_baseline, replay_monitor
from plant.faults import apply_faults
from plant.model import xy_table

# -- the command end to end (the quick campaign) ---------------------------------------


@pytest.fixture(scope="session")
def quick_run(tmp_path_factory) -> tuple[dict, Path]:
    """``torquewatch campaign --quick --json`` into a temporary folder (about 40 s)."""
    out = tmp_path_factory.mktemp("campaign") / "out"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = campaign_main(["campaign", "--quick", "--out", str(out), "--json", "--workers", "2"])
    assert code == 0
    return json.loads(buf.getvalue()), out


@pytest.mark.slow
def test_quick_campaign_json_has_every_figure(quick_run) -> None:
    doc, _ = quick_run
    for key in ("campaign", "monitor", "baseline", "detection_rate", "false_alarms", "delay",
                "onset_error", "confusion", "classification", "determination", "warnings",
                "files", "elapsed_s"):
        assert key in doc, key
    fa = doc["false_alarms"]
    assert {"count", "exposure_hours", "per_hour", "upper_95_per_hour",
            "stated_per_hour"} <= set(fa)
    # 8 healthy runs x 50 s monitored
    assert fa["healthy_runs"] == 8 and fa["exposure_hours"] == pytest.approx(8 * 50 / 3600)
    assert {"median", "p90", "n"} <= set(doc["delay"]) and doc["delay"]["n"] == 12
    assert set(doc["confusion"]) == {"none", "break", "wear"}
    assert doc["baseline"]["minutes_per_batch"] == pytest.approx(25.0)
    assert doc["warnings"] == []        # no resolution-limited baseline, nothing skipped


@pytest.mark.slow
def test_quick_campaign_scores_healthy_break_and_wear(quick_run) -> None:
    doc, out = quick_run
    df = pd.read_parquet(out / "runs.parquet")
    csv = pd.read_csv(out / "runs.csv")
    assert list(csv.columns) == list(df.columns) and len(csv) == len(df)
    for col in ("onset", "delay", "onset_error", "separability"):
        np.testing.assert_allclose(csv[col], df[col], rtol=1e-12)   # nan where not scored
    assert (csv["detected_kind"] == df["detected_kind"]).all()
    assert len(df) == 20 and df["scenario"].nunique() == 13
    healthy = df[df["kind"] == "none"]
    assert (healthy["detected_kind"] == "none").all() and (healthy["false_alarms"] == 0).all()
    steps = df[df["kind"] == "break"]
    ramps = df[df["kind"] == "wear"]
    assert steps["detected"].all() and ramps["detected"].all()
    assert (steps["detected_kind"] == "break").all()
    assert (ramps["detected_kind"] == "wear").all()
    # determination: the right axis and parameter for every fault (12 of 12)
    faults = df[df["kind"] != "none"]
    assert (faults["detected_axis"] == faults["axis"]).all()
    assert (faults["detected_parameter"] == faults["parameter"]).all()
    coulomb = steps[steps["parameter"] == "coulomb"]
    assert len(coulomb) == 2 and set(coulomb["detected_axis"]) == {"x", "y"}
    # measured: step delays 1.1-2.6 s (2 s bins, announced at the bin's end), onset
    # errors within 1.3 s; ramp (+50 % per 60 s) delays 6.2-13.9 s
    assert steps["delay"].between(0.0, 5.0).all()
    assert steps["onset_error"].abs().max() < 3.0
    assert ramps["delay"].between(0.0, 25.0).all()
    assert doc["classification"]["accuracy"] == 1.0 and doc["determination"]["rate"] == 1.0
    assert df.attrs.get("units", {}).get("delay") == "s"


@pytest.mark.slow
def test_quick_campaign_writes_plots_and_summary(quick_run) -> None:
    doc, out = quick_run
    names = {Path(f).name for f in doc["files"]}
    assert names == {"runs.csv", "runs.parquet", "traces.png", "delays.png", "confusion.png",
                     "summary.json"}
    for name in ("traces.png", "delays.png", "confusion.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    saved = json.loads((out / "summary.json").read_text())
    assert saved["confusion"] == doc["confusion"]


@pytest.mark.slow
def test_quick_campaign_text_summary(quick_run) -> None:
    doc, _ = quick_run
    text = summary_text(doc)
    for phrase in ("False alarms on healthy runs: 0 in", "h of exposure", "Detection delay",
                   "90th percentile", "Onset-time error", "Confusion matrix",
                   "Correct determination (axis and parameter)", "step coulomb y +30 %"):
        assert phrase in text, phrase


# -- determinism ------------------------------------------------------------------------
def _tiny() -> CampaignSpec:
    """Two batches of 8 runs of 40 s, no ramps and no pre-run (about 10 s a batch)."""
    spec = quick_campaign()
    return replace(spec, scenario=replace(spec.scenario, duration=40.0, seed=7), runs=2,
                   healthy_runs=2, reference_runs=4, axes=("y",), parameters=("coulomb",),
                   kinds=("step",), onset=(20.0, 28.0), converge_time=0.0)


@pytest.fixture(scope="module")
def tiny_runs() -> tuple:
    spec = _tiny()
    return run_campaign(spec, workers=1), run_campaign(spec, workers=2)


@pytest.mark.slow
def test_same_result_with_one_or_two_workers(tiny_runs) -> None:
    one, two = tiny_runs
    pd.testing.assert_frame_equal(one.to_frame(), two.to_frame())
    np.testing.assert_array_equal(one.estimates.theta, two.estimates.theta)
    assert one.summary["confusion"] == two.summary["confusion"]


@pytest.mark.slow
def test_monitor_campaign_rescores_the_same_simulation(tiny_runs) -> None:
    one, _ = tiny_runs
    again = monitor_campaign(one, one.spec.monitor, workers=1)
    pd.testing.assert_frame_equal(again.to_frame(), one.to_frame())
    coarse = monitor_campaign(one, replace(one.spec.monitor, sample_period=4.0), workers=1)
    assert len(coarse.rows) == len(one.rows)
    with pytest.raises(ValueError, match="whole multiple"):
        monitor_campaign(one, replace(one.spec.monitor, sample_period=3.0))


# -- layout and faults --------------------------------------------------------------------
def test_layout_is_seeded_and_balanced() -> None:
    spec = default_campaign()
    a, b = campaign_layout(spec), campaign_layout(spec)
    assert a == b
    other = campaign_layout(replace(spec, scenario=replace(spec.scenario, seed=1)))
    assert [p.onset for p in other] != [p.onset for p in a]
    onsets = np.array([p.onset for p in a if p.case.kind != "healthy"])
    assert onsets.min() >= 40.0 and onsets.max() <= 70.0
    batches = np.bincount([p.batch for p in a])
    assert batches.tolist() == [466, 466]
    assert sum(p.case.kind == "healthy" for p in a) == 500 and len(a) == 932


def test_case_faults_step_ramp_and_amplitude() -> None:
    plant = xy_table()
    step = case_faults(FaultCase(kind="step", axis="y", parameter="coulomb", size=0.2), 10.0,
                       plant, 60.0)
    assert apply_faults(plant, step, 9.9).axis("y").coulomb_pos == pytest.approx(4.0)
    assert apply_faults(plant, step, 10.0).axis("y").coulomb_neg == pytest.approx(4.8)
    ramp = case_faults(FaultCase(kind="ramp", axis="x", parameter="viscous", size=0.5), 10.0,
                       plant, 60.0)
    # +50 % of 20 N s/m per 60 s
    assert apply_faults(plant, ramp, 70.0).axis("x").viscous_pos == pytest.approx(30.0)
    per = case_faults(FaultCase(kind="ramp", axis="y", parameter="periodic", size=0.6), 0.0,
                      plant, 60.0)
    a0 = plant.axis("y")
    a1 = apply_faults(plant, per, 30.0).axis("y")
    amp0 = math.hypot(a0.periodic_sin_pos, a0.periodic_cos_pos)
    amp1 = math.hypot(a1.periodic_sin_pos, a1.periodic_cos_pos)
    assert amp1 == pytest.approx(amp0 * 1.3, rel=1e-12)          # +0.6 / 60 s * 30 s
    assert math.atan2(a1.periodic_cos_pos, a1.periodic_sin_pos) == pytest.approx(
        math.atan2(a0.periodic_cos_pos, a0.periodic_sin_pos), abs=1e-12)


# -- the monitor sees the same bins ----------------------------------------------------------
def test_prebinned_estimates_give_the_monitor_its_own_bins(make_estimates, xy_labels,
                                                          xy_nominal) -> None:
    """The campaign's bin means (sample_period None) = the monitor's own 2 s binning."""
    rng = np.random.default_rng(5)
    t = np.arange(90_000) / 100.0                       # 900 s at 100 Hz
    labels = xy_labels
    truth = np.tile(xy_nominal, (t.size, 1))
    truth[t >= 700.0, labels.index("coulomb_y")] *= 1.2  # coulomb_y steps up
    theta = make_estimates(rng, t, truth)
    split = 60_000                                       # 600 s baseline, 300 s monitored
    raw = MonitorSettings(sample_period=2.0)
    base_raw = fit_baseline(t[:split], theta[:split], labels, settings=raw)
    res_raw = replay_monitor(t[split:], theta[split:], labels, settings=raw, baseline=base_raw)

    def bins(x: np.ndarray) -> np.ndarray:
        return x.reshape(-1, 200, *x.shape[1:]).mean(axis=1)

    pre = replace(raw, sample_period=None)
    base_pre = fit_baseline(bins(t[:split]), bins(theta[:split]), labels, settings=pre)
    res_pre = replay_monitor(bins(t[split:]), bins(theta[split:]), labels, settings=pre,
                             baseline=base_pre)
    for a, b in zip(base_raw.channels, base_pre.channels, strict=True):
        assert a.key == b.key
        np.testing.assert_allclose(a.reference.mean, b.reference.mean, rtol=1e-12)
        np.testing.assert_allclose(a.design.threshold, b.design.threshold, rtol=1e-9)
    assert [(x.key, str(x.kind)) for x in res_raw.alarms] == [(x.key, str(x.kind))
                                                               for x in res_pre.alarms]
    assert [x.key for x in res_raw.alarms] == [("y", "coulomb", "up")]
    np.testing.assert_allclose([x.onset for x in res_raw.alarms],
                               [x.onset for x in res_pre.alarms], atol=1e-9)


# -- scoring rules -------------------------------------------------------------------------
def _alarm(**changes: object) -> Alarm:
    fields = dict(
        id="coulomb_y-up-1", axis="y", parameter="coulomb", direction="up", kind="break",
        status="open", onset=30.0, onset_interval=(29.0, 31.0), onset_cusum=30.0,
        detected_at=31.0, last_detection=31.0, n_detections=1, value_before=4.4,
        value_before_interval=(4.3, 4.5), value_after=4.9, value_after_interval=(4.8, 5.0),
        magnitude=0.5, relative_change=0.11, slope=None, slope_interval=None, baseline=4.4,
        excitation=1.0, part="bearing", causes=(), asymmetric=False, remaining_life=None,
        log_likelihood_ratio=10.0, distinguishable=True, assessed=True, trend_level=4.9,
        trend_slope=0.0, trend_slope_std=0.01, settings={},
    )
    fields.update(changes)
    return Alarm(**fields)


@pytest.fixture(scope="module")
def white_baseline():
    """coulomb_y ~ 4.4 +- 0.1 and viscous_y ~ 13 +- 0.3 (white), 2 s samples."""
    rng = np.random.default_rng(1)
    t = np.arange(2000) * 2.0
    theta = np.stack([4.4 + 0.1 * rng.standard_normal(t.size),
                      13.0 + 0.3 * rng.standard_normal(t.size)], axis=1)
    settings = MonitorSettings(sample_period=None, parameters=("coulomb", "viscous"))
    return fit_baseline(t, theta, ["coulomb_y", "viscous_y"], settings=settings)


def _score(plan: RunPlan, alarms: list[Alarm], base) -> dict:
    return score_run(plan, alarms, base, spec=quick_campaign(), t_first=10.0, t_last=60.0,
                     lag=0.995)


def test_scoring_delay_false_alarm_and_determination(white_baseline) -> None:
    plan = RunPlan(run=0, case=FaultCase(kind="step", axis="y", parameter="coulomb", size=0.3),
                   onset=30.0, batch=0)
    early = _alarm(id="viscous_y-down-1", parameter="viscous", direction="down",
                   detected_at=20.0, magnitude=-0.9)
    first = _alarm(id="viscous_y-down-2", parameter="viscous", direction="down",
                   detected_at=30.5, magnitude=-0.6)        # 2 sigma_lr, raised first
    own = _alarm(detected_at=31.5, onset=30.2, magnitude=0.5)  # 5 sigma_lr
    row = _score(plan, [early, first, own], white_baseline)
    # the early alarm, and the viscous one besides the alarm that determines the fault
    assert row["pre_onset_alarms"] == 1 and row["extra_alarms"] == 1
    assert row["false_alarms"] == 2 and row["detected"]
    assert row["delay"] == pytest.approx(30.5 + 0.995 - 30.0)   # announced at the bin's end
    assert (row["detected_axis"], row["detected_parameter"]) == ("y", "coulomb")
    assert row["first_parameter"] == "viscous" and row["other_alarms"] == 1
    assert row["onset_error"] == pytest.approx(0.2)
    assert row["determination_correct"] and row["kind_correct"]
    assert row["exposure"] == pytest.approx(20.0)


def test_scoring_counts_a_repeat_alarm_on_the_faulted_parameter_as_false(white_baseline) -> None:
    plan = RunPlan(run=0, case=FaultCase(kind="step", axis="y", parameter="coulomb", size=0.3),
                   onset=30.0, batch=0)
    own = _alarm(detected_at=31.5, onset=30.2, magnitude=0.5)
    repeat = _alarm(id="coulomb_y-down-2", direction="down", detected_at=50.0, onset=48.0,
                    magnitude=-0.06)
    row = _score(plan, [own, repeat], white_baseline)
    assert row["detected"] and row["determination_correct"]
    assert (row["pre_onset_alarms"], row["extra_alarms"], row["false_alarms"]) == (0, 1, 1)
    # one alarm carrying its side effects is one event: no false alarm
    grouped = _score(plan, [own], white_baseline)
    assert grouped["false_alarms"] == 0 and grouped["extra_alarms"] == 0


def test_scoring_healthy_run_with_a_false_alarm(white_baseline) -> None:
    plan = RunPlan(run=1, case=FaultCase(kind="healthy"), onset=math.nan, batch=0)
    row = _score(plan, [_alarm(kind="wear")], white_baseline)
    assert not row["detected"] and row["false_alarms"] == 1
    assert row["detected_kind"] == "wear" and not row["kind_correct"]
    assert row["exposure"] == pytest.approx(50.0)
    assert _score(plan, [], white_baseline)["kind_correct"]


def test_scoring_a_ramp_too_fast_to_tell_counts_as_either(white_baseline) -> None:
    plan = RunPlan(run=2, case=FaultCase(kind="ramp", axis="y", parameter="coulomb", size=0.5),
                   onset=30.0, batch=0)
    # rise at the last assessment (4 s): 0.5 * 4 / 60 * 4.4 = 0.15 N: separability
    # 0.15^2 * (4 / 2) / (27 * 0.1^2) = 0.16 < chi2_{1, 0.95} = 3.84
    quick = _score(plan, [_alarm(detected_at=32.0, last_detection=33.0)], white_baseline)
    assert quick["either"] and quick["separability"] == pytest.approx(0.16, rel=0.1)
    assert quick["detected_kind"] == "break" and quick["kind_correct"]
    slow = _score(plan, [_alarm(detected_at=32.0, last_detection=58.0)], white_baseline)
    assert not slow["either"] and not slow["kind_correct"]


# -- the spec and its loader ------------------------------------------------------------------
def test_spec_from_toml_with_units(tmp_path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(
        "[simulation]\nduration = 90.0\nseed = 3\n"
        "[campaign]\nruns = 3\nhealthy_runs = 5\nreference_runs = 10\naxes = [\"y\"]\n"
        "parameters = [\"coulomb\", \"periodic\"]\nkinds = [\"ramp\"]\nramp_sizes = [0.2, 0.4]\n"
        "ramp_duration = 30.0\nonset = [30.0, 50.0]\nmonitor_from = 10.0\nforce_noise = 1.0\n"
        "[monitor]\nfalse_alarm_hours = 50.0\nmin_change_abs = {periodic = 0.1}\n"
    )
    spec = load_campaign(path)
    assert spec.scenario.duration == 90.0 and spec.scenario.seed == 3
    assert spec.scenario.log_every == 10                      # the campaign's default
    assert [c.name for c in spec.cases()] == [
        "healthy", "ramp coulomb y +20 %", "ramp coulomb y +40 %", "ramp periodic y +20 %",
        "ramp periodic y +40 %"]
    assert spec.n_test_runs == 5 + 4 * 3 and spec.n_bins == 40
    assert spec.plant().axis("x").force_noise == 1.0
    assert spec.monitor.false_alarm_hours == 50.0 and spec.monitor.sample_period == 2.0
    assert dict(spec.monitor.min_change_abs) == {"periodic": 0.1}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[campaign]\nrunz = 2\n", r"c\.toml: \[campaign\] unknown key\(s\) \['runz'\]"),
        ("[campaign]\nruns = -1\n", r"c\.toml: \[campaign\] runs must be an integer >= 0"),
        ("[campaign]\nreference_runs = 2.5\n", r"\[campaign\] reference_runs must be an integer"),
        ("[campaign]\nparameters = [\"inertia\"]\n", r"\[campaign\] parameters must be distinct"),
        ("[campaign]\naxes = [\"z\"]\n", r"\[campaign\] axes must be among the plant's"),
        ("[campaign]\nstep_sizes = [-1.5]\n", r"\[campaign\] step_sizes must be relative"),
        ("[campaign]\nonset = [10.0, 200.0]\n", r"\[campaign\] onset must be \[low, high\]"),
        ("[campaign]\nonset = 50.0\n", r"\[campaign\] onset must be an array"),
        ("[campaign]\nramp_duration = \"long\"\n", r"\[campaign\] ramp_duration must be a number"),
        ("[campaign]\nforce_noise = -0.1\n", r"\[campaign\] force_noise must be >= 0 \[N\]"),
        ("campaign = 3\n", r"c\.toml: \[campaign\] must be a table"),
        ("[monitor]\nfoo = 1\n", r"c\.toml: \[monitor\] unknown monitor settings \['foo'\]"),
        ("[monitor]\nfalse_alarm_hours = 0.0\n", r"\[monitor\] false_alarm_hours must be > 0"),
        ("[monitor]\nsample_period = 0.015\n", r"sample_period must be a multiple of the log"),
        ("[[fault]]\nkind = \"abrupt\"\n", r"c\.toml: \[\[fault\]\] tables are not used"),
        ("[plant]\npreset = \"nope\"\n", r"c\.toml: \[plant\] preset must be one of"),
        ("[simulation]\nduration = 30.0\n", r"onset must be \[low, high\]"),
        ("[campaign\n", r"c\.toml: not valid TOML"),
    ],
)
def test_loader_errors_name_file_table_and_key(tmp_path, text: str, match: str) -> None:
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_campaign(path)


def test_missing_file_and_cli_bad_input_exit_2(tmp_path, capsys) -> None:
    with pytest.raises(ValueError, match="no such file"):
        load_campaign(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[campaign]\nruns = -1\n")
    assert campaign_main(["campaign", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("torquewatch campaign: error: ")
    assert "[campaign] runs" in err[0]
    assert campaign_main(["campaign", str(bad), "--quick"]) == 2
    assert "not both" in capsys.readouterr().err


def test_mapping_defaults_are_the_default_campaign() -> None:
    spec = campaign_from_mapping({})
    ref = default_campaign()
    assert spec.cases() == ref.cases() and spec.n_test_runs == ref.n_test_runs == 932
    assert spec.monitor == ref.monitor and spec.scenario.duration == ref.scenario.duration


def test_parser_registers_the_campaign_subcommand() -> None:
    import argparse

    parser = argparse.ArgumentParser(prog="torquewatch")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["campaign", "c.toml", "--json", "--workers", "2"])
    assert (args.command, args.config, args.json, args.workers) == ("campaign", "c.toml", True, 2)
    assert build_parser().parse_args(["campaign", "--quick"]).quick


# -- mode = "recordings" (api.campaign_recordings) --------------------------------------------
from api.campaign import campaign_mode  # noqa: E402
from api.campaign_recordings import (  # noqa: E402
    RecordingCampaignSpec,
    _failure,
    recordings_campaign_from_mapping,
    recordings_summary_text,
    score_recording,
    summarize_recordings,
)

_TRUTH = {"kind": "break", "axis": "x", "parameter": "coulomb", "onset": 30.0,
          "duration": 60.0, "name": "r", "part": "tuning", "controller": "pid_ff",
          "trajectory": "mixed", "q_ref": True}


def _rec_alarm(**changes: object) -> dict:
    return {"axis": "x", "parameter": "coulomb", "kind": "break", "onset": 30.5,
            "detected_at": 32.0, "magnitude": 4.0, "side_effects": [], **changes}


def test_recording_scoring_right_wrong_and_false_alarms() -> None:
    ok = score_recording(_TRUTH, [_rec_alarm()], {"x": "break", "y": "healthy"})
    assert ok["answer"] == "alarm" and ok["right"] and ok["clean"]
    assert ok["delay"] == pytest.approx(2.0) and ok["onset_error"] == pytest.approx(0.5)
    # an alarm before the onset is false; the first one after it is the detection
    early = score_recording(_TRUTH, [_rec_alarm(detected_at=25.0, onset=24.0, axis="y"),
                                     _rec_alarm()], {})
    assert early["right"] and not early["clean"] and early["pre_onset_alarms"] == 1
    # the estimate that raised an alarm is its window's centre; the alarm is announced
    # when the window closes: a 4-s window centred 1 s before the onset closes after it
    straddle = _rec_alarm(detected_at=29.0, onset=29.5)
    assert score_recording(_TRUTH, [straddle], {})["pre_onset_alarms"] == 1
    closed = score_recording(_TRUTH, [straddle], {}, lag=2.0)
    assert closed["pre_onset_alarms"] == 0 and closed["right"]
    assert closed["detected_at"] == pytest.approx(31.0) and closed["delay"] == pytest.approx(1.0)
    # a second alarm on the faulted parameter is an extra, false alarm
    again = score_recording(_TRUTH, [_rec_alarm(), _rec_alarm(detected_at=58.0, onset=50.0)], {})
    assert (again["extra_alarms"], again["false_alarms"], again["clean"]) == (1, 1, False)
    # side effects inside the one alarm are not alarms
    grouped = score_recording(_TRUTH, [_rec_alarm(side_effects=[{"parameter": "viscous"}])], {})
    assert grouped["clean"] and grouped["side_effects"] == 1
    for changes, flag in (({"axis": "y"}, "axis_correct"), ({"kind": "wear"}, "kind_correct"),
                          ({"parameter": "viscous"}, "parameter_correct"),
                          ({"onset": 33.5}, "onset_correct")):
        row = score_recording(_TRUTH, [_rec_alarm(**changes)], {})
        assert row["detected"] and not row[flag] and not row["right"], changes
    # the onset tolerance is 3 s for a break, 15 s for wear
    wear = {**_TRUTH, "kind": "wear"}
    assert score_recording(wear, [_rec_alarm(kind="wear", onset=43.0, detected_at=50.0)],
                           {})["right"]
    assert not score_recording(wear, [_rec_alarm(kind="wear", onset=46.0, detected_at=50.0)],
                               {})["right"]
    # "change": break or wear not yet told apart. Not right, but not a wrong alarm where
    # axis, parameter and onset are right
    open_kind = score_recording(_TRUTH, [_rec_alarm(kind="change")], {"x": "change"})
    assert not open_kind["right"] and open_kind["undecided"] and open_kind["answer"] == "alarm"
    assert not score_recording(_TRUTH, [_rec_alarm(kind="change", onset=34.0)], {})["undecided"]
    # ... its onset is its interval: one that holds the true onset is undecided too
    wide = _rec_alarm(kind="change", onset=38.7, onset_interval=[20.7, 38.7])
    assert score_recording(_TRUTH, [wide], {})["undecided"]
    assert not score_recording(_TRUTH, [{**wide, "onset_interval": [31.0, 38.7]}],
                               {})["undecided"]
    assert not ok["undecided"]
    # an alarm that says its onset is not dated (the change began inside the baseline):
    # not right, not wrong where the true onset lies in its stated interval; wrong where not
    undated = _rec_alarm(onset=39.0, onset_dated=False, onset_interval=[0.3, 39.0])
    row = score_recording(_TRUTH, [undated], {"x": "break"})
    assert not row["right"] and row["undated"] and row["undecided"]
    assert "onset not dated" in _failure(row)
    outside = score_recording({**_TRUTH, "onset": 20.0},
                              [{**undated, "onset_interval": [25.0, 39.0]}], {"x": "break"})
    assert not outside["undated"] and not outside["undecided"] and not outside["right"]
    dated = score_recording(_TRUTH, [{**undated, "onset_dated": True}], {"x": "break"})
    assert not dated["undated"] and not dated["undecided"]


def test_recording_answers_healthy_not_enough_data_and_no_model() -> None:
    healthy = {**_TRUTH, "kind": "none", "axis": "", "parameter": "", "onset": math.nan}
    quiet = score_recording(healthy, [], {"x": "healthy", "y": "healthy"})
    assert quiet["answer"] == "healthy" and quiet["clean"] and quiet["false_alarms"] == 0
    loud = score_recording(healthy, [_rec_alarm(), _rec_alarm(axis="y")], {})
    assert loud["false_alarms"] == 2 and not loud["clean"]
    short = score_recording(_TRUTH, [], {"x": "not_enough_baseline", "y": "healthy"})
    assert short["answer"] == "not_enough_data" and not short["detected"]
    assert short["faulted_axis_status"] == "not_enough_baseline"
    # the faulted axis x says healthy: the answer reads "not enough data" (for y), and
    # the row keeps what x said, so the summary counts it as a silent miss
    hidden = score_recording(_TRUTH, [], {"x": "healthy", "y": "not_enough_baseline"})
    assert hidden["answer"] == "not_enough_data" and hidden["faulted_axis_status"] == "healthy"
    refused = score_recording(_TRUTH, [], {}, refused="no recording is long enough")
    assert refused["answer"] == "not_enough_data" and refused["refused"]
    failed = score_recording(_TRUTH, [], {}, refused="error: ValueError: bad file")
    assert failed["answer"] == "error" and not failed["detected"]
    assert score_recording(_TRUTH, [], {"x": "model_mismatch"})["answer"] == "no_model"
    assert score_recording(_TRUTH, [], {"x": "not_excited"})["answer"] == "not_excited"


def test_recording_summary_targets_shortest_and_parts() -> None:
    healthy = {**_TRUTH, "kind": "none", "axis": "", "parameter": "", "onset": math.nan}
    rows = []
    for part in ("tuning", "held_out"):
        for d, alarms in ((30.0, []), (60.0, [_rec_alarm()]), (120.0, [_rec_alarm()])):
            rows.append(score_recording({**_TRUTH, "duration": d, "part": part}, alarms,
                                        {"x": "not_enough_baseline"} if d == 30.0 else {}))
        rows.append(score_recording({**healthy, "duration": 90.0, "part": part}, [], {}))
    rows[-1] = score_recording({**healthy, "duration": 90.0, "part": "held_out"},
                               [_rec_alarm()], {})
    rows[1] = score_recording({**_TRUTH, "duration": 60.0, "part": "tuning"}, [],
                              {"x": "healthy", "y": "not_enough_baseline"})
    # a short recording whose alarm says break or wear is not told apart yet
    rows.append(score_recording({**_TRUTH, "duration": 45.0, "part": "held_out"},
                                [_rec_alarm(kind="change")], {"x": "change"}))
    summary = summarize_recordings(rows, RecordingCampaignSpec(quick=True))
    tuning, held = summary["parts"]["tuning"], summary["parts"]["held_out"]
    assert tuning["targets"]["right_60"] == 0.5 and tuning["targets"]["healthy_with_alarm"] == 0
    assert tuning["targets"]["silent_misses_60"] == 1 and held["targets"]["silent_misses_60"] == 0
    assert tuning["targets"]["short_not_enough_data"] == 1
    group = tuning["groups"]["pid_ff mixed"]
    assert group["shortest_decided"] == 90.0 and group["shortest_right"] == 120.0
    assert held["groups"]["pid_ff mixed"]["shortest_right"] == 60.0
    assert held["targets"]["healthy_with_alarm"] == 1
    assert held["targets"]["undecided_short"] == 1 and held["targets"]["short_wrong_alarms"] == 0
    assert held["all"]["false_alarms_per_hour"] == pytest.approx(1 / (90 / 3600))
    text = recordings_summary_text(summary)
    assert "== part tuning: 4 recordings" in text and "== part held_out" in text
    assert "healthy recordings with an alarm: 1 of 1" in text
    assert "faulted axis answered healthy (silent miss): 1" in text


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"campaign": {"mode": "recordings", "runs": 3}}, r"unknown key\(s\) \['runs'\]"),
        ({"campaign": {"mode": "recordings"}, "plant": {}}, r"table\(s\) \['plant'\] are not used"),
        ({"campaign": {"mode": "recordings", "durations": 60}}, "durations must be an array"),
        ({"campaign": {"mode": "recordings", "controllers": ["lqr"]}}, "controllers must be"),
        ({"campaign": {"mode": "recordings", "spatial_frequency": False}},
         "spatial_frequency = false"),
        ({"campaign": {"mode": "recordings", "format": "xlsx"}}, "format must be"),
    ],
)
def test_recordings_campaign_keys_are_checked(data: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        recordings_campaign_from_mapping(data, where="c.toml")


def test_campaign_mode_and_closed_loop_refuses_a_conventional_controller() -> None:
    assert campaign_mode({"campaign": {"mode": "recordings"}}) == "recordings"
    with pytest.raises(ValueError, match="mode must be one of"):
        campaign_mode({"campaign": {"mode": "replay"}}, where="c.toml")
    with pytest.raises(ValueError, match="monitors the adaptive controller's estimates"):
        campaign_from_mapping({"controller": {"kind": "pid"}}, where="c.toml")
    with pytest.raises(ValueError, match="mode must be 'closed_loop' here"):
        campaign_from_mapping({"campaign": {"mode": "recordings"}}, where="c.toml")
    assert campaign_from_mapping({"campaign": {"mode": "closed_loop"}}).runs == 12


@pytest.fixture(scope="session")
def quick_recordings(tmp_path_factory) -> tuple[dict, Path]:
    """``torquewatch campaign --mode recordings --quick --json`` (about 30 s)."""
    out = tmp_path_factory.mktemp("recordings") / "out"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = campaign_main(["campaign", "--mode", "recordings", "--quick", "--out", str(out),
                              "--json", "--workers", "1"])
    assert code == 0
    return json.loads(buf.getvalue()), out


@pytest.mark.slow
def test_quick_recordings_campaign_end_to_end(quick_recordings) -> None:
    doc, out = quick_recordings
    assert doc["campaign"]["recordings"] == 3 and doc["campaign"]["mode"] == "recordings"
    names = {Path(f).name for f in doc["files"]}
    assert names == {"runs.csv", "runs.parquet", "alarms.json", "recordings.png", "summary.json"}
    png = (out / "recordings.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert (out / "machine.toml").read_text().count("spatial_frequency") == 1
    df = pd.read_parquet(out / "runs.parquet")
    assert len(df) == 3 and len(list((out / "recordings").glob("*.parquet"))) == 3
    assert set(df["answer"]) <= {"alarm", "healthy", "not_enough_data", "not_excited",
                                 "no_model"}
    # what analyze says at its defaults (measured): the healthy recording gets no alarm and
    # the +60 % Coulomb break of x at 28 s is named right (x, coulomb, break, onset 28.0 s)
    healthy = df[df["kind"] == "none"].iloc[0]
    assert healthy["n_alarms"] == 0
    coulomb = df[df["parameter"] == "coulomb"].iloc[0]
    assert bool(coulomb["right"]), coulomb["failure"]
    # the row is reproducible from the files with the command a user runs
    from api.analysis import analyze

    report = analyze([out / str(coulomb["file"])], machine_config=out / "machine.toml",
                     workers=1, plots=False)
    first = min(report.alarms, key=lambda a: a["detected_at"])
    assert (first["axis"], first["parameter"], first["kind"]) == ("x", "coulomb", "break")
    assert first["onset"] == pytest.approx(coulomb["onset_estimate"])


def test_cli_mode_must_agree_with_the_file(tmp_path, capsys) -> None:
    path = tmp_path / "c.toml"
    path.write_text('[campaign]\nmode = "recordings"\nper_group = 1\n')
    code = campaign_main(["campaign", str(path), "--mode", "closed_loop", "--out",
                          str(tmp_path / "o")])
    assert code == 2
    assert "disagrees" in capsys.readouterr().err


@pytest.mark.slow
def test_recordings_campaign_reuses_a_folder_that_holds_the_set(quick_recordings, tmp_path) -> None:
    import shutil

    from api.campaign_recordings import run_recordings_campaign

    _, out = quick_recordings
    copy = tmp_path / "again"
    shutil.copytree(out, copy)
    made = {p.name: p.stat().st_mtime_ns for p in (copy / "recordings").glob("*.parquet")}
    again = run_recordings_campaign(RecordingCampaignSpec(quick=True), copy, workers=1)
    # analysed again, not simulated again: the recordings are the same files
    assert {p.name: p.stat().st_mtime_ns for p in (copy / "recordings").glob("*.parquet")} == made
    before = pd.read_parquet(out / "runs.parquet")
    assert list(again.to_frame()["answer"]) == list(before["answer"])
    assert list(again.to_frame()["n_alarms"]) == list(before["n_alarms"])
    # the folder says which set it holds; another seed is another set (made anew)
    from api.campaign_recordings import _manifest

    manifest = (copy / "recordings" / "manifest.json").read_text()
    assert manifest == _manifest(RecordingCampaignSpec(quick=True))
    assert manifest != _manifest(RecordingCampaignSpec(quick=True, seed=1))
