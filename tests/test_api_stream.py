"""Streaming identification and monitoring of one machine (api.stream)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from api.analysis import analyze
from api.machine_config import MachineConfig, machine_config_from_mapping
from api.stream import (
    BatchError,
    MachineState,
    baseline_duration,
    decode_estimates,
    downsample_minmax,
    stream_window,
)
from tests._service_data import BREAK_CONFIG, BREAK_T, batches, cached_break_recording


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from plant.recording import read_recording

    path = cached_break_recording(tmp_path_factory.mktemp("rec"))
    return path, read_recording(path)


def _stream(samples, config, size: int, *, reload: bool) -> tuple[MachineState, list]:
    st = MachineState(config=config)
    rows = []
    for body in batches(samples, size):
        r, _ = st.ingest_samples(np.array(body["t"]), body["axes"])
        rows += r
        if reload:  # what a restarted service does: rebuild from the stored columns
            st = MachineState.load(config, st.mode, st.dump_stream(), st.dump_monitor(),
                                   st.t_last, st.n_samples)
    return st, rows


@pytest.mark.slow
def test_streamed_recording_gives_the_alarms_of_analyze(recording) -> None:
    path, samples = recording
    config = machine_config_from_mapping(BREAK_CONFIG)
    report = analyze([path], machine_config=config, workers=1)
    st, rows = _stream(samples, config, 1000, reload=False)
    health = st.health({})
    assert report.status == {"x": "healthy", "y": "break"}
    assert {a: h["status"] for a, h in health["health"].items()} == report.status
    got, want = health["all_alarms"], report.alarms
    assert len(got) == len(want) == 1
    a, b = got[0], want[0]
    # the same event, detected on the same window
    for k in ("id", "axis", "parameter", "kind", "direction", "onset", "onset_interval",
              "onset_cusum", "detected_at", "part", "causes"):
        assert a[k] == b[k], k
    assert abs(a["onset"] - BREAK_T) <= 2.0
    # values: the same windows; chunking changes the summation order, measured relative
    # differences <= 3e-15; tolerance 1e-9
    for k in ("value_before", "value_after", "magnitude", "baseline"):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-9)
    # the stream's last window is still open: analyze saw one more detection
    assert a["n_detections"] in (b["n_detections"], b["n_detections"] - 1)
    # every window analyze gives, up to the stream's open one
    assert len(rows) == report.estimates.n_rows - 1
    d = decode_estimates([r["data"] for r in rows], len(report.labels))
    np.testing.assert_allclose(d["theta"], report.estimates.theta[:-1], rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(d["t_start"], report.estimates.t_start[:-1])


@pytest.mark.slow
def test_a_fault_inside_the_baseline_gives_not_enough_baseline_as_analyze(recording) -> None:
    """[baseline] duration 80 s takes in the break at 63 s: the monitor is calibrated on
    it and cannot see it; analyze's step test on the baseline finds it (issue 9: the
    stream answers as analyze on the same recording)."""
    path, samples = recording
    config = machine_config_from_mapping({**BREAK_CONFIG, "baseline": {"duration": 80.0}})
    report = analyze([path], machine_config=config, workers=1)
    st, _ = _stream(samples, config, 1000, reload=False)
    health = st.health({})["health"]
    assert report.status == {"x": "healthy", "y": "not_enough_baseline"}
    assert {a: h["status"] for a, h in health.items()} == report.status
    got, want = health["y"]["baseline_change"], report.health["y"]["baseline_change"]
    assert set(got) == set(want) == {"coulomb"}
    # the same step; the stream's windows are those of analyze but its last (still open)
    # and its excitation reference (the baseline's motion, not the first 300 s)
    assert got["coulomb"]["at"] == pytest.approx(want["coulomb"]["at"], abs=2.0)
    assert abs(got["coulomb"]["at"] - BREAK_T) <= 2.0
    assert got["coulomb"]["change"] == pytest.approx(want["coulomb"]["change"], rel=0.02)
    assert got["coulomb"]["change"] > 3.0  # 4 N -> 8 N
    assert "not steady" in health["y"]["reason"] and "baseline_change" not in health["x"]
    assert health["y"]["open_alarms"] == [] and st.health({})["alarms"] == []
    # operating range: the baseline's RMS speeds widened by 10 %, as analyze's
    want_range = report.baseline["operating_range"]
    for k in ("speed_low", "speed_high"):
        assert st.operating_range[k] == pytest.approx(want_range[k], rel=1e-6)
    assert st.operating_range["outside_share"] == want_range["outside_share"] == 0.0
    # the step test and the range survive a reload (the service's restart)
    back = MachineState.load(config, st.mode, st.dump_stream(), st.dump_monitor(),
                             st.t_last, st.n_samples)
    assert json.dumps(back.health({})) == json.dumps(st.health({}))


@pytest.mark.slow
def test_windows_outside_the_baseline_s_speeds_are_not_compared(recording,
                                                                 monkeypatch) -> None:
    """After the baseline the recording is replayed at 1.5 times the speed (time
    scaled by 1 / 1.5, force too except that inertia is not scaled: only the speed
    matters here): every later window is outside the range and counts as not excited."""
    import api.stream

    monkeypatch.setattr(api.stream, "HISTORY_WINDOWS", 30)  # the kept history is bounded
    _, samples = recording
    config = machine_config_from_mapping(BREAK_CONFIG)
    st = MachineState(config=config)
    t = samples.t
    cut = int(np.searchsorted(t, 50.0))
    q = samples.q.copy()
    # the later part moves 1.5 times as far per sample: RMS speed x 1.5
    q[cut:] = q[cut - 1] + 1.5 * (q[cut:] - q[cut - 1])
    from dataclasses import replace

    fast = replace(samples, q=q)
    for body in batches(fast, 1000):
        st.ingest_samples(np.array(body["t"]), body["axes"])
    assert st.hist["t"].size == st.base_n + 30 == 20 + 30 == st.hist["value"].shape[0]
    assert st.hist["t"][-1] == pytest.approx(123.0, abs=0.01) and st.hist["t"][st.base_n] > 60.0
    # the latest 30 windows (65-125 s) are all outside the range
    assert st.operating_range["outside_share"] == 1.0
    health = st.health({})["health"]
    assert {a: h["status"] for a, h in health.items()} == {"x": "not_excited",
                                                            "y": "not_excited"}
    assert st.health({})["alarms"] == []


@pytest.mark.slow
def test_reloading_after_every_batch_equals_the_uninterrupted_stream_to_the_bit(
        recording) -> None:
    _, samples = recording
    config = machine_config_from_mapping(BREAK_CONFIG)
    a, rows_a = _stream(samples, config, 1500, reload=False)
    b, rows_b = _stream(samples, config, 1500, reload=True)
    assert json.dumps(a.health({})) == json.dumps(b.health({}))
    assert [r["data"] for r in rows_a] == [r["data"] for r in rows_b]
    assert a.monitor.to_json() == b.monitor.to_json()


def test_a_state_saved_before_the_speed_spread_loads_and_goes_on(recording) -> None:
    """A stream state written before the speed profile was kept (no ``profile``, no
    ``spread`` in the history) loads: its windows' spreads are unknown (NaN), the
    baseline's range has none, so no window is set aside for it; the stream goes on."""
    import pickle

    _, samples = recording
    config = machine_config_from_mapping(BREAK_CONFIG)
    bodies = list(batches(samples, 2000))
    st = MachineState(config=config)
    for body in bodies[:25]:  # 50 s at 1 kHz: past the 40-s baseline, before the break
        st.ingest_samples(np.array(body["t"]), body["axes"])
    d = pickle.loads(st.dump_stream())  # noqa: S301 (written just above)
    del d["profile"]
    del d["hist"]["spread"]
    old = MachineState.load(config, st.mode, pickle.dumps(d), st.dump_monitor(),
                            st.t_last, st.n_samples)
    assert np.isnan(old.hist["spread"]).all() and old.prof_n.size == 0
    for body in bodies[25:]:
        old.ingest_samples(np.array(body["t"]), body["axes"])
        st.ingest_samples(np.array(body["t"]), body["axes"])
    assert "speed_spread_low" not in old.operating_range
    assert "speed_spread_low" in st.operating_range
    # ... also one saved while its baseline's windows were still kept for calibration
    early = MachineState(config=config)
    small = list(batches(samples, 500))
    for body in small[:81]:  # to 40.5 s: the first windows wait for the 40-s baseline
        early.ingest_samples(np.array(body["t"]), body["axes"])
    d = pickle.loads(early.dump_stream())  # noqa: S301
    assert d["pending"] and all(len(x) == 9 for x in d["pending"])
    del d["profile"]
    d["pending"] = [(*x[:7], x[8]) for x in d["pending"]]  # the layout before
    early = MachineState.load(config, early.mode, pickle.dumps(d), early.dump_monitor(),
                              early.t_last, early.n_samples)
    for body in small[81:]:
        early.ingest_samples(np.array(body["t"]), body["axes"])
    assert {a: h["status"] for a, h in early.health({})["health"].items()} == {
        "x": "healthy", "y": "break"}
    # the break recording's circle: no window is outside either range, same answer
    assert {a: h["status"] for a, h in old.health({})["health"].items()} == {
        a: h["status"] for a, h in st.health({})["health"].items()} == {
        "x": "healthy", "y": "break"}


