"""One alarm per event: repeat detections update, changes below min_change are no alarm,
the parameters of one axis that move together are one alarm with side effects; health
says not_enough_baseline (with the seconds needed) and not_excited (since when)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from scipy.signal import lfilter

from monitor import Monitor, MonitorSettings, fit_baseline, replay_monitor

TREND = ("trend_level", "trend_slope", "trend_slope_std")


def _strip(alarm) -> dict:
    """An alarm dict without the Kalman-trend fields (the batch trend is a separate
    implementation of the filter, equal to rounding: tests/test_monitor_replay.py)."""
    return {k: v for k, v in alarm.to_dict().items() if k not in TREND}


def _stream(labels, t, x, *, settings, baseline=None, excitation=None) -> Monitor:
    mon = Monitor(labels, settings=settings, baseline=baseline)
    for i in range(t.size):
        mon.update(t[i], x[i], excitation=None if excitation is None else excitation[i])
    mon.flush()
    return mon


def _reaches(alarm) -> bool:
    d = 1.0 if alarm.direction == "up" else -1.0
    lo, hi = alarm.magnitude_interval
    return d * alarm.magnitude + 0.5 * (hi - lo) >= alarm.settings["min_change"]


# -- the y case: a Coulomb break, then wiggles and a last outlier ---------------
Y_SETTINGS = MonitorSettings(parameters=("coulomb",), sample_period=None)


@pytest.fixture(scope="module")
def y_baseline():
    """Healthy coulomb_y estimates every 0.5 s for 300 s: AR(1) 0.8, innovations 0.03 N."""
    rng = np.random.default_rng(0)
    t = np.arange(0.25, 300.0, 0.5)
    x = 5.0 + lfilter([1.0], [1.0, -0.8], rng.normal(0.0, 0.03, t.size))
    return fit_baseline(t, x[:, None], ["coulomb_y"], settings=Y_SETTINGS)


def _y_case(seed: int, last: float) -> tuple[np.ndarray, np.ndarray]:
    """+3 N at 23 s with a decaying oscillation after it (an estimator's transient:
    bursts of innovations in both directions) and a last outlier of `last` N."""
    rng = np.random.default_rng(seed + 10)
    t = np.arange(0.25, 60.0, 0.5)
    x = 5.0 + lfilter([1.0], [1.0, -0.8], rng.normal(0.0, 0.03, t.size))
    after = t >= 23.0
    tt = t[after] - 23.0
    x[after] += 3.0 + 2.0 * np.exp(-tt) * np.cos(np.pi * tt)
    x[-1] += last
    return t, x[:, None]


@pytest.mark.parametrize("last", [-1.0, 1.0])
def test_a_break_with_wiggles_and_a_last_outlier_is_one_alarm(y_baseline, last):
    # before this rule the sequence gave 3-4 alarms on coulomb_y: the break (cleared by
    # the transient's burst), a "down break" of +7 N, an "up break" of 0.1-0.2 N (below
    # the 0.5 N min_change) and, for last = -1, a "down wear" at the last sample
    for seed in range(6):
        t, x = _y_case(seed, last)
        res = replay_monitor(t, x, ["coulomb_y"], settings=Y_SETTINGS, baseline=y_baseline)
        assert len(res.alarms) == 1, [(a.direction, a.magnitude) for a in res.alarms]
        a = res.alarms[0]
        assert (a.direction, str(a.kind), str(a.status)) == ("up", "break", "open")
        assert abs(a.onset - 23.0) <= 0.5 and a.n_detections > 10
        assert 2.5 < a.magnitude < 7.0 and _reaches(a)
        assert res.health.status == {"y": "break"}
        mon = _stream(["coulomb_y"], t, x, settings=Y_SETTINGS, baseline=y_baseline)
        assert [_strip(b) for b in mon.alarms] == [_strip(b) for b in res.alarms]


def test_every_alarm_reaches_min_change_with_its_interval(y_baseline):
    # steps of 0.2-0.7 N around the 0.5 N min_change: whatever is raised reaches it
    n_alarms = 0
    for size in (0.2, 0.3, 0.5, 0.7):
        for seed in range(3):
            rng = np.random.default_rng(seed)
            t = np.arange(0.25, 120.0, 0.5)
            x = 5.0 + lfilter([1.0], [1.0, -0.8], rng.normal(0.0, 0.03, t.size))
            x = (x + size * (t >= 30.0))[:, None]
            res = replay_monitor(t, x, ["coulomb_y"], settings=Y_SETTINGS,
                                 baseline=y_baseline)
            assert all(_reaches(a) for a in res.alarms)
            assert len(res.alarms) <= 1
            n_alarms += len(res.alarms)
    assert n_alarms >= 6   # the 0.5 and 0.7 N steps at least (0.2 N: none, measured)


# -- a Coulomb step with the estimator's transient on viscous and periodic -------------
@pytest.mark.slow
def test_one_event_of_one_axis_is_one_alarm_with_side_effects(xy_labels, xy_nominal,
                                                              xy_baseline, make_estimates):
    t = np.arange(0.0, 60.0, 0.01)
    for seed in range(3):
        truth = np.tile(xy_nominal, (t.size, 1))
        truth[t >= 30.0, 1] *= 1.3                    # coulomb_x +30 % (1.5 N)
        x = make_estimates(np.random.default_rng(seed), t, truth)
        after = t >= 30.0
        # the adaptation's transient: viscous_x and periodic_sin_x dip and recover
        x[after, 3] -= 4.0 * np.exp(-(t[after] - 30.0) / 3.0)
        x[after, 4] -= 0.4 * np.exp(-(t[after] - 30.0) / 3.0)
        res = replay_monitor(t, x, xy_labels, baseline=xy_baseline)
        assert len(res.alarms) == 1
        a = res.alarms[0]
        assert (a.id, a.axis, a.parameter, str(a.kind)) == ("x-1", "x", "coulomb", "break")
        effects = {(e["parameter"], e["direction"]) for e in a.side_effects}
        assert ("viscous", "down") in effects and all(e[0] != "coulomb" for e in effects)
        for e in a.side_effects:
            assert abs(e["detected_at"] - 30.0) < 5.0 and e["kind"] in ("break", "wear")
        assert a.detected_at <= min(e["detected_at"] for e in a.side_effects)
        # the grouping window is the channels' correlation time (about 1 s here)
        assert 0.5 < a.settings["correlation_time"] < 2.0
        d = json.loads(json.dumps(a.to_dict(), allow_nan=False))
        assert [e["parameter"] for e in d["side_effects"]] == [e["parameter"]
                                                               for e in a.side_effects]
        assert res.health.status == {"x": "break", "y": "healthy"}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mon = _stream(xy_labels, t, x, settings=MonitorSettings(), baseline=xy_baseline)
        assert [_strip(b) for b in mon.alarms] == [_strip(b) for b in res.alarms]


@pytest.mark.slow
def test_an_alarm_is_acknowledged_by_its_stable_id(xy_labels, xy_nominal, xy_baseline,
                                                   make_estimates):
    t = np.arange(0.0, 45.0, 0.01)
    truth = np.tile(xy_nominal, (t.size, 1))
    truth[t >= 30.0, 9] *= 1.3                        # viscous_y +30 %
    x = make_estimates(np.random.default_rng(7), t, truth)
    mon = Monitor(xy_labels, baseline=xy_baseline)
    for i in range(t.size):
        mon.update(t[i], x[i])
        if mon.alarms and mon.alarms[0].status == "open":
            ack = mon.acknowledge(mon.alarms[0].id, t[i])
    assert [a.id for a in mon.alarms] == ["y-1"] and ack.status == "acknowledged"
    assert mon.alarms[0].status == "acknowledged" and mon.alarms[0].n_detections > 1


# -- health: not enough baseline, not excited --------------------------------------------
def test_not_enough_baseline_says_how_many_seconds(make_estimates):
    # one estimate per second (a 1 s identification window): a 12 s baseline holds 12
    # estimates, a reference needs 20: 8 more seconds of excited baseline
    settings = MonitorSettings(parameters=("coulomb",), sample_period=None,
                               baseline_duration=11.0)
    t = np.arange(0.5, 40.0, 1.0)
    x = make_estimates(np.random.default_rng(1), t, np.full(t.size, 5.0), tau_noise=0.1,
                       tau_response=0.1)[:, None]
    mon = Monitor(["coulomb_x"], settings=settings)
    for i in range(5):
        mon.update(t[i], x[i])
    h = mon.health().axis("x")   # 4 s of 11 s collected, 5 of 20 samples: 15 s more
    assert str(h.status) == "not_enough_baseline" and h.baseline_needed == pytest.approx(15.0)
    assert "being collected" in h.reason and h.t_trusted is None and not h.stale
    for i in range(5, t.size):
        mon.update(t[i], x[i])
    mon.flush()
    d = mon.health().to_dict()["health"]["x"]
    assert d["status"] == "not_enough_baseline" and d["baseline_needed"] == pytest.approx(8.0)
    assert "at least 20 baseline samples, got 12" in d["reason"]
    res = replay_monitor(t, x, ["coulomb_x"], settings=settings)
    assert res.health.to_dict() == mon.health().to_dict()
    res = replay_monitor(t[:5], x[:5], ["coulomb_x"], settings=settings)
    assert res.health.axis("x").baseline_needed == pytest.approx(15.0)


def test_an_unexcited_end_of_file_keeps_the_trusted_status(xy_labels, xy_nominal,
                                                           xy_baseline, make_estimates):
    t = np.arange(0.0, 30.0, 0.01)
    x = make_estimates(np.random.default_rng(4), t, np.tile(xy_nominal, (t.size, 1)))
    exc = np.ones_like(x)
    exc[t >= 29.0, :] = 0.01          # the machine stops for the last second
    res = replay_monitor(t, x, xy_labels, excitation=exc, baseline=xy_baseline)
    h = res.health.to_dict()["health"]["x"]
    assert h["status"] == "healthy" and not h["stale"]
    assert set(h["not_excited"]) == {"coulomb", "viscous", "periodic"}
    assert h["not_excited"]["coulomb"] == pytest.approx(29.045)
    assert res.health.t - h["t_trusted"] == pytest.approx(1.0, abs=0.02)
    assert h["stale_after"] > 1.0
    exc[t >= 20.0, 3] = 0.01          # viscous unexcited for 10 s: longer than stale_after
    res = replay_monitor(t, x, xy_labels, excitation=exc, baseline=xy_baseline)
    h = res.health.to_dict()["health"]["x"]
    assert h["status"] == "not_excited" and h["stale"]
    assert h["parameters"]["viscous"]["status"] == "not_excited"
    assert h["parameters"]["coulomb"]["status"] == "healthy"
    assert "viscous since t = 20" in h["reason"]
    mon = _stream(xy_labels, t, x, settings=MonitorSettings(), baseline=xy_baseline,
                  excitation=exc)
    a, b = mon.health().to_dict()["health"], res.health.to_dict()["health"]
    for axis in ("x", "y"):
        assert {k: v for k, v in a[axis].items() if k != "parameters"} == \
            {k: v for k, v in b[axis].items() if k != "parameters"}


def test_a_version_1_state_still_loads(xy_labels, xy_nominal, xy_baseline, make_estimates):
    t = np.arange(0.0, 40.0, 0.01)
    truth = np.tile(xy_nominal, (t.size, 1))
    truth[t >= 30.0, 1] *= 1.3
    x = make_estimates(np.random.default_rng(2), t, truth)
    mon = Monitor(xy_labels, baseline=xy_baseline)
    for i in range(t.size):
        mon.update(t[i], x[i])
    d = mon.to_dict()
    book = d["book"]
    old = {**d, "version": 1,
           "book": {"alarms": book["records"], "active": book["active"], "info": book["info"],
                    "counter": book["n_records"]},
           "runs": [{k: v for k, v in r.items() if k != "gated_since"} for r in d["runs"]]}
    resumed = Monitor.from_dict(json.loads(json.dumps(old)))
    assert len(resumed.alarms) == len(book["records"]) >= 1
    assert resumed.alarms[0].parameter == "coulomb" and resumed.alarms[0].side_effects == ()
    resumed.update(40.0, x[-1])
    assert resumed.to_dict()["version"] == 2


@pytest.mark.slow
def test_resume_in_the_middle_of_an_event_is_exact(xy_labels, xy_nominal, xy_baseline,
                                                   make_estimates):
    t = np.arange(0.0, 45.0, 0.01)
    truth = np.tile(xy_nominal, (t.size, 1))
    truth[t >= 30.0, 1] *= 1.3
    x = make_estimates(np.random.default_rng(0), t, truth)
    after = t >= 30.0
    x[after, 3] -= 4.0 * np.exp(-(t[after] - 30.0) / 3.0)
    straight = Monitor(xy_labels, baseline=xy_baseline)
    resumed = Monitor(xy_labels, baseline=xy_baseline)
    for i in range(t.size):
        if i in (3055, 3190):            # between the detections of one event
            resumed = Monitor.from_json(resumed.to_json())
            assert resumed.alarms == straight.alarms
        straight.update(t[i], x[i])
        resumed.update(t[i], x[i])
    assert len(straight.alarms) == 1 and straight.alarms[0].side_effects
    assert resumed.alarms == straight.alarms and resumed.to_json() == straight.to_json()
    assert resumed.health() == straight.health()


def test_a_ramp_is_alarmed_once_its_change_reaches_min_change(xy_labels, xy_nominal,
                                                              xy_baseline, make_estimates):
    # coulomb_x rises 0.02 N/s from 30 s; min_change 0.5 N is reached at 55 s. Earlier
    # detections stay pending and are offered again on every sample: the alarm comes when
    # the change with its interval reaches 0.5 N (measured: at a true rise of 0.38-0.58 N)
    t = np.arange(0.0, 90.0, 0.01)
    for seed in range(5):
        truth = np.tile(xy_nominal, (t.size, 1))
        truth[:, 1] *= 1.0 + 0.004 * np.maximum(t - 30.0, 0.0)
        res = replay_monitor(t, make_estimates(np.random.default_rng(seed), t, truth),
                             xy_labels, baseline=xy_baseline)
        assert [(a.parameter, str(a.kind)) for a in res.alarms] == [("coulomb", "wear")]
        rise = 0.02 * (res.alarms[0].detected_at - 30.0)
        assert 0.3 <= rise <= 0.7 and _reaches(res.alarms[0])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_kind_is_named_only_once_step_and_ramp_are_told_apart(seed):
    """A ramp of 0.05 N/s from 100 s (noise 0.2 N): at its first detection step and
    ramp may fit its few samples equally well, and then the alarm and the axis say
    "change" (break or wear, not yet told apart), never a guessed "break"; repeat
    detections update the same alarm to "wear" once the ramp is clear."""
    s = MonitorSettings(parameters=("coulomb",), sample_period=None, baseline_duration=60.0)
    rng = np.random.default_rng(seed)
    t = np.arange(0.25, 160.0, 0.5)
    x = (5.0 + rng.normal(0.0, 0.2, t.size) + 0.05 * np.maximum(t - 100.0, 0.0))[:, None]
    seen = []
    for end in (110.0, 120.0, 160.0):
        res = replay_monitor(t[t < end], x[t < end], ["coulomb_x"], settings=s)
        assert len(res.alarms) <= 1
        for a in res.alarms:
            assert str(a.kind) in ("change", "wear")
            assert (str(a.kind) == "change") == (not a.distinguishable)
            assert res.health.status["x"] == str(a.kind)
            seen.append(str(a.kind))
    final = res.alarms[0]
    assert final.id == "x-1" and str(final.kind) == "wear"
    assert abs(final.onset - 100.0) <= 2.5
    # measured: seeds 0 and 2 say "change" at 110 s, seeds 2 and 3 at 120 s
    assert seen.count("change") == {0: 1, 1: 0, 2: 2, 3: 1}[seed]


@pytest.mark.parametrize("seed", range(4))
def test_one_estimate_off_its_neighbours_at_the_end_of_a_history_is_no_alarm(seed):
    """At the end of a replayed history a change must reach two estimates after its
    onset (monitor._book._seen_twice): the last estimate 1 N (20 std) below the others
    opened a "wear" from the one before it (a ramp fitted to the last estimate alone);
    now nothing opens, health stays healthy and its ``unconfirmed`` says what the last
    estimate shows. The same drop on the last two
    estimates is a break between them and the one before, as before. A stream, which
    cannot know that no estimate follows, still opens the alarm at once."""
    settings = MonitorSettings(parameters=("coulomb",), sample_period=None,
                               baseline_duration=30.0, motion_correction=False)
    rng = np.random.default_rng(seed)
    t = np.arange(0.25, 90.0, 0.5)
    x = 5.0 + rng.normal(0.0, 0.05, t.size)
    var = np.full((t.size, 1), 0.05 ** 2)
    for n_off, expected in ((1, []), (2, [("break", 89.0)])):
        y = x.copy()
        y[-n_off:] -= 1.0
        res = replay_monitor(t, y[:, None], ["coulomb_x"], variance=var, settings=settings)
        assert [(str(a.kind), a.onset) for a in res.alarms] == expected
        coulomb = res.health.to_dict()["health"]["x"]["parameters"]["coulomb"]
        if not expected:
            assert res.health.to_dict()["health"]["x"]["status"] == "healthy"
            # health says what the last estimate shows, and that nothing confirms it
            assert coulomb["unconfirmed"]["t"] == pytest.approx(t[-1])
            assert coulomb["unconfirmed"]["change"] == pytest.approx(-1.0, abs=0.2)
            streamed = _stream(["coulomb_x"], t, y[:, None], settings=settings)
            assert [str(a.kind) for a in streamed.health().alarms] == ["wear"]
        else:
            assert "unconfirmed" not in coulomb
