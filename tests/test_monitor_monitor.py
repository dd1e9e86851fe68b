"""The monitor end to end on simulated estimate series: detection, classification,
determination, gating, bad input, lifecycle."""

from __future__ import annotations

import numpy as np
import pytest

from monitor import (
    AlarmStatus,
    FaultKind,
    HealthStatus,
    Monitor,
    MonitorSettings,
    replay_monitor,
)

DT = 0.01  # 100 Hz estimates
T_FAULT = 30.0


def _truth(nominal: np.ndarray, t: np.ndarray, columns: list[int], kind: str,
           size: float) -> np.ndarray:
    truth = np.tile(nominal, (t.size, 1))
    for c in columns:
        if kind == "step":
            truth[t >= T_FAULT, c] *= 1.0 + size
        else:  # size is the relative rate [1/s]
            truth[:, c] *= 1.0 + size * np.maximum(t - T_FAULT, 0.0)
    return truth


def test_no_alarm_on_a_long_healthy_run(xy_labels, xy_nominal, xy_baseline, make_estimates):
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 1800.0, DT)  # 30 min at 100 Hz
    res = replay_monitor(t, make_estimates(rng, t, np.tile(xy_nominal, (t.size, 1))),
                         xy_labels, baseline=xy_baseline)
    assert res.alarms == ()
    assert res.health.status == {"x": "healthy", "y": "healthy"}


CASES = [  # (column, axis, parameter): 1 coulomb_x, 9 viscous_y, 4-5 periodic_x
    ([1], "x", "coulomb"),
    ([9], "y", "viscous"),
    ([4, 5], "x", "periodic"),
]


@pytest.mark.parametrize(("columns", "axis", "parameter"), CASES)
@pytest.mark.parametrize(("size", "max_delay"), [(0.2, 2.5), (0.4, 1.0)])
def test_step_is_detected_fast_and_classified_break(xy_labels, xy_nominal, xy_baseline,
                                                    make_estimates, columns, axis, parameter,
                                                    size, max_delay):
    t = np.arange(0.0, 60.0, DT)
    for seed in range(3):
        rng = np.random.default_rng(seed)
        x = make_estimates(rng, t, _truth(xy_nominal, t, columns, "step", size))
        res = replay_monitor(t, x, xy_labels, baseline=xy_baseline)
        assert len(res.alarms) == 1
        alarm = res.alarms[0]
        assert (alarm.axis, alarm.parameter, alarm.direction) == (axis, parameter, "up")
        assert alarm.kind is FaultKind.BREAK
        # measured delays up to 1.74 s (20 %) and 0.74 s (40 %), onsets within 0.3 s
        assert T_FAULT <= alarm.detected_at <= T_FAULT + max_delay
        assert abs(alarm.onset - T_FAULT) <= 0.5
        assert alarm.onset_interval[0] <= alarm.onset <= alarm.onset_interval[1]
        np.testing.assert_allclose(alarm.relative_change, size, atol=0.25 * size)
        assert alarm.remaining_life is None and alarm.slope is None
        assert res.health.axis(axis).status is HealthStatus.BREAK


@pytest.mark.parametrize(("columns", "axis", "parameter"), CASES)
@pytest.mark.parametrize(("rate", "max_delay"), [(0.01, 15.0), (0.03, 7.5)])
def test_ramp_is_detected_and_classified_wear(xy_labels, xy_nominal, xy_baseline,
                                              make_estimates, columns, axis, parameter, rate,
                                              max_delay):
    t = np.arange(0.0, 60.0, DT)
    for seed in range(3):
        rng = np.random.default_rng(seed)
        x = make_estimates(rng, t, _truth(xy_nominal, t, columns, "ramp", rate))
        res = replay_monitor(t, x, xy_labels, baseline=xy_baseline)
        assert len(res.alarms) == 1
        alarm = res.alarms[0]
        assert (alarm.axis, alarm.parameter) == (axis, parameter)
        assert alarm.kind is FaultKind.WEAR
        # measured delays up to 10.95 s (1 %/s) and 5.45 s (3 %/s), onsets within 3 s
        assert T_FAULT < alarm.detected_at <= T_FAULT + max_delay
        assert abs(alarm.onset - T_FAULT) <= 4.0
        true_slope = rate * float(np.hypot(*xy_nominal[columns])) if len(columns) == 2 \
            else rate * float(xy_nominal[columns[0]])
        lo, hi = alarm.slope_interval
        assert 0.5 * true_slope < alarm.slope < 1.5 * true_slope and lo < hi
        life = alarm.remaining_life
        assert life is not None and 0.0 <= life.low <= life.value <= life.high
        assert res.health.axis(axis).status is HealthStatus.WEAR


