"""CUSUM: pure step, detector class, Siegmund's ARL and the design formula."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from monitor.cusum import (
    Cusum,
    cusum_step,
    cusum_threshold,
    design_cusum,
    siegmund_arl,
    two_sided_arl,
)
from monitor.reference import Reference, fit_reference
from monitor.replay import replay


def test_cusum_step_by_hand():
    assert cusum_step(0.0, 0.0, 1.2, 0.5) == (0.7, 0.0)
    assert cusum_step(0.7, 0.0, -2.0, 0.5) == (0.0, 1.5)
    assert cusum_step(0.7, 1.5, 0.5, 0.5) == (0.7, 0.5)


def test_class_agrees_with_the_pure_step(rng):
    det = Cusum(drift=0.4, threshold=3.0, n_warmup=30)
    xs = rng.normal(0.0, 1.0, 400) + 1.5 * (np.arange(400) > 250)
    states = [det.update(x) for x in xs]
    ref = det.reference
    g_up = g_down = 0.0
    for x, s in zip(xs[30:], states[30:], strict=True):
        g_up, g_down = cusum_step(g_up, g_down, (x - ref.mean) / ref.std, 0.4)
        assert (s.g_up, s.g_down) == (g_up, g_down)
        if s.alarm:  # restart at zero after an alarm, reference kept
            g_up = g_down = 0.0
    assert any(s.alarm for s in states)


def test_warmup_then_frozen_reference(rng):
    det = Cusum(drift=0.5, threshold=5.0, n_warmup=40)
    xs = rng.normal(2.0, 0.5, 40)
    states = [det.update(x) for x in xs]
    assert not any(s.ready for s in states) and all(math.isnan(s.z) for s in states)
    np.testing.assert_allclose(det.reference.mean, xs.mean(), rtol=1e-12)
    np.testing.assert_allclose(det.reference.std, xs.std(), rtol=1e-12)
    frozen = det.reference
    for x in rng.normal(10.0, 0.5, 50):  # a large change does not move the reference
        det.update(x)
    assert det.reference is frozen


def test_alarm_within_delay_and_onset_estimate(rng):
    ref = Reference(mean=0.0, coefficients=((),), innovation_var=(1.0,), n_samples=10**6,
                    phi_sum_se=0.0)
    delays = []
    onset_errors = []
    early = 0
    for seed in range(50):
        r = np.random.default_rng(seed)
        xs = r.normal(0.0, 1.0, 400) + 2.0 * (np.arange(400) >= 300)
        states = replay(Cusum(drift=0.5, threshold=10.0, reference=ref), xs)
        early += sum(s.alarm for s in states[:300])
        first = next(i for i, s in enumerate(states) if s.alarm and i >= 300)
        delays.append(first - 300)
        onset_errors.append(states[first].onset - 300)
    # two-sided ARL0 = 3.7e4 samples: 50 x 300 samples give 0.4 false alarms expected
    assert early <= 2
    # Siegmund: ARL for a 2-sigma shift with k = 0.5, h = 10 is 7.2 samples
    assert 5 <= np.median(delays) <= 9 and max(delays) <= 14
    # Page's estimate (after the last zero) is early when g+ was already up by chance:
    # measured errors in [-10, 1] samples, median 0
    assert np.median(np.abs(onset_errors)) <= 1 and np.max(np.abs(onset_errors)) <= 12


def test_siegmund_matches_simulation_on_iid_gaussian():
    rng = np.random.default_rng(0)
    z = rng.normal(size=600_000)
    ref = Reference(mean=0.0, coefficients=((),), innovation_var=(1.0,), n_samples=10**6,
                    phi_sum_se=0.0)
    states = replay(Cusum(drift=0.5, threshold=3.5, reference=ref), z)
    measured = z.size / sum(s.alarm for s in states)
    # measured 117.9 against Siegmund's 120.6
    np.testing.assert_allclose(measured, two_sided_arl(0.5, 3.5), rtol=0.06)


def test_threshold_inverts_the_arl():
    for k, arl in ((0.25, 1e5), (0.5, 1e6), (1.0, 1e4)):
        h = cusum_threshold(k, arl)
        np.testing.assert_allclose(two_sided_arl(k, h), arl, rtol=1e-8)
    # a positive bias of the increments makes the upper side alarm sooner
    assert siegmund_arl(0.5, 5.0, shift=0.1) < siegmund_arl(0.5, 5.0)


def test_design_from_stated_change_and_rate():
    ref = Reference(mean=5.0, coefficients=((), (0.9,)), innovation_var=(1.0, 0.19),
                    n_samples=20000, phi_sum_se=0.003)
    d = design_cusum(ref, min_change=0.5, sample_period=0.1, false_alarm_hours=100.0,
                     n_channels=3, confidence=None)
    # k = delta / (2 sigma_lr), sigma_lr = sqrt(0.19) / 0.1
    np.testing.assert_allclose(d.drift, 0.5 / (2 * math.sqrt(0.19) / 0.1), rtol=1e-12)
    np.testing.assert_allclose(d.arl0, 3 * 100.0 * 36000.0, rtol=1e-12)
    np.testing.assert_allclose(two_sided_arl(d.drift, d.threshold), d.arl0, rtol=1e-8)
    guarded = design_cusum(ref, min_change=0.5, sample_period=0.1, false_alarm_hours=100.0,
                           n_channels=3, confidence=0.9)
    assert guarded.threshold > d.threshold and guarded.scale > 1.0 and guarded.mean_bias > 0


def test_short_baseline_is_resolution_limited_with_a_warning(rng):
    ref = fit_reference(lfilter([1.0], [1.0, -0.95], rng.normal(size=200)))
    with pytest.warns(RuntimeWarning, match="too short"):
        d = design_cusum(ref, min_change=1e-3 * ref.long_run_std, sample_period=0.1,
                         false_alarm_hours=10.0)
    assert d.resolution_limited and d.min_change_used > d.min_change


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"drift": 0.0}, "drift"),
        ({"threshold": -1.0}, "threshold"),
        ({"n_warmup": 5}, "n_warmup"),
        ({"max_order": 3, "n_warmup": 25}, "n_warmup"),
        ({"max_order": -1}, "max_order"),
    ],
)
def test_invalid_detector_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Cusum(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"min_change": 0.0}, "min_change"),
        ({"sample_period": -0.1}, "sample_period"),
        ({"false_alarm_hours": 0.0}, "false_alarm_hours"),
        ({"confidence": 1.5}, "confidence"),
    ],
)
def test_invalid_design_arguments(kwargs, match):
    ref = Reference(mean=0.0, coefficients=((),), innovation_var=(1.0,), n_samples=1000,
                    phi_sum_se=0.0)
    args = {"min_change": 1.0, "sample_period": 0.1, "false_alarm_hours": 1.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        design_cusum(ref, **args)


def test_detector_refuses_non_finite_samples():
    det = Cusum(n_warmup=20)
    with pytest.raises(ValueError, match="x must be finite"):
        det.update(float("nan"))


def test_threshold_is_positive_when_the_drift_alone_meets_the_target() -> None:
    """A drift so large that h = 0 already meets ARL0 gives the smallest valid threshold."""
    from monitor.cusum import Cusum, cusum_threshold

    h = cusum_threshold(6.0, 100.0)
    assert 0.0 < h < 1e-6
    Cusum(drift=6.0, threshold=h)  # accepted by the detector
