"""Break versus wear: the step/ramp likelihood ratio, its intervals, the separability."""

from __future__ import annotations

import numpy as np
import pytest

from monitor.classify import (
    FaultKind,
    classify,
    fit_change,
    ramp_separable,
    separability,
)
from monitor.reference import Reference, fit_reference

PERIOD = 0.1
WHITE = Reference(mean=0.0, coefficients=((),), innovation_var=(1.0,), n_samples=10**6,
                  phi_sum_se=0.0)


@pytest.fixture(scope="module")
def coulomb_references():
    """Baselines of 10 Hz coulomb estimates (5 N, 3 % noise) per correlation time [s]."""
    from conftest import estimate_series

    rng = np.random.default_rng(7)
    t = np.arange(0.0, 600.0, PERIOD)
    return {tau: fit_reference(estimate_series(rng, t, np.full(t.size, 5.0), tau_noise=tau,
                                               tau_response=tau), max_order=5)
            for tau in (0.3, 0.5, 1.0)}


@pytest.mark.parametrize("size", [0.1, 0.2, 0.4])
@pytest.mark.parametrize("tau", [0.3, 1.0])
def test_steps_of_several_sizes_are_breaks(coulomb_references, make_estimates, size, tau):
    t = np.arange(0.0, 50.0, PERIOD)
    for seed in range(5):
        rng = np.random.default_rng(seed)
        truth = 5.0 * (1.0 + size * (t >= 35.0))
        x = make_estimates(rng, t, truth, tau_noise=tau, tau_response=tau)
        fit = fit_change(t, x, coulomb_references[tau])
        assert fit.kind is FaultKind.BREAK
        # onset error measured up to 0.95 s (size 0.1), 0.45 s (0.2), 0.25 s (0.4)
        assert abs(fit.onset - 35.0) <= 0.1 / size
        # the jump within 4 standard deviations
        jump = fit.value_after - fit.value_before
        assert abs(jump - 5.0 * size) <= 4 * np.hypot(fit.value_after_std, fit.value_before_std)


@pytest.mark.parametrize("rate", [0.04, 0.1, 0.3])  # [N/s]: 0.8-6 % of 5 N per second
def test_sustained_ramps_of_several_rates_are_wear(coulomb_references, make_estimates, rate):
    # sustained separability over the 30 s ramp: 69, 430, 3900 (all >> 3.84)
    t = np.arange(0.0, 60.0, PERIOD)
    for seed in range(5):
        rng = np.random.default_rng(seed)
        truth = 5.0 + rate * np.maximum(t - 30.0, 0.0)
        x = make_estimates(rng, t, truth)
        fit = fit_change(t, x, coulomb_references[0.5])
        assert fit.kind is FaultKind.WEAR
        assert abs(fit.slope - rate) <= 4 * fit.slope_std
        # onset error measured up to 5.7 s (0.04 N/s), 1.4 s (0.1), 0.5 s (0.3)
        assert abs(fit.onset - 30.0) <= 0.3 / rate


def test_intervals_cover_the_truth_at_their_level(make_estimates):
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 40.0, PERIOD)
    base = fit_reference(make_estimates(rng, np.arange(0.0, 600.0, PERIOD),
                                        np.full(6000, 5.0)))
    hits = 0
    for _ in range(60):
        x = make_estimates(rng, t, 5.0 + 0.5 * (t >= 25.0))
        fit = fit_change(t, x, base, confidence=0.95)
        hits += abs(fit.value_after - 5.5) <= 1.96 * fit.value_after_std
    assert hits >= 51  # 95 % of 60 is 57; measured 57


def test_sustained_separability_predicts_the_statistic():
    # E[-Lambda] for a sustained ramp: measured 0.8 S (D = 20 s) and 0.7 S (D = 10 s)
    for duration, delta in ((10.0, 4.0), (20.0, 4.0)):
        t = np.arange(0.0, 20.0 + duration, PERIOD)
        s = separability(delta, duration, long_run_std=1.0, sample_period=PERIOD,
                         sustained=True)
        stats = []
        for seed in range(60):
            noise = np.random.default_rng(seed).normal(size=t.size)
            x = delta * np.maximum(t - 20.0, 0.0) / duration + noise
            stats.append(-2.0 * fit_change(t, x, WHITE).log_likelihood_ratio)
        assert 0.5 * s <= np.mean(stats) <= 1.1 * s
        assert np.mean(np.array(stats) > 0) >= 0.98


