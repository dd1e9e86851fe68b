"""Batch paths: replay of a detector equals its loop; replay_monitor equals streaming."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from monitor import (
    Cusum,
    LocalTrend,
    Monitor,
    MonitorSettings,
    TrendNoise,
    fit_reference,
    replay,
    replay_monitor,
    states_to_frame,
)


def test_cusum_replay_equals_the_loop_and_leaves_the_same_detector(rng):
    ref = fit_reference(lfilter([1.0], [1.0, -0.8], rng.normal(size=3000)), max_order=3)
    xs = lfilter([1.0], [1.0, -0.8], rng.normal(size=2000)) + 1.5 * (np.arange(2000) > 1200)
    fast = Cusum(drift=0.3, threshold=6.0, reference=ref)
    loop = Cusum(drift=0.3, threshold=6.0, reference=ref)
    head = replay(fast, xs[:700])
    assert head == [loop.update(x) for x in xs[:700]]
    assert fast.to_dict() == loop.to_dict()
    tail = replay(fast, xs[700:])  # continues from the history the first call left
    assert tail == [loop.update(x) for x in xs[700:]]
    assert sum(s.alarm for s in tail) > 0 and fast.to_dict() == loop.to_dict()


def test_generic_replay_and_frame(rng):
    trend = LocalTrend(TrendNoise(measurement_var=0.01, level_density=1e-4,
                                  slope_density=0.0))
    xs = 1.0 + rng.normal(0.0, 0.1, 50)
    states = replay(trend, xs)
    frame = states_to_frame(states)
    assert list(frame.columns) == ["level", "slope", "slope_std", "nis", "level_std"]
    np.testing.assert_array_equal(frame["level"].to_numpy(), [s.level for s in states])
    warm = replay(Cusum(n_warmup=20), xs)  # a detector in warm-up takes the loop path
    assert not warm[19].ready and warm[20].ready


def _stream(labels, t, x, exc, var, **kwargs):
    mon = Monitor(labels, **kwargs)
    reports = []
    for i in range(t.size):
        reports.append(mon.update(t[i], x[i], excitation=exc[i],
                                  variance=None if var is None else var[i]))
    reports.append(mon.flush())
    return mon, [r for r in reports if r.evaluated]


def _same_alarms(a, b):
    assert len(a) == len(b)
    for p, q in zip(a, b, strict=True):
        dp, dq = p.to_dict(), q.to_dict()
        trend = ("trend_level", "trend_slope", "trend_slope_std")
        assert {k: v for k, v in dp.items() if k not in trend} == \
            {k: v for k, v in dq.items() if k not in trend}
        # the batch trend is a separate implementation of the filterpy equations
        np.testing.assert_allclose([dp[k] for k in trend], [dq[k] for k in trend],
                                   rtol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("with_variance", [False, True])
def test_streaming_equals_batch(xy_labels, xy_nominal, make_estimates, with_variance):
    rng = np.random.default_rng(21)
    t = np.arange(0.0, 120.0, 0.01)
    truth = np.tile(xy_nominal, (t.size, 1))
    truth[t >= 80.0, 1] *= 1.3                                   # coulomb_x breaks
    truth[:, 9] *= 1.0 + 0.02 * np.maximum(t - 90.0, 0.0)       # viscous_y wears
    x = make_estimates(rng, t, truth)
    exc = np.clip(rng.normal(0.6, 0.3, x.shape), 0.0, 1.0)      # some samples gated
    x[[500, 9000], 4] = np.nan
    var = (0.03 * xy_nominal) ** 2 * rng.uniform(0.5, 2.0, x.shape) if with_variance else None
    settings = MonitorSettings(baseline_duration=60.0)
    with pytest.warns(RuntimeWarning, match="non-finite"):
        mon, reports = _stream(xy_labels, t, x, exc, var, settings=settings)
    with pytest.warns(RuntimeWarning, match="non-finite"):
        res = replay_monitor(t, x, xy_labels, excitation=exc, variance=var, settings=settings)
    assert [(a.parameter, str(a.kind)) for a in res.alarms] == [("coulomb", "break"),
                                                                ("viscous", "wear")]
    _same_alarms(res.alarms, mon.alarms)
    assert res.n_baseline_bins == 601 and len(reports) == res.t.size
    # per-sample detector statistics agree to the bit
    t_stream = np.array([r.t for r in reports])
    np.testing.assert_array_equal(t_stream, res.t)
    for c in range(len(res.keys)):
        z = np.array([np.nan if r.diagnoses[c].cusum is None or r.diagnoses[c].kind ==
                      "insufficient_excitation" else r.diagnoses[c].cusum.z for r in reports])
        ok = ~np.isnan(res.z[:, c])
        np.testing.assert_array_equal(z[ok], res.z[ok, c])
    assert res.health.status == mon.health().status
    np.testing.assert_allclose(res.level[-1, 0], mon.diagnoses()[0].trend.level, rtol=1e-12)


def test_result_frame_and_smoothed_trend(xy_labels, xy_nominal, xy_baseline, make_estimates):
    t = np.arange(0.0, 20.0, 0.01)
    x = make_estimates(np.random.default_rng(3), t, np.tile(xy_nominal, (t.size, 1)))
    res = replay_monitor(t, x, xy_labels, baseline=xy_baseline)
    frame = res.to_frame()
    assert frame.shape == (res.t.size, 1 + 7 * len(res.keys))
    assert frame.attrs["units"]["slope_coulomb_x"] == "parameter unit/s"
    smooth = res.smoothed_trend("coulomb_x")
    assert smooth.t.size == int(res.valid[:, 0].sum())
    # the level follows the estimates' slow wander (std 0.15 N): within 4 std of 5 N
    np.testing.assert_allclose(smooth.level, 5.0, atol=0.6)
    with pytest.raises(ValueError, match="key"):
        res.smoothed_trend("coulomb_z")


def test_unflushed_batch_matches_unflushed_stream(xy_labels, xy_nominal, xy_baseline):
    t = np.arange(0.0, 1.005, 0.01)
    x = np.tile(xy_nominal, (t.size, 1))
    res = replay_monitor(t, x, xy_labels, baseline=xy_baseline, flush=False)
    mon = Monitor(xy_labels, baseline=xy_baseline)
    evaluated = [mon.update(ti, xi).evaluated for ti, xi in zip(t, x, strict=True)]
    assert res.t.size == sum(evaluated) == 10
