"""Local linear trend: filterpy filter, batch filter, RTS smoother, noise estimate."""

from __future__ import annotations

import numpy as np
import pytest

from monitor.trend import (
    LocalTrend,
    TrendNoise,
    _filter_trend_batch,
    estimate_trend_noise,
    smooth_trend,
)

NOISE = TrendNoise(measurement_var=0.01, level_density=1e-4, slope_density=1e-6)


def test_tracks_a_ramp_and_its_slope(rng):
    t = np.arange(0.0, 100.0, 0.1)
    x = 2.0 + 0.01 * t + rng.normal(0.0, 0.1, t.size)
    trend = LocalTrend(NOISE, sample_period=0.1)
    states = [trend.update(xi) for xi in x]
    last = states[-1]
    np.testing.assert_allclose(last.slope, 0.01, atol=3 * last.slope_std)
    np.testing.assert_allclose(last.level, 3.0, atol=0.1)
    # NIS averages ~1 when the model fits (chi2 with 1 dof); measured 0.94
    assert 0.8 < np.mean([s.nis for s in states[10:]]) < 1.2


def test_irregular_dt_is_used(rng):
    t = np.cumsum(rng.uniform(0.05, 2.0, 300))
    x = 1.0 + 0.05 * t
    trend = LocalTrend(TrendNoise(measurement_var=1e-6, level_density=0.0,
                                  slope_density=1e-8), sample_period=1.0)
    last = None
    prev = None
    for ti, xi in zip(t, x, strict=True):
        last = trend.update(xi, dt=None if prev is None else ti - prev)
        prev = ti
    np.testing.assert_allclose(last.slope, 0.05, rtol=1e-3)


def test_batch_filter_equals_the_filterpy_loop(rng):
    t = np.cumsum(rng.uniform(0.05, 0.2, 400))
    x = np.stack([5.0 + rng.normal(0.0, 0.1, 400), 15.0 + 0.02 * t], axis=1)
    valid = rng.uniform(size=(400, 2)) > 0.1
    scale = rng.uniform(0.5, 2.0, (400, 2))
    level, slope, slope_std, nis, level_std = _filter_trend_batch(
        t, x, valid, np.array([0.01, 0.02]), np.array([1e-4, 0.0]), np.array([1e-6, 1e-5]),
        np.array([0.1, 0.1]), scale)
    for j, noise in enumerate([NOISE, TrendNoise(measurement_var=0.02, level_density=0.0,
                                                  slope_density=1e-5)]):
        trend = LocalTrend(noise, sample_period=0.1)
        prev = None
        for i in np.nonzero(valid[:, j])[0]:
            s = trend.update(x[i, j], dt=None if prev is None else t[i] - prev,
                             r_scale=scale[i, j])
            prev = t[i]
            # two implementations of the same equations: rounding differs only
            np.testing.assert_allclose([level[i, j], slope[i, j], slope_std[i, j], nis[i, j],
                                        level_std[i, j]],
                                       [s.level, s.slope, s.slope_std, s.nis, s.level_std],
                                       rtol=1e-9, atol=1e-12)
        assert np.all(np.isnan(level[~valid[:, j], j]))


def test_rts_smoother_is_better_than_the_filter_inside_the_series(rng):
    t = np.arange(0.0, 60.0, 0.1)
    truth = 1.0 + 0.3 * np.sin(0.1 * t)
    x = truth + rng.normal(0.0, 0.1, t.size)
    noise = TrendNoise(measurement_var=0.01, level_density=1e-4, slope_density=1e-5)
    smooth = smooth_trend(t, x, noise)
    trend = LocalTrend(noise, sample_period=0.1)
    filt = np.array([trend.update(xi).level for xi in x])
    err_s = np.sqrt(np.mean((smooth.level[50:-50] - truth[50:-50]) ** 2))
    err_f = np.sqrt(np.mean((filt[50:-50] - truth[50:-50]) ** 2))
    assert err_s < 0.8 * err_f  # measured 0.016 against 0.026
    assert smooth.level.flags.writeable is False


def test_whittle_estimate_separates_level_noise_from_measurement_noise(rng):
    level = np.cumsum(rng.normal(0.0, 0.02, 20000))  # q_l T = 4e-4
    noise = estimate_trend_noise(level + rng.normal(0.0, 0.1, 20000), 0.1)
    np.testing.assert_allclose(noise.measurement_var, 0.01, rtol=0.1)
    # the level density is harder to pin down (it trades with the slope density)
    np.testing.assert_allclose(noise.level_density * 0.1, 4e-4, rtol=0.5)


def test_too_short_stretches_fall_back_to_a_regression():
    noise = estimate_trend_noise([np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0])], 86400.0)
    assert noise.level_density == 0.0 and noise.slope_density == 0.0
    assert noise.measurement_var > 0


def test_state_round_trip_resumes_exactly(rng):
    x = 1.0 + rng.normal(0.0, 0.1, 200)
    a = LocalTrend(NOISE, sample_period=0.1)
    for xi in x[:120]:
        a.update(xi)
    b = LocalTrend.from_dict(a.to_dict())
    assert [a.update(xi) for xi in x[120:]] == [b.update(xi) for xi in x[120:]]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"measurement_var": 0.0}, "measurement_var"),
        ({"level_density": -1.0}, "level_density"),
        ({"slope_density": -1e-9}, "slope_density"),
    ],
)
def test_invalid_noise(kwargs, match):
    args = {"measurement_var": 1.0, "level_density": 0.0, "slope_density": 0.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        TrendNoise(**args)


def test_invalid_sample_period_and_dt():
    with pytest.raises(ValueError, match="sample_period"):
        LocalTrend(NOISE, sample_period=0.0)
    trend = LocalTrend(NOISE)
    trend.update(1.0)
    with pytest.raises(ValueError, match="dt"):
        trend.update(1.0, dt=-0.1)