def test_an_old_wear_alarm_keeps_its_remaining_life_current(xy_labels, xy_nominal,
                                                            xy_baseline, make_estimates):
    t = np.arange(0.0, 130.0, DT)  # the onset leaves the 60 s window after 90 s
    x = make_estimates(np.random.default_rng(0), t, _truth(xy_nominal, t, [1], "ramp", 0.004))
    alarm = replay_monitor(t, x, xy_labels, baseline=xy_baseline).alarms[0]
    assert alarm.kind is FaultKind.WEAR and alarm.last_detection > 125.0
    np.testing.assert_allclose(alarm.slope, 0.02, rtol=0.1)  # 0.4 %/s of 5 N
    # limit 7.5 N (50 % up) is reached at 155 s; measured RUL 26.3 s against 25.1 s
    true_life = 155.0 - alarm.last_detection
    life = alarm.remaining_life
    assert 0.8 * true_life <= life.value <= 1.3 * true_life and life.low < life.value < life.high


def test_determination_names_part_and_causes(xy_labels, xy_nominal, xy_baseline,
                                             make_estimates):
    t = np.arange(0.0, 50.0, DT)
    x = make_estimates(np.random.default_rng(1), t, _truth(xy_nominal, t, [9], "step", 0.3))
    alarm = replay_monitor(t, x, xy_labels, baseline=xy_baseline).alarms[0]
    assert (alarm.axis, alarm.parameter) == ("y", "viscous")
    assert alarm.part == "lubricant" and "cold lubricant (low temperature)" in alarm.causes
    assert not alarm.asymmetric
    d = alarm.to_dict()
    assert d["settings"]["drift"] > 0 and d["settings"]["excitation_threshold"] == 0.05
    assert 0.0 < d["excitation"] <= 1.0 and d["baseline"] == pytest.approx(15.0, rel=0.01)


def test_a_decrease_is_an_alarm_down(xy_labels, xy_nominal, xy_baseline, make_estimates):
    t = np.arange(0.0, 50.0, DT)
    x = make_estimates(np.random.default_rng(2), t, _truth(xy_nominal, t, [1], "step", -0.3))
    alarm = replay_monitor(t, x, xy_labels, baseline=xy_baseline).alarms[0]
    assert alarm.direction == "down" and alarm.magnitude < 0
    assert "preload" in alarm.part


def test_unexcited_samples_are_not_used(xy_labels, xy_nominal, xy_baseline, make_estimates):
    t = np.arange(0.0, 40.0, DT)
    x = make_estimates(np.random.default_rng(3), t, np.tile(xy_nominal, (t.size, 1)))
    exc = np.ones_like(x)
    gated = (t >= 20.0) & (t < 30.0)
    exc[gated, 1] = 0.01       # coulomb_x not excited ...
    x[gated, 1] += 3.0         # ... and its estimate wanders off meanwhile
    mon = Monitor(xy_labels, baseline=xy_baseline)
    kinds, seen = [], []
    for i in range(t.size):
        report = mon.update(t[i], x[i], excitation=exc[i])
        if report.evaluated and 20.05 < report.t < 29.95:
            kinds.append(report.diagnoses[0].kind)
            ax = mon.health().axis("x")
            assert ax.not_excited == {"coulomb": pytest.approx(20.045)}  # mean time of the bin
            assert ax.t_trusted == pytest.approx(19.945)   # the last excited 0.1 s bin
            seen.append((report.t - ax.t_trusted, ax.status, ax.stale))
    assert set(kinds) == {FaultKind.INSUFFICIENT_EXCITATION}
    after = mon.health().axis("x").parameters[0].stale_after   # coulomb's
    assert 0.1 < after < 9.0   # derived from the calibration, shorter than the stretch
    assert mon.health().axis("x").stale_after >= after        # the axis': the largest
    for age, status, stale in seen:  # the trusted status kept up to stale_after, no longer
        assert (status, stale) == ((HealthStatus.HEALTHY, False) if age <= after
                                   else (HealthStatus.NOT_EXCITED, True))
    assert {s for _, s, _ in seen} == {HealthStatus.HEALTHY, HealthStatus.NOT_EXCITED}
    mon.flush()
    assert mon.alarms == ()
    assert mon.health().status == {"x": "healthy", "y": "healthy"}
    assert mon.health().axis("x").not_excited == {} and not mon.health().axis("x").stale
    assert mon.diagnoses()[0].kind is FaultKind.NONE


def test_non_finite_estimates_are_skipped_counted_and_warned(xy_labels, xy_nominal,
                                                             xy_baseline, make_estimates):
    t = np.arange(0.0, 10.0, DT)
    x = make_estimates(np.random.default_rng(4), t, np.tile(xy_nominal, (t.size, 1)))
    x[[100, 101, 500], 3] = np.nan   # viscous_x
    x[700, 10] = np.inf              # periodic_sin_y
    mon = Monitor(xy_labels, baseline=xy_baseline)
    with pytest.warns(RuntimeWarning, match="non-finite"):
        for i in range(t.size):
            mon.update(t[i], x[i])
    counts = mon.nonfinite_counts
    assert counts["viscous_x"] == 3 and counts["periodic_y"] == 1 and counts["coulomb_x"] == 0
    with pytest.warns(RuntimeWarning, match="viscous_x: 3"):
        res = replay_monitor(t, x, xy_labels, baseline=xy_baseline)
    mon.flush()
    assert res.alarms == mon.alarms == ()