def test_baseline_waits_for_its_duration_then_calibrates(recording) -> None:
    _, samples = recording
    config = machine_config_from_mapping(BREAK_CONFIG)
    st = MachineState(config=config)
    gen = batches(samples, 10_000)
    body = next(gen)  # 10 s: inside the 40-s baseline
    st.ingest_samples(np.array(body["t"]), body["axes"])
    h = st.health({})["health"]
    assert st.monitor is None and set(h) == {"x", "y"}
    assert h["x"]["status"] == "not_enough_baseline"
    # 2-s windows, the first from 0.05 s: 4 complete ones end by t = 8 s -> 32 s to go
    assert 30.0 <= h["x"]["baseline_needed"] <= 34.0
    for body in gen:
        st.ingest_samples(np.array(body["t"]), body["axes"])
        if st.monitor is not None:
            break
    assert st.t_last <= 50.0 and st.monitor.baseline is not None


def test_rejected_batches_change_nothing(recording) -> None:
    _, samples = recording
    config = machine_config_from_mapping(BREAK_CONFIG)
    st = MachineState(config=config)
    body = next(batches(samples, 2000))
    st.ingest_samples(np.array(body["t"]), body["axes"])
    before = st.dump_stream()
    t = np.array(body["t"]) + 2.0
    bad = json.loads(json.dumps(body["axes"]))
    cases = [
        (t - 1.0, body["axes"], ("body", "t", 0)),                    # not after t_last
        (t, {**bad, "z": bad["x"]}, ("body", "axes", "z")),          # unknown axis
        (t, {"x": bad["x"]}, ("body", "axes", "y")),                  # missing axis
        (t, {**bad, "x": {"q": bad["x"]["q"], "f": bad["x"]["f"][:-1]}},
         ("body", "axes", "x", "f")),                                 # unequal length
        (t, {**bad, "y": {"q": [*bad["y"]["q"][:7], float("nan"), *bad["y"]["q"][8:]],
                          "f": bad["y"]["f"]}}, ("body", "axes", "y", "q", 7)),
        (np.where(np.arange(t.size) == 5, t[3], t), body["axes"], ("body", "t", 5)),
        (t + np.where(np.arange(t.size) >= 9, 0.0005, 0.0), body["axes"], ("body", "t")),
    ]
    for tt, axes, loc in cases:
        with pytest.raises(BatchError) as err:
            st.ingest_samples(tt, axes)
        assert err.value.loc == loc, (err.value.loc, err.value.msg)
    assert st.dump_stream() == before and st.n_samples == 2000