def test_a_ramp_below_the_separability_threshold_counts_as_either():
    assert not ramp_separable(0.5, 0.5, long_run_std=1.0, sample_period=PERIOD)
    assert ramp_separable(4.0, 10.0, long_run_std=1.0, sample_period=PERIOD, sustained=True)
    # a finished fast ramp is a step to the classifier (allowed: S = 0.6 < 3.84)
    t = np.arange(0.0, 40.0, PERIOD)
    x = 2.0 * np.clip((t - 20.0) / 0.3, 0.0, 1.0) + np.random.default_rng(0).normal(size=t.size)
    assert fit_change(t, x, WHITE).kind is FaultKind.BREAK


def test_classify_outcomes():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 30.0, PERIOD)
    noise = rng.normal(size=t.size)
    assert classify(t, noise, WHITE) is FaultKind.NONE
    assert classify(t, noise + 3.0 * (t > 20.0), WHITE) is FaultKind.BREAK
    assert classify(t, noise + 0.5 * np.maximum(t - 15.0, 0.0), WHITE) is FaultKind.WEAR
    low = np.full(t.size, 0.01)
    assert classify(t, noise, WHITE, excitation=low) is FaultKind.INSUFFICIENT_EXCITATION


def test_weights_scale_the_information():
    t = np.arange(0.0, 30.0, PERIOD)
    x = np.random.default_rng(4).normal(size=t.size) + 2.0 * (t >= 15.0)
    plain = fit_change(t, x, WHITE)
    noisy = fit_change(t, x, WHITE, weights=np.full(t.size, 4.0))
    np.testing.assert_allclose(noisy.value_after_std, 2.0 * plain.value_after_std, rtol=0.05)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t": np.arange(4.0), "x": np.zeros(4)}, "6 samples"),
        ({"confidence": 1.0}, "confidence"),
        ({"x": np.r_[np.zeros(9), np.nan]}, "finite"),
    ],
)
def test_fit_change_refuses_bad_input(kwargs, match):
    args = {"t": np.arange(10.0), "x": np.zeros(10), **kwargs}
    with pytest.raises(ValueError, match=match):
        fit_change(args.pop("t"), args.pop("x"), WHITE, **args)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"duration": -1.0}, "duration"), ({"long_run_std": 0.0}, "long_run_std"),
     ({"sample_period": 0.0}, "sample_period")],
)
def test_separability_refuses_bad_input(kwargs, match):
    args = {"duration": 1.0, "long_run_std": 1.0, "sample_period": 0.1, **kwargs}
    with pytest.raises(ValueError, match=match):
        separability(1.0, args.pop("duration"), **args)


def test_change_time_is_not_searched_before_earliest() -> None:
    """A change detected after a healthy baseline did not start inside it: with
    ``earliest`` the change time is searched only from there (the step of a break at 8 s
    is unaffected, a ramp starting at 7 s is not dated earlier). A wear is the
    exception where its ramp, held at ``earliest``, fits much worse than one starting
    inside the baseline (a slow rise does not trip the baseline's step test): a ramp
    that really starts at 4 s is dated there with earliest = 6 s; one whose start
    before 6 s is not significant (a rise of 0.02 in 2 s, noise 0.1) stays at 6 s."""
    ref = Reference(mean=1.0, coefficients=((),), innovation_var=(0.01,),
                    n_samples=1000, phi_sum_se=0.0)
    t = np.arange(100) * 0.1
    noise = np.random.default_rng(1).normal(0.0, 0.1, 100)
    ramp = 1.0 + 0.2 * np.maximum(t - 4.0, 0.0) + noise
    free = fit_change(t, ramp, ref)
    inside = fit_change(t, ramp, ref, earliest=6.0)
    assert str(free.kind) == "wear" and abs(free.onset - 4.0) < 0.5
    assert str(inside.kind) == "wear" and inside.onset == free.onset
    assert inside.onset_low < 6.0
    late = 1.0 + 0.2 * np.maximum(t - 7.0, 0.0) + noise
    assert fit_change(t, late, ref, earliest=6.0).onset >= 6.0
    slow = 1.0 + 0.01 * np.maximum(t - 4.0, 0.0) + 0.3 * np.maximum(t - 6.0, 0.0) + noise
    held = fit_change(t, slow, ref, earliest=6.0)
    assert str(held.kind) == "wear" and held.onset >= 6.0 and held.onset_low >= 5.95
    step = 1.0 + 0.5 * (t >= 8.0) + noise
    assert fit_change(t, step, ref, earliest=3.0).onset == fit_change(t, step, ref).onset
    # no sample after `earliest`: the whole window is searched
    assert fit_change(t, step, ref, earliest=20.0).onset == fit_change(t, step, ref).onset


