"""Every detector through the same checks: frozen state, reset restores fresh
behaviour, inputs untouched."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from monitor import Cusum, LocalTrend, Monitor, Reference, TrendNoise

REF = Reference(mean=1.0, coefficients=((), (0.5,)), innovation_var=(0.04, 0.03),
                n_samples=5000, phi_sum_se=0.01)
DETECTORS = {
    "cusum_warmup": lambda: Cusum(drift=0.5, threshold=4.0, n_warmup=30, max_order=2),
    "cusum_reference": lambda: Cusum(drift=0.5, threshold=4.0, reference=REF),
    "local_trend": lambda: LocalTrend(TrendNoise(measurement_var=0.04, level_density=1e-3,
                                                 slope_density=1e-5), sample_period=0.1),
}


@pytest.fixture(params=sorted(DETECTORS))
def make(request):
    return DETECTORS[request.param]


def _signal() -> np.ndarray:
    rng = np.random.default_rng(0)
    return 1.0 + rng.normal(0.0, 0.2, 120) + 1.0 * (np.arange(120) > 80)


def test_state_is_frozen(make):
    state = make().update(1.0)
    assert dataclasses.is_dataclass(state)
    field = dataclasses.fields(state)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(state, field, 0)


def test_reset_restores_fresh_behaviour(make):
    xs = _signal()
    det = make()
    first = [det.update(x) for x in xs]
    det.reset()
    again = [det.update(x) for x in xs]
    fresh = make()
    assert again == first == [fresh.update(x) for x in xs]


def test_state_dict_resumes_exactly(make):
    xs = _signal()
    det = make()
    for x in xs[:60]:
        det.update(x)
    clone = type(det).from_dict(det.to_dict())
    assert [clone.update(x) for x in xs[60:]] == [det.update(x) for x in xs[60:]]


def test_inputs_are_untouched(make):
    xs = _signal()
    copy = xs.copy()
    det = make()
    for x in xs:
        det.update(x)
    np.testing.assert_array_equal(xs, copy)


def test_monitor_leaves_its_inputs_untouched(xy_labels, xy_nominal, xy_baseline):
    theta = np.tile(xy_nominal, (300, 1))
    theta[7, 3] = np.nan  # viscous_x (sqrt_x is not monitored and never warns)
    exc = np.full_like(theta, 0.7)
    var = np.full_like(theta, 0.01)
    copies = [a.copy() for a in (theta, exc, var)]
    mon = Monitor(xy_labels, baseline=xy_baseline)
    with pytest.warns(RuntimeWarning):
        for i in range(300):
            mon.update(0.01 * i, theta[i], excitation=exc[i], variance=var[i])
    for a, c in zip((theta, exc, var), copies, strict=True):
        np.testing.assert_array_equal(a, c)
    first = mon.diagnoses()
    mon.reset()
    assert mon.alarms == () and mon.n_received == 0 and mon.baseline is xy_baseline
    assert first[0].key == mon.diagnoses()[0].key