@pytest.mark.slow
def test_estimates_mode_monitors_a_drive_s_estimates() -> None:
    """A drive reporting theta_hat at 10 Hz; coulomb_x steps from 5 to 6 N at 150 s."""
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 240.0, 0.1)
    coulomb = 5.0 + rng.normal(0.0, 0.05, t.size) + 1.0 * (t >= 150.0)
    viscous = 20.0 + rng.normal(0.0, 0.2, t.size)
    config = machine_config_from_mapping({"baseline": {"duration": 60.0},
                                          "monitor": {"parameters": ["coulomb", "viscous"]}})
    st = MachineState(config=config)
    for k in range(0, t.size, 300):
        sl = slice(k, k + 300)
        st.ingest_estimates(t[sl], {"coulomb_x": coulomb[sl], "viscous_x": viscous[sl]},
                            {"coulomb_x": np.full(t[sl].size, 0.05 ** 2),
                             "viscous_x": np.full(t[sl].size, 0.2 ** 2)}, None)
    h = st.health({})
    assert h["health"]["x"]["status"] == "break"
    (a,) = h["alarms"]
    assert (a["parameter"], a["kind"], a["direction"]) == ("coulomb", "break", "up")
    assert 149.0 <= a["onset"] <= 151.0
    np.testing.assert_allclose(a["magnitude"], 1.0, rtol=0.1)
    with pytest.raises(BatchError) as err:
        st.ingest_estimates(np.array([300.0]), {"coulomb_x": [5.0]}, None, None)
    assert err.value.loc == ("body", "estimates", "viscous_x")
    with pytest.raises(BatchError):
        st.ingest_samples(np.array([300.0, 300.001]), {"x": {"q": [0, 0], "f": [0, 0]}})