def test_step_across_a_gap_has_an_onset_interval_spanning_the_gap() -> None:
    """No sample between 20 s and 38 s (the axis not excited there): a step seen first at
    38 s happened somewhere in between, and the interval says so instead of the single
    midpoint the candidate grid alone would give."""
    ref = Reference(mean=1.0, coefficients=((),), innovation_var=(0.0025,),
                    n_samples=1000, phi_sum_se=0.0)
    t = np.concatenate([np.arange(0.0, 20.01, 0.5), np.arange(38.0, 60.01, 0.5)])
    noise = np.random.default_rng(3).normal(0.0, 0.05, t.size)
    fit = fit_change(t, 1.0 + 0.5 * (t >= 37.0) + noise, ref)
    assert str(fit.kind) == "break"
    assert fit.onset == pytest.approx(29.0)  # the gap's midpoint
    assert fit.onset_low <= 20.0 and fit.onset_high >= 38.0
    # regular samples: the interval stays within about one spacing of the step
    t = np.arange(0.0, 60.01, 0.5)
    noise = np.random.default_rng(3).normal(0.0, 0.05, t.size)
    fit = fit_change(t, 1.0 + 0.5 * (t >= 37.0) + noise, ref)
    assert 36.0 <= fit.onset_low <= fit.onset <= fit.onset_high <= 37.5


@pytest.mark.filterwarnings("ignore:baseline of coulomb_x is too short")
@pytest.mark.parametrize("seed", range(6))
def test_a_wear_that_began_inside_the_baseline_is_dated_there(seed) -> None:
    """A 0.01 N/s rise from 45 s, 15 s before the 60-s baseline ends (one estimate per
    0.5 s, noise 0.05 N): the alarm comes at about 90 s. Its onset used to be held at
    the baseline's end (60.25 s, 15 s late); the ramp's start is now searched inside
    the baseline where that fits much better: dated 40.8-44.8 s over these seeds, the
    interval holding 45 s, the same in the stream as in the batch replay."""
    from monitor import Monitor, MonitorSettings, replay_monitor

    settings = MonitorSettings(parameters=("coulomb",), sample_period=None,
                               baseline_duration=60.0, motion_correction=False)
    rng = np.random.default_rng(seed)
    t = np.arange(0.25, 200.0, 0.5)
    x = (5.0 + 0.01 * np.maximum(t - 45.0, 0.0) + rng.normal(0.0, 0.05, t.size))[:, None]
    batch = replay_monitor(t, x, ["coulomb_x"], settings=settings)
    mon = Monitor(["coulomb_x"], settings=settings)
    for i in range(t.size):
        mon.update(t[i], x[i])
    mon.flush()
    (a,) = batch.alarms
    assert str(a.kind) == "wear" and a.onset < 60.0
    assert abs(a.onset - 45.0) <= 5.0
    lo, hi = a.onset_interval
    assert lo <= 45.0 <= hi
    assert [(str(b.kind), b.onset) for b in mon.alarms] == [("wear", a.onset)]