def test_backwards_time_is_refused_naming_the_sample(xy_labels, xy_nominal, xy_baseline):
    mon = Monitor(xy_labels, baseline=xy_baseline)
    for t in (0.0, 0.5, 1.0):
        mon.update(t, xy_nominal)
    with pytest.raises(ValueError, match=r"sample 3 has t=0\.9 \[s\] < previous t=1\.0 \[s\]"):
        mon.update(0.9, xy_nominal)
    t = np.array([0.0, 0.5, 1.0, 0.9])
    with pytest.raises(ValueError, match=r"sample 3 has t=0\.9 \[s\] < previous t=1\.0 \[s\]"):
        replay_monitor(t, np.tile(xy_nominal, (4, 1)), xy_labels, baseline=xy_baseline)


@pytest.mark.slow
def test_lifecycle_update_acknowledge_clear_and_recur(xy_labels, xy_nominal, xy_baseline,
                                                      make_estimates):
    t = np.arange(0.0, 150.0, DT)
    truth = np.tile(xy_nominal, (t.size, 1))
    fault = ((t >= 20.0) & (t < 60.0)) | (t >= 110.0)
    truth[fault, 1] *= 1.3           # coulomb_x breaks, is repaired, breaks again
    x = make_estimates(np.random.default_rng(6), t, truth)
    mon = Monitor(xy_labels, baseline=xy_baseline)
    acknowledged = None
    for i in range(t.size):
        mon.update(t[i], x[i])
        if acknowledged is None and mon.active_alarms and t[i] > 30.0:
            acknowledged = mon.acknowledge(mon.active_alarms[0].id, t=t[i])
    mon.flush()
    first, second = mon.alarms
    assert first.id != second.id and first.key == second.key == ("x", "coulomb", "up")
    # repeated detections updated the first alarm; it cleared after the repair
    assert first.n_detections > 5 and first.status is AlarmStatus.CLEARED
    assert first.acknowledged_at == acknowledged.acknowledged_at
    assert 60.0 < first.cleared_at < 70.0  # measured 63.5 s
    assert second.status is AlarmStatus.OPEN and abs(second.onset - 110.0) <= 0.5
    with pytest.raises(ValueError, match="cleared"):
        mon.acknowledge(first.id)
    with pytest.raises(ValueError, match="alarm_id"):
        mon.acknowledge("nope")


def test_automatic_baseline_from_the_first_stretch(make_estimates):
    labels = ["coulomb_x", "viscous_x"]
    t = np.arange(0.0, 200.0, DT)
    truth = np.tile([5.0, 15.0], (t.size, 1))
    truth[t >= 150.0, 0] *= 1.3
    x = make_estimates(np.random.default_rng(8), t, truth, tau_noise=0.3, tau_response=0.3)
    settings = MonitorSettings(parameters=("coulomb", "viscous"), baseline_duration=100.0)
    mon = Monitor(labels, settings=settings)
    for i in range(t.size):
        report = mon.update(t[i], x[i])
        if report.evaluated and report.t < 99.0:
            assert not report.diagnoses[0].ready and mon.baseline is None
    mon.flush()
    assert mon.baseline is not None and mon.baseline.channel("coulomb_x").n_samples == 1001
    assert [(a.parameter, str(a.kind)) for a in mon.alarms] == [("coulomb", "break")]


def test_monitor_refuses_bad_construction(xy_labels, xy_baseline):
    with pytest.raises(ValueError, match="no monitored parameter"):
        Monitor(["link_coupling"])
    with pytest.raises(ValueError, match="baseline has channels"):
        Monitor(["coulomb_x"], baseline=xy_baseline)
    with pytest.raises(ValueError, match="theta_hat must have shape"):
        Monitor(xy_labels, baseline=xy_baseline).update(0.0, np.ones(3))
    with pytest.raises(ValueError, match="sample_period"):  # fitted to 0.1 s bins
        Monitor(xy_labels, baseline=xy_baseline, settings=MonitorSettings(sample_period=1.0))
    with pytest.raises(ValueError, match="sample_period"):
        replay_monitor(np.zeros(1), np.ones((1, 12)), xy_labels, baseline=xy_baseline,
                       settings=MonitorSettings(sample_period=1.0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"parameters": ("coulomb", "backlash")}, "parameters"),
        ({"sample_period": 0.0}, "sample_period"),
        ({"excitation_threshold": 1.0}, "excitation_threshold"),
        ({"min_change": -0.1}, "min_change"),
        ({"min_change_abs": {"coulomb": 0.0}}, "min_change_abs"),
        ({"false_alarm_hours": 0.0}, "false_alarm_hours"),
        ({"baseline_duration": -1.0}, "baseline_duration"),
        ({"baseline_confidence": 1.0}, "baseline_confidence"),
        ({"max_order": 21}, "max_order"),
        ({"confidence": 0.0}, "confidence"),
        ({"window_samples": 5}, "window_samples"),
        ({"relative_limit": 0.0}, "relative_limit"),
        ({"max_gap_factor": 0.5}, "max_gap_factor"),
        ({"limits": {"coulomb": float("nan")}}, "limits"),
    ],
)
def test_invalid_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MonitorSettings(**kwargs)