def test_defaults_of_a_stream_follow_the_config() -> None:
    assert baseline_duration(MachineConfig()) == MachineConfig().monitor.baseline_duration
    # 60 s / 20 estimates -> the longest of the candidates <= 3 s
    assert stream_window(MachineConfig()) == 2.0
    assert stream_window(machine_config_from_mapping({"identification": {"window": 3.0}})) == 3.0


def test_minmax_downsampling_keeps_extremes_and_the_count() -> None:
    rng = np.random.default_rng(0)
    y = rng.normal(0.0, 1.0, 10_001)
    y[4321] = 50.0
    y[777] = -50.0
    t = np.arange(y.size) * 0.1
    idx = downsample_minmax(t, y, 500)
    assert idx.size <= 500 and np.all(np.diff(idx) > 0)
    assert 4321 in idx and 777 in idx
    assert y[idx].max() == y.max() and y[idx].min() == y.min()
    np.testing.assert_array_equal(downsample_minmax(t[:10], y[:10], 500), np.arange(10))


@pytest.mark.slow
def test_model_check_of_the_baseline_withholds_alarms_where_the_model_does_not_fit(
        recording, tmp_path) -> None:
    _, samples = recording
    config = machine_config_from_mapping(BREAK_CONFIG)
    st, _ = _stream(samples, config, 5000, reload=False)
    h = st.health({})["health"]
    assert h["x"]["model_check"]["fits"] and h["y"]["model_check"]["fits"]
    assert h["y"]["model_check"]["relative_error"] < 0.25
    # the same motion with a large force the model leaves out (a cogging-like
    # 40 N sin(300 q) on x): x is model_mismatch, y still gets its break
    from plant.recording import Samples

    f = samples.f.copy()
    f[:, 0] += 40.0 * np.sin(300.0 * samples.q[:, 0])
    bad = Samples(t=samples.t, q=samples.q, f=f, axis_names=samples.axis_names)
    st, _ = _stream(bad, config, 5000, reload=False)
    doc = st.health({})
    hx = doc["health"]["x"]
    assert hx["status"] == "model_mismatch" and not hx["model_check"]["fits"]
    assert hx["model_check"]["relative_error"] > 0.25 and "advice" in hx["model_check"]
    assert hx["open_alarms"] == [] and all(a["axis"] != "x" for a in doc["alarms"])
    assert doc["health"]["y"]["status"] == "break"


def test_values_out_of_range_are_refused_with_their_index() -> None:
    st = MachineState(config=MachineConfig())
    with pytest.raises(BatchError) as err:
        st.ingest_estimates(np.array([-1.7976931348623157e308, 1.7976931348623155e308]),
                            {"coulomb_x": [1.0, 1.0]}, None, None)
    assert err.value.loc == ("body", "t", 0) and "1e+12" in err.value.msg
    with pytest.raises(BatchError) as err:
        st.ingest_samples(np.array([0.0, 0.001]), {"x": {"q": [0.0, 1e300], "f": [0.0, 0.0]}})
    assert err.value.loc == ("body", "axes", "x", "q", 1)


