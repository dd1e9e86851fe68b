"""Like-with-like comparison (monitor.motion): a bias that follows the window's motion."""

from __future__ import annotations

import numpy as np
import pytest

from monitor import Baseline, Monitor, MonitorSettings, replay_monitor
from monitor.motion import MIN_SPREAD, MotionCorrection, fit_motion_correction

LABELS = ["coulomb_x", "viscous_x"]
#: Three motions cycling every 40 s (a mix): excitation of coulomb and viscous, and the
#: healthy Coulomb estimate's bias in that motion [N].
SEGMENTS = ((0.7, 0.9, 0.3), (0.4, 0.3, -0.3), (0.6, 0.5, 0.0))


def _mix(seed: int, *, duration: float = 150.0, t_break: float | None = None):
    """One estimate per 0.5-s window: Coulomb 5 N (+0.5 N from `t_break`), viscous 20."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.25, duration, 0.5)
    seg = (t % 40.0 // (40.0 / 3)).astype(int)
    exc = np.array([SEGMENTS[s][:2] for s in seg]) + rng.normal(0.0, 0.03, (t.size, 2))
    coulomb = 5.0 + np.array([SEGMENTS[s][2] for s in seg]) + rng.normal(0.0, 0.08, t.size)
    if t_break is not None:
        coulomb = coulomb + 0.5 * (t >= t_break)
    theta = np.column_stack([coulomb, 20.0 + rng.normal(0.0, 0.3, t.size)])
    return t, theta, np.clip(exc, 0.0, 1.0)


def _settings(**kw) -> MonitorSettings:
    return MonitorSettings(parameters=("coulomb", "viscous"), sample_period=None,
                           baseline_duration=60.0, **kw)


def test_a_bias_that_follows_the_motion_is_corrected_and_a_10_percent_break_found():
    t, theta, exc = _mix(1, t_break=90.0)
    res = replay_monitor(t, theta, LABELS, excitation=exc, settings=_settings())
    cb = res.baseline.channel("coulomb_x")
    # the fitted dependence: +0.6 N between the motions' coulomb excitations 0.4 and 0.7,
    # shared with viscous excitation (collinear here); measured 0.72 and 0.60
    assert cb.motion is not None and cb.motion.sources == ("coulomb_x", "viscous_x")
    assert cb.motion.long_run_std_ratio < 0.2
    assert cb.reference.long_run_std == pytest.approx(0.096, abs=0.03)
    assert [(a.parameter, str(a.kind)) for a in res.alarms] == [("coulomb", "break")]
    assert abs(res.alarms[0].onset - 90.0) <= 1.0
    assert res.alarms[0].magnitude == pytest.approx(0.5, abs=0.1)
    # viscous does not follow the motion: no correction, no alarm
    assert res.baseline.channel("viscous_x").motion is None
    # without it the scatter across motions hides the break: the design resolves only
    # about 1.8 N (measured 1.77) and no alarm is raised
    with pytest.warns(RuntimeWarning, match="too short to resolve"):
        off = replay_monitor(t, theta, LABELS, excitation=exc,
                             settings=_settings(motion_correction=False))
    assert off.baseline.channel("coulomb_x").motion is None
    assert off.baseline.channel("coulomb_x").design.min_change_used > 1.2
    assert off.alarms == ()


def test_healthy_mixed_motion_raises_no_alarm_with_the_correction():
    settings = _settings()
    n_corrected = 0
    for seed in range(20):  # 20 x 10 min
        t, theta, exc = _mix(100 + seed, duration=600.0)
        res = replay_monitor(t, theta, LABELS, excitation=exc, settings=settings)
        n_corrected += res.baseline.channel("coulomb_x").motion is not None
        assert res.alarms == (), seed
    assert n_corrected == 20


def test_no_correction_where_the_motion_does_not_vary_even_with_a_step_in_the_baseline():
    """A circle at constant speed: every excitation near 1 (std 0.01). A step inside the
    baseline that the motion follows a little (the closed loop reacts to the fault) must
    not be fitted as a motion dependence."""
    rng = np.random.default_rng(4)
    t = np.arange(0.25, 80.0, 0.5)
    step = (t >= 50.0).astype(float)
    exc = np.clip(np.column_stack([0.97 - 0.02 * step, 0.98 + 0.01 * step])
                  + rng.normal(0.0, 0.005, (t.size, 2)), 0.0, 1.0)
    theta = np.column_stack([5.0 + 1.0 * step + rng.normal(0.0, 0.05, t.size),
                             20.0 + rng.normal(0.0, 0.3, t.size)])
    motion, ref = fit_motion_correction([theta[:, 0]], [exc], LABELS)
    assert exc.std(axis=0).max() < MIN_SPREAD
    assert motion is None and ref is None


def test_the_streaming_monitor_applies_the_same_correction_to_the_bit():
    t, theta, exc = _mix(2, t_break=100.0)
    settings = _settings()
    res = replay_monitor(t, theta, LABELS, excitation=exc, settings=settings)
    mon = Monitor(LABELS, settings=settings)
    z = []
    for i in range(t.size):
        rep = mon.update(t[i], theta[i], excitation=exc[i])
        d = rep.diagnoses[0]
        z.append(np.nan if d.cusum is None or d.kind == "insufficient_excitation"
                 else d.cusum.z)
    mon.flush()
    assert mon.baseline.channel("coulomb_x").motion == res.baseline.channel("coulomb_x").motion
    ok = ~np.isnan(res.z[:, 0])
    assert ok.sum() > 100
    np.testing.assert_array_equal(np.array(z)[ok], res.z[ok, 0])
    assert [a.to_dict()["onset"] for a in mon.alarms] == [a.to_dict()["onset"]
                                                          for a in res.alarms]
    assert len(res.alarms) == 1


def test_a_baseline_with_a_correction_round_trips_and_an_old_one_loads():
    t, theta, exc = _mix(1)
    res = replay_monitor(t, theta, LABELS, excitation=exc, settings=_settings())
    d = res.baseline.to_dict()
    again = Baseline.from_dict(d)
    assert again.channel("coulomb_x").motion == res.baseline.channel("coulomb_x").motion
    for ch in d["channels"]:  # written before corrections existed
        ch.pop("motion")
    assert Baseline.from_dict(d).channel("coulomb_x").motion is None


def test_descriptors_outside_the_baseline_get_no_extrapolated_correction():
    m = MotionCorrection(sources=("coulomb_x",), coefficients=(2.0,), center=(0.5,),
                         low=(0.3,), high=(0.7,), long_run_std_ratio=0.3)
    # at 0.95 the offset is that of 0.7, the baseline's largest; non-finite counts as 0
    np.testing.assert_allclose(m.offset(np.array([[0.95], [0.1], [np.nan]])),
                               [0.4, -0.4, -0.4])
    assert m.offset_one([0.95]) == m.offset(np.array([[0.95]]))[0]
    with pytest.raises(ValueError, match="one equal, non-zero length"):
        MotionCorrection(sources=("a", "b"), coefficients=(1.0,), center=(0.5,), low=(0.0,),
                         high=(1.0,), long_run_std_ratio=0.5)
    with pytest.raises(TypeError, match="motion_correction must be true or false"):
        MonitorSettings(motion_correction="yes")


def test_the_descriptors_that_predict_best_out_of_sample_are_chosen():
    """Three descriptors that all vary; the bias follows only the second: the subset with
    the least leave-one-out error is that one alone."""
    rng = np.random.default_rng(7)
    n = 120
    d = rng.uniform(0.2, 0.9, (n, 3))
    x = 5.0 + 1.5 * (d[:, 1] - 0.55) + rng.normal(0.0, 0.05, n)
    motion, ref = fit_motion_correction([x], [d], ["coulomb_x", "viscous_x", "periodic_x"])
    assert motion.sources == ("viscous_x",)
    assert motion.coefficients[0] == pytest.approx(1.5, abs=0.05)
    assert ref.long_run_std == pytest.approx(0.05, abs=0.01)
    # 10 samples per fitted coefficient: a subset of up to n / 10 - 1 descriptors is
    # tried, so 20 samples fit the one that matters (of 3 usable), 19 fit none
    assert fit_motion_correction([x[:19]], [d[:19]], ["a", "b", "c"]) == (None, None)
    few, _ = fit_motion_correction([x[:20]], [d[:20]], ["a", "b", "c"])
    assert few.sources == ("b",) and few.coefficients[0] == pytest.approx(1.5, abs=0.15)
    # with 29 samples at most 1 descriptor, with 30 a pair: "b" alone still wins
    assert fit_motion_correction([x[:30]], [d[:30]], ["a", "b", "c"])[0].sources == ("b",)


def test_with_few_samples_a_correction_must_hold_on_the_other_half_of_the_baseline():
    """Fewer samples than the model of every usable descriptor needs: the subset fitted
    on either half of the baseline (in time) must predict the other half. A healthy
    circle's baseline of one speed swing held its fast half at a high viscous
    excitation and its slow half at a low one; the Coulomb estimate's bias followed the
    excitation in the fast half only, a line through both halves fitted well, and the
    correction raised a false alarm 95 s later. Such a line is not taken; one that holds
    in both halves is."""
    rng = np.random.default_rng(3)
    n = 28
    d = rng.uniform(0.1, 1.0, (n, 3))
    d[:14, 1] = rng.uniform(0.6, 1.0, 14)    # the fast half
    d[14:, 1] = rng.uniform(0.05, 0.3, 14)   # the slow half
    noise = rng.normal(0.0, 0.05, n)
    holds = 5.0 + 1.5 * (d[:, 1] - 0.55) + noise
    motion, _ = fit_motion_correction([holds], [d], ["a", "b", "c"])
    assert motion is not None and motion.sources == ("b",)
    # the bias follows b in the fast half, and is flat in the slow one
    fast_only = np.where(np.arange(n) < 14, 5.0 + 1.5 * (d[:, 1] - 0.8), 4.4) + noise
    assert fit_motion_correction([fast_only], [d], ["a", "b", "c"]) == (None, None)


def test_a_motion_the_baseline_never_held_is_not_compared():
    """After the baseline, a fourth motion with descriptors far outside the baseline's
    (and a bias of its own) comes in: its windows are gated, not compared, and raise no
    alarm; the three known motions stay monitored."""
    t, theta, exc = _mix(3, duration=200.0)
    new = t >= 150.0
    exc[new] = [0.15, 0.95]
    theta[new, 0] += 1.0
    res = replay_monitor(t, theta, LABELS, excitation=exc, settings=_settings())
    motion = res.baseline.channel("coulomb_x").motion
    assert motion is not None
    assert not motion.covers(np.array([[0.15, 0.95]]))[0]
    assert res.alarms == ()
    assert not res.valid[new, 0].any() and res.valid[(t > 70.0) & ~new, 0].mean() > 0.9
    # streaming: the same gating
    mon = Monitor(LABELS, settings=_settings())
    for i in range(t.size):
        mon.update(t[i], theta[i], excitation=exc[i])
    mon.flush()
    assert mon.alarms == () and mon.diagnoses()[0].kind == "insufficient_excitation"
