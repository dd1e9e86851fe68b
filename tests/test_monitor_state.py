"""Saved monitor state: exact JSON round trip, resume equals the uninterrupted run,
refusal of foreign, broken or incompatible states."""

from __future__ import annotations

import json

import numpy as np
import pytest

from monitor import STATE_VERSION, Monitor, MonitorSettings


@pytest.fixture(scope="module")
def faulty_run():
    """60 s at 100 Hz of two axes: coulomb_x steps at 25 s, viscous_y ramps from 30 s,
    coulomb_y unexcited from 40 s to 42 s, a few NaNs."""
    from conftest import AXIS_NOMINAL, estimate_series

    rng = np.random.default_rng(12)
    t = np.arange(0.0, 60.0, 0.01)
    truth = np.tile(np.tile(np.array(AXIS_NOMINAL), 2), (t.size, 1))
    truth[t >= 25.0, 1] *= 1.3
    truth[:, 9] *= 1.0 + 0.02 * np.maximum(t - 30.0, 0.0)
    x = estimate_series(rng, t, truth)
    exc = np.ones_like(x)
    exc[(t >= 40.0) & (t < 42.0), 7] = 0.0
    x[[1234, 4321], 3] = np.nan
    return t, x, exc


def _run(mon: Monitor, t, x, exc, split: int | None = None) -> Monitor:
    with pytest.warns(RuntimeWarning, match="non-finite"):
        for i in range(t.size):
            if i == split:
                mon = Monitor.from_json(mon.to_json())
            mon.update(t[i], x[i], excitation=exc[i])
    mon.flush()
    return mon


@pytest.mark.slow
@pytest.mark.parametrize("split", [2550, 3333, 5000])  # in a bin, mid-alarm, mid-ramp
def test_resume_equals_uninterrupted(xy_labels, xy_baseline, faulty_run, split):
    t, x, exc = faulty_run
    straight = _run(Monitor(xy_labels, baseline=xy_baseline), t, x, exc)
    resumed = _run(Monitor(xy_labels, baseline=xy_baseline), t, x, exc, split=split)
    assert [a.kind for a in straight.alarms] == ["break", "wear"]
    assert resumed.alarms == straight.alarms  # exact equality, floats included
    assert resumed.health() == straight.health()
    assert resumed.to_json() == straight.to_json()


@pytest.mark.slow
def test_resume_during_the_automatic_baseline(make_estimates):
    labels = ["coulomb_x", "viscous_x"]
    t = np.arange(0.0, 90.0, 0.01)
    truth = np.tile([5.0, 15.0], (t.size, 1))
    truth[t >= 75.0, 0] *= 1.4
    x = make_estimates(np.random.default_rng(2), t, truth, tau_noise=0.3, tau_response=0.3)
    settings = MonitorSettings(parameters=("coulomb", "viscous"), baseline_duration=60.0)
    a = Monitor(labels, settings=settings)
    b = Monitor(labels, settings=settings)
    for i in range(t.size):
        if i == 3000:
            b = Monitor.from_json(b.to_json())
        a.update(t[i], x[i])
        b.update(t[i], x[i])
    assert a.alarms and a.alarms == b.alarms and a.to_json() == b.to_json()


def test_json_round_trip_is_exact(xy_labels, xy_baseline, xy_nominal):
    mon = Monitor(xy_labels, baseline=xy_baseline)
    for i in range(250):
        mon.update(0.01 * i, xy_nominal * (1.0 + 1e-3 * np.sin(i)))
    text = mon.to_json()
    assert json.loads(text)["version"] == STATE_VERSION
    assert Monitor.from_json(text).to_json() == text


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: "{not json", "not valid JSON"),
        (lambda d: json.dumps([1, 2]), "monitor state"),
        (lambda d: json.dumps({**d, "format": "other"}), "monitor state"),
        (lambda d: json.dumps({**d, "version": STATE_VERSION + 1}), "version 3 is not supported"),
        (lambda d: json.dumps({k: v for k, v in d.items() if k != "runs"}), "malformed"),
        (lambda d: json.dumps({**d, "runs": d["runs"][:1]}), "does not match"),
        (lambda d: json.dumps({**d, "settings": {**d["settings"], "bogus": 1}}), "bogus"),
    ],
)
def test_bad_states_are_refused(xy_labels, xy_baseline, mutate, match):
    d = Monitor(xy_labels, baseline=xy_baseline).to_dict()
    with pytest.raises(ValueError, match=match):
        Monitor.from_json(mutate(d))