def test_variances_after_the_baseline_are_floored_by_their_information_as_analyze() -> None:
    """api.analysis.information_floor on the stream's windows: v >= v_ref / excitation,
    v_ref the baseline's least variance x excitation (here 0.9 x 1.0)."""
    st = MachineState(config=MachineConfig())
    base_var = np.array([[1.0], [1.1], [0.9]])
    base_exc = np.ones((3, 1))
    st.base_info = (base_var, base_exc, np.zeros((3, 1), dtype=bool))
    later_var = np.array([[1.0], [1.0], [0.5]])
    later_exc = np.array([[1.0], [0.1], [0.0]])  # full, weak, none (not excited)
    got = st._floor(later_var, later_exc, np.zeros((3, 1), dtype=bool))
    np.testing.assert_allclose(got[:, 0], [1.0, 9.0, 0.5])
    # on the calibration's rows (baseline first) the baseline's own are unchanged
    both = st._floor(np.vstack((base_var, later_var)), np.vstack((base_exc, later_exc)),
                     np.zeros((6, 1), dtype=bool), from_start=True)
    np.testing.assert_allclose(both[:, 0], [1.0, 1.1, 0.9, 1.0, 9.0, 0.5])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_a_break_at_speeds_the_baseline_never_saw_is_dated_alike_by_stream_and_analyze(
        tmp_path, seed: int) -> None:
    """A 60-s mix (PD + feed-forward; circle, moves, multi-sine every 40 s) whose y
    viscous friction rises by 68 % at 37.3 s, inside the multi-sine segment: with a
    12-s baseline (the circle and moves only) 64 % of the later windows lie outside the
    operating range and are not compared. Their estimates now date the break (36.75 s
    measured; the stretch's middle, 33.0 s, before) in the stream as in analyze.

    Seed 1 is the one where the service raised (and later cleared) a wear of x Coulomb
    that analyze did not: a point-to-point window's Coulomb estimate at excitation
    0.055, below the baseline's least (0.076), 2.5 N low. The excitation is now
    relative to the baseline's motion in both, and such an estimate is not compared:
    no alarm on x in either."""
    from api.testset import RecordingCase, RecordingFault, generate_recording
    from plant.recording import write_recording

    case = RecordingCase(controller="pd_ff", trajectory="mixed", duration=60.0, seed=seed,
                         fault=RecordingFault(kind="break", axis="y", parameter="viscous",
                                              onset=37.3, size=0.68))
    samples, _ = generate_recording(case)
    path = tmp_path / "mix.parquet"
    write_recording(samples, path)
    config = machine_config_from_mapping({
        "identification": {"window": 0.5}, "baseline": {"duration": 12.0},
        "model": {"spatial_frequency": 2.0 * np.pi / 0.12}})
    report = analyze([path], machine_config=config, workers=1)
    st = MachineState(config=config)
    for body in batches(samples, 1000):
        st.ingest_samples(np.array(body["t"]), body["axes"])
    assert report.baseline["operating_range"]["outside_share"] > 0.5  # measured 0.64
    # the speed spread's range is analyze's (measured high 0.464), and so is the share of
    # the windows after the baseline outside it (the moves': 0.20 of the stream's 95,
    # 0.21 of analyze's 96, which hold the stream's still open last window too)
    want_range = report.baseline["operating_range"]
    for k in ("speed_spread_low", "speed_spread_high"):
        assert st.operating_range[k] == pytest.approx(want_range[k], rel=1e-6, abs=1e-12), k
    got_share = st.operating_range["spread_outside_share"]
    assert 0.1 < got_share < 0.4
    assert abs(got_share - want_range["spread_outside_share"]) <= 0.02
    got, want = st.health({})["all_alarms"], report.alarms
    assert [(a["axis"], a["parameter"], a["kind"]) for a in want] == [("y", "viscous",
                                                                       "break")]
    assert [(a["axis"], a["parameter"], a["kind"]) for a in got] == [("y", "viscous",
                                                                      "break")]
    assert got[0]["onset"] == want[0]["onset"]
    assert got[0]["onset_interval"] == want[0]["onset_interval"]
    assert abs(want[0]["onset"] - 37.3) <= 1.0
    lo, hi = want[0]["onset_interval"]
    assert lo <= 37.3 <= hi and hi - lo <= 2.0
