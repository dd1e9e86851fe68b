"""A step inside a stretch of estimates that are not compared (motion the baseline never
held) is dated by those estimates (monitor.classify.date_step_in_gap)."""

from __future__ import annotations

import numpy as np
import pytest

from monitor import Monitor, MonitorSettings, replay_monitor
from monitor.classify import date_step_in_gap

LABELS = ["coulomb_x"]
#: The stretch not compared [s] and the bias its motion gives the estimates [N].
GAP = (100.0, 140.0)
GAP_BIAS = 0.3


def _run(seed: int, t_break: float, *, bias: float = GAP_BIAS, end: float = 200.0,
         wear: bool = False):
    """One estimate per 0.5 s: Coulomb 5 N, +1 N from t_break (or, with `wear`, rising
    by 0.03 N/s from it); inside GAP not compared, biased by `bias` and noisier (weaker
    excitation)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.25, end, 0.5)
    inside = (t > GAP[0]) & (t < GAP[1])
    noise = rng.normal(0.0, 0.05, t.size) * np.where(inside, 3.0, 1.0)
    change = 0.03 * np.maximum(t - t_break, 0.0) if wear else 1.0 * (t >= t_break)
    theta = (5.0 + change + np.where(inside, bias, 0.0) + noise)[:, None]
    var = np.where(inside, 9.0, 1.0)[:, None] * 0.05 ** 2
    return t, theta, var, ~inside[:, None]


def _settings() -> MonitorSettings:
    return MonitorSettings(parameters=("coulomb",), sample_period=None,
                           baseline_duration=60.0, motion_correction=False)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
@pytest.mark.parametrize("t_break", [106.1, 121.3, 134.6])
def test_a_break_inside_a_stretch_not_compared_is_dated_by_its_estimates(seed, t_break):
    t, theta, var, compared = _run(seed, t_break)
    res = replay_monitor(t, theta, LABELS, variance=var, settings=_settings(),
                         compared=compared)
    assert [(a.parameter, str(a.kind)) for a in res.alarms] == [("coulomb", "break")]
    a = res.alarms[0]
    # dated within a sample of the truth, the interval holding it and far narrower
    # than the 40-s stretch (measured: |error| <= 0.25 s, intervals of 0.5-1.0 s)
    assert abs(a.onset - t_break) <= 0.75
    assert a.onset_interval[0] <= t_break <= a.onset_interval[1]
    assert a.onset_interval[1] - a.onset_interval[0] <= 3.0
    assert a.onset_dated
    # the estimates of the stretch are not compared: health says so while in it
    assert not res.valid[(t > GAP[0]) & (t < GAP[1])].any()
    # without them the step can only be placed in the middle of the stretch
    blind = replay_monitor(t, theta, LABELS, excitation=compared.astype(float),
                           variance=var, settings=_settings())
    assert blind.alarms[0].onset == pytest.approx(0.5 * (GAP[0] + GAP[1]), abs=0.5)
    assert blind.alarms[0].onset_interval[1] - blind.alarms[0].onset_interval[0] > 35.0


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("n_handover", [1, 2])
def test_a_break_is_dated_in_the_stretch_across_compared_samples_of_a_hand_over(
        seed, n_handover, monkeypatch):
    """The estimates just after the stretch are compared, but their windows hold the
    hand-over of two motions: biased towards the old level, they put the compared
    samples' best step after themselves, where no set-aside sample lies (the case of
    a 60-s mix, its break in the multi-sine segment: dated at the circle's return,
    14.6 s late). The stretch is dated across them (monitor._book.DATING_REACH)."""
    import monitor._book as book

    t, theta, var, compared = _run(seed, 121.3)
    hand = (t > GAP[1]) & (t < GAP[1] + 0.5 * n_handover)
    theta[hand, 0] = 5.35
    var[hand, 0] = 0.05 ** 2
    compared[hand, 0] = True
    res = replay_monitor(t, theta, LABELS, variance=var, settings=_settings(),
                         compared=compared)
    assert [(a.parameter, str(a.kind)) for a in res.alarms] == [("coulomb", "break")]
    # measured: within 0.25 s of the truth, the interval holding it
    assert abs(res.alarms[0].onset - 121.3) <= 0.75
    assert res.alarms[0].onset_interval[0] <= 121.3 <= res.alarms[0].onset_interval[1]
    # without the reach the step is dated after the hand-over, 19 s late
    monkeypatch.setattr(book, "DATING_REACH", 0)
    res = replay_monitor(t, theta, LABELS, variance=var, settings=_settings(),
                         compared=compared)
    assert res.alarms[0].onset > GAP[1]


def test_the_stretch_tells_a_break_from_a_wear_that_the_compared_samples_cannot():
    """A break at 121.3 s in the 40-s stretch, and the recording ending 6 s after it:
    the compared samples alone fit step and ramp alike in 3 of 8 seeds (measured:
    `change`); the stretch's estimates fit the step far better. A wear from 110 s
    through the stretch stays a wear."""
    undecided = 0
    for seed in range(1, 9):
        t, theta, var, compared = _run(seed, 121.3, end=146.0)
        res = replay_monitor(t, theta, LABELS, variance=var, settings=_settings(),
                             compared=compared)
        assert [str(a.kind) for a in res.alarms] == ["break"], seed
        assert res.alarms[0].distinguishable
        assert abs(res.alarms[0].onset - 121.3) <= 0.75
        blind = replay_monitor(t, theta, LABELS, excitation=compared.astype(float),
                               variance=var, settings=_settings())
        undecided += str(blind.alarms[0].kind) == "change"
        t, theta, var, compared = _run(seed, 110.0, end=146.0, wear=True)
        res = replay_monitor(t, theta, LABELS, variance=var, settings=_settings(),
                             compared=compared)
        assert [str(a.kind) for a in res.alarms] == ["wear"], seed
    assert undecided >= 2


def test_a_wear_that_begins_inside_the_stretch_is_no_break_and_is_dated_there():
    """The ramp gets the step's freedom inside the stretch (its rise may begin at any
    set-aside sample): with the ramp only as the compared samples place it, a wear
    from 125 s read as a break in 3 of 8 seeds of a 146-s recording (measured)."""
    for seed in range(1, 9):
        t, theta, var, compared = _run(seed, 125.0, end=146.0, wear=True)
        res = replay_monitor(t, theta, LABELS, variance=var, settings=_settings(),
                             compared=compared)
        assert [str(a.kind) for a in res.alarms] == ["wear"], seed
        t, theta, var, compared = _run(seed, 125.0, end=160.0, wear=True)
        res = replay_monitor(t, theta, LABELS, variance=var, settings=_settings(),
                             compared=compared)
        assert [str(a.kind) for a in res.alarms] == ["wear"], seed
        # dated inside the stretch (measured 122-132 s; the compared samples alone
        # start it at the stretch's beginning, 100 s)
        a = res.alarms[0]
        assert abs(a.onset - 125.0) <= 8.0, seed
        assert a.onset_interval[0] <= 125.0 <= a.onset_interval[1]


def test_the_stream_dates_the_step_as_the_batch_does_and_keeps_it_across_a_restart():
    t, theta, var, compared = _run(7, 121.3)
    batch = replay_monitor(t, theta, LABELS, variance=var, settings=_settings(),
                           compared=compared)
    mon = Monitor(LABELS, settings=_settings())
    half = t.size // 2 + 7  # a restart inside the stretch: the set-aside samples persist
    for i in range(t.size):
        if i == half:
            mon = Monitor.from_json(mon.to_json())
        mon.update(t[i], theta[i], variance=var[i], compared=compared[i])
    mon.flush()
    trend = ("trend_level", "trend_slope", "trend_slope_std")  # a separate filter code

    def same(a):
        return {k: x for k, x in a.to_dict().items() if k not in trend}
    assert [same(a) for a in mon.alarms] == [same(a) for a in batch.alarms]
    assert abs(batch.alarms[0].onset - 121.3) <= 0.75


def test_an_old_state_without_set_aside_samples_loads():
    t, theta, var, compared = _run(3, 121.3)
    mon = Monitor(LABELS, settings=_settings())
    for i in range(250):
        mon.update(t[i], theta[i], variance=var[i], compared=compared[i])
    d = mon.to_dict()
    d.pop("aside")
    for r in d["runs"]:
        r.pop("aside")
    again = Monitor.from_dict(d)
    assert again.to_dict()["runs"][0]["aside"] == []


def test_dating_takes_a_common_bias_and_prefers_biases_under_half_the_step():
    t = np.arange(11.0, 30.0)
    wiggle = 0.05 * np.cos(3.0 * t)
    var = np.full(t.size, 0.01)
    # a common bias of a quarter of the step still dates the step between the samples
    for bias in (-0.25, 0.0, 0.25):
        x = 1.0 + bias + np.where(t >= 24.0, 1.0, 0.0) + wiggle
        onset, low, high, _, _ = date_step_in_gap(10.0, 30.0, t, x, var, 1.0, 2.0)
        assert onset == 23.5 and low >= 22.0 and high <= 25.0
    # all samples at the before level: the step is after them (not before, which a
    # free bias of a whole step would fit as well)
    x = 1.0 + wiggle[:5]
    onset = date_step_in_gap(10.0, 30.0, t[:5], x, var[:5], 1.0, 2.0).onset
    assert onset == pytest.approx(0.5 * (t[4] + 30.0))
    # ... at the after level: before them
    onset = date_step_in_gap(10.0, 30.0, t[:5], x + 1.0, var[:5], 1.0, 2.0).onset
    assert onset == pytest.approx(0.5 * (10.0 + t[0]))
    # a downward step, weighted: one wild, uncertain sample does not move the date
    x = 2.0 - np.where(t >= 17.0, 1.0, 0.0) + wiggle
    x[3], v = 9.0, var.copy()
    v[3] = 100.0
    assert date_step_in_gap(10.0, 30.0, t, x, v, 2.0, 1.0).onset == 16.5
    # nothing set aside in the gap, or no step: no dating
    assert date_step_in_gap(10.0, 11.0, t, x, var, 2.0, 1.0) is None
    assert date_step_in_gap(10.0, 30.0, t, x, var, 1.0, 1.0) is None


@pytest.mark.parametrize("aside", [True, False])
def test_health_says_not_compared_where_estimates_were_excited_but_set_aside(aside):
    """A recording that ends 30 s into a stretch of motion the baseline never held: the
    parameter has no trusted estimate for 30 s. Where its estimates there were excited
    but not compared (``compared`` False) health says so, "not compared ... outside the
    operating range", not "not excited"; where they were not excited, "not excited".
    The stream and the batch replay agree."""
    t, theta, var, compared = _run(5, 1e9, end=130.0)  # no change
    exc = np.ones_like(theta)
    if not aside:
        exc[~compared] = 0.0
        compared = np.ones_like(compared)
    settings = MonitorSettings(parameters=("coulomb",), sample_period=None,
                               baseline_duration=60.0, motion_correction=False,
                               stale_after=5.0)
    batch = replay_monitor(t, theta, LABELS, excitation=exc, variance=var,
                           settings=settings, compared=compared)
    mon = Monitor(LABELS, settings=settings)
    for i in range(t.size):
        mon.update(t[i], theta[i], excitation=exc[i], variance=var[i], compared=compared[i])
    for h in (batch.health, mon.health()):
        axis = h.axes[0]
        p = axis.to_dict()["parameters"]["coulomb"]
        assert str(axis.status) == "not_excited"
        assert p["not_excited_since"] == pytest.approx(100.25)
        assert p["outside_range"] is aside
        if aside:
            assert axis.reason == ("not compared (excited, but unlike the motion the "
                                   "baseline compared: outside its operating range, or at "
                                   "a phase of the cycle it did not compare): coulomb "
                                   "since t = 100.25 s")
        else:
            assert axis.reason == "not excited: coulomb since t = 100.25 s"


def test_a_compared_sample_inside_the_span_bounds_the_step_without_the_common_bias():
    """The values of a 90-s circle's viscous break at 50.2 s: the compared estimate at
    50.75 s is already at the new level (39.5, std 3); two set-aside estimates after it
    (38.0 and 58.1) would, sharing one bias, put the step between themselves. Unbiased,
    the compared one keeps it before 50.75 s."""
    t = np.array([50.75, 58.75, 59.75])
    x = np.array([39.5, 38.0, 58.1])
    var = np.array([3.0, 4.8, 5.0]) ** 2
    args = (49.75, 60.25, t, x, var, 22.6, 44.6)
    dated = date_step_in_gap(*args, unbiased=np.array([True, False, False]))
    assert dated.onset == pytest.approx(50.25)
    assert dated.onset_low == pytest.approx(49.75)
    assert date_step_in_gap(*args).onset == pytest.approx(59.25)
    # only unbiased samples inside: nothing to date with
    assert date_step_in_gap(49.75, 60.25, t[:1], x[:1], var[:1], 22.6, 44.6,
                            unbiased=np.array([True])) is None


def test_the_dating_span_holds_the_step_where_the_estimates_scatter_beyond_their_variances():
    """Set-aside estimates whose motion's bias varies from window to window scatter more
    than their own variances say (a mix's multi-sine stretch). The span of boundaries
    is then widened by s^2 = RSS / (n - 2), so that it holds the step as often as its
    confidence says, not only where the variances are right.

    Measured over these 200 seeds (noise std 0.4, stated 0.1): the 99 % span held the
    step in 151 (75.5 %) before the scale and in 195 (97.5 %) with it; with the stated
    variances right (std 0.4), in 196 (98 %) both ways, 3 samples wide (2 without the
    scale's floor of 1)."""
    t = np.arange(11.0, 30.0)
    for stated, least in ((0.01, 0.95), (0.16, 0.95)):
        held, onsets = 0, []
        for seed in range(200):
            rng = np.random.default_rng(seed)
            x = 0.3 + np.where(t >= 20.5, 2.0, 1.0) + rng.normal(0.0, 0.4, t.size)
            dated = date_step_in_gap(10.0, 30.0, t, x, np.full(t.size, stated), 1.0, 2.0)
            held += dated.onset_low <= 20.5 <= dated.onset_high
            onsets.append(dated.onset)
        assert held / 200 >= least
        assert np.median(np.abs(np.asarray(onsets) - 20.5)) == 0.0  # the best date is kept


def test_a_break_among_estimates_that_scatter_far_beyond_their_variances_is_not_dated():
    """Where the stretch's estimates scatter far more than their variances say (a mix's
    multi-sine windows: the motion's bias varies from window to window), they do not
    date the step: the alarm says so (``onset_dated`` False) and its interval is the
    whole stretch, which holds the break, instead of a narrow span beside it.

    Measured over 8 seeds x 3 break times, the stretch's estimates 40 times noisier
    than stated: 12 of 24 alarms not dated, every one with the interval [99.75,
    140.25] s; 20 times: 4 of 24; 3 and 10 times: none (dated, as with honest
    variances)."""
    undated = 0
    for seed in range(1, 9):
        for t_break in (106.1, 121.3, 134.6):
            t, theta, var, compared = _run(seed, t_break)
            inside = (t > GAP[0]) & (t < GAP[1])
            theta[inside, 0] += np.random.default_rng(100 + seed).normal(
                0.0, 0.05 * 40.0, inside.sum())
            res = replay_monitor(t, theta, LABELS, variance=var, settings=_settings(),
                                 compared=compared)
            assert [(a.parameter, str(a.kind)) for a in res.alarms] == [("coulomb", "break")]
            a = res.alarms[0]
            if not a.onset_dated:
                undated += 1
                assert a.onset_interval[0] <= GAP[0] and a.onset_interval[1] >= GAP[1]
                assert a.onset_interval[0] <= t_break <= a.onset_interval[1]
    assert undated >= 8
    # the flag survives the alarm's JSON form
    from monitor.alarm import Alarm

    d = a.to_dict()
    assert Alarm.from_dict(d).onset_dated == a.onset_dated
    assert Alarm.from_dict({k: v for k, v in d.items() if k != "onset_dated"}).onset_dated