def test_a_wear_that_begins_in_a_gap_of_samples_is_dated_across_the_gap() -> None:
    """Compared samples at 0-15 s and 40-45 s only (a stretch of other motion between),
    a wear from 27 s: the ramp may start anywhere in the gap, so its onset interval
    spans what the samples cannot tell. With ramp starts only at sample times the
    interval ended at 14.5 s in all six seeds and never held the onset (measured); now
    it holds it in all six (measured lows 10.0-13.0 s, highs 28.5-35.5 s)."""
    ref = Reference(mean=1.0, coefficients=((),), innovation_var=(0.01,),
                    n_samples=1000, phi_sum_se=0.0)
    t = np.concatenate([np.arange(0.0, 15.0, 0.5), np.arange(40.0, 45.01, 0.5)])
    for seed in range(6):
        noise = np.random.default_rng(seed).normal(0.0, 0.1, t.size)
        fit = fit_change(t, 1.0 + 0.05 * np.maximum(t - 27.0, 0.0) + noise, ref,
                         earliest=10.0)
        assert str(fit.kind) == "wear", seed
        assert fit.onset_low <= 27.0 <= fit.onset_high, seed
        assert fit.onset_low >= 10.0 and fit.onset_high <= 40.0, seed
        assert 0.02 < fit.slope < 0.08, seed  # measured 0.024-0.062


def test_a_precise_last_estimate_of_a_sustained_wear_does_not_make_a_ramp_of_its_own():
    """With relative variances, the whitened level column is W(1): a precise sample after
    imprecise ones carries a level change more strongly than (1 - phi) / sqrt(v w). A
    wear of 0.05 /s from 45 s, AR(1) estimates with phi 0.7, every 18th estimate and the
    last one 20 times as precise (a weakly excited phase of a speed cycle): the wear is
    dated at 44.5-48.5 s with its slope (measured, 10 seeds). With (1 - phi) / sqrt(v w)
    the last two samples fitted a ramp 30-60 times as steep, dated at 69.5-70.5 s."""
    from scipy.signal import lfilter

    ref = Reference(mean=12.0, coefficients=((), (0.7,)),
                    innovation_var=(0.1**2 / (1 - 0.49), 0.1**2), n_samples=20,
                    phi_sum_se=0.05)
    t = np.arange(42.5, 72.0, 1.0)
    w = np.where(np.arange(t.size) % 18 == 11, 0.05, 1.0)
    w[-1] = 0.05
    for seed in range(10):
        rng = np.random.default_rng(seed)
        u = lfilter([1.0], [1.0, -0.7], rng.normal(0.0, 0.1, t.size))
        x = 12.0 + 0.05 * np.maximum(t - 45.0, 0.0) + np.sqrt(w) * u
        fit = fit_change(t, x, ref, weights=w, earliest=42.0)
        assert fit.kind is FaultKind.WEAR
        assert 44.0 <= fit.onset <= 49.5
        assert abs(fit.slope - 0.05) <= 0.008


def test_kind_is_told_only_beyond_the_windows_misfit():
    # a ramp (rise 6 over 7.5 s) in estimates 3 times noisier than the reference says:
    # Lambda grows with the misfit, so unscaled it named the wrong kind confidently in
    # 47 % of 200 seeds; scaled by s^2 = RSS / (n - 3), measured 10 % (and 0.5 % of
    # steps, against 1.5 %). With the noise as stated nothing changes: every kind right.
    t = np.arange(60) * 0.25
    for noise, wrong_ramps, right_steps in ((1.0, 0.0, 1.0), (3.0, 0.16, 0.85)):
        wrong = right = 0
        for seed in range(200):
            rng = np.random.default_rng(seed)
            e = noise * rng.standard_normal(t.size)
            ramp = fit_change(t, 0.8 * np.maximum(t - 7.5, 0.0) + e, WHITE)
            step = fit_change(t, 6.0 * (t >= 7.5) + e, WHITE)
            wrong += ramp.distinguishable and ramp.kind is FaultKind.BREAK
            right += step.distinguishable and step.kind is FaultKind.BREAK
        assert wrong / 200 <= wrong_ramps
        assert right / 200 >= right_steps
