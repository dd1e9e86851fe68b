"""False-alarm calibration: on healthy autocorrelated estimates the measured rate of
false alarms is at or below the stated 'one per N hours'."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from monitor.baseline import fit_baseline
from monitor.cusum import Cusum, design_cusum
from monitor.reference import fit_reference
from monitor.replay import replay, replay_monitor
from monitor.settings import MonitorSettings

PERIOD = 0.1  # monitored sample period [s]


def _healthy(rng: np.random.Generator, n: int, phi: float, block: int) -> np.ndarray:
    """AR(1) with coefficient phi per monitored sample; block > 1 averages a finer AR(1)
    (as the monitor's bins do with 100 Hz estimates), which is no longer AR(1)."""
    fine = lfilter([1.0], [1.0, -phi ** (1.0 / block)], rng.normal(size=n * block))
    return fine.reshape(n, block).mean(axis=1)


@pytest.mark.slow
@pytest.mark.parametrize(("phi", "block"), [(0.0, 1), (0.95, 1), (0.9, 10)])
def test_measured_false_alarm_rate_is_at_most_the_stated_one(phi, block):
    stated_hours = 0.5  # one false alarm per half hour: enough alarms to count
    n_base, n_run, seeds = 3000, 36000 * 2, 6  # 5 min baseline, 2 h monitored, 6 seeds
    alarms = 0
    for seed in range(seeds):
        rng = np.random.default_rng(1000 + seed)
        x = _healthy(rng, n_base + n_run, phi, block)
        ref = fit_reference(x[:n_base], max_order=5)
        design = design_cusum(ref, min_change=ref.long_run_std, sample_period=PERIOD,
                              false_alarm_hours=stated_hours, confidence=0.9)
        det = Cusum(drift=design.drift, threshold=design.threshold, reference=ref)
        alarms += sum(s.alarm for s in replay(det, x[n_base:]))
    hours = seeds * n_run * PERIOD / 3600.0
    # measured over 12 h: phi 0: 13 alarms (1.1/h); 0.95 and 0.9 binned: 0 (0.9: 0), against
    # a stated 2/h. The plug-in design (confidence None) measures 1.9-2.3/h on the same
    # series: without the baseline-uncertainty bounds the stated rate is not kept.
    assert alarms / hours <= 1.0 / stated_hours


@pytest.mark.slow
def test_monitor_false_alarm_rate_over_its_channels(make_estimates):
    stated_hours = 0.25  # for the whole monitor (3 channels share it)
    labels = ["coulomb_x", "viscous_x", "periodic_sin_x", "periodic_cos_x"]
    nominal = np.array([5.0, 15.0, 0.6, 0.8])
    settings = MonitorSettings(sample_period=None, false_alarm_hours=stated_hours)
    t_base = np.arange(0.0, 600.0, PERIOD)
    t_run = np.arange(0.0, 7200.0, PERIOD)
    alarms, hours = 0, 0.0
    for seed in range(3):
        rng = np.random.default_rng(2000 + seed)
        base = fit_baseline(t_base, make_estimates(rng, t_base, np.tile(nominal, (t_base.size, 1)),
                                                   tau_noise=1.0), labels, settings=settings)
        theta = make_estimates(rng, t_run, np.tile(nominal, (t_run.size, 1)), tau_noise=1.0)
        res = replay_monitor(t_run, theta, labels, settings=settings, baseline=base)
        # count detections, not alarms: repeated detections of one fault update one alarm
        alarms += sum(a.n_detections for a in res.alarms)
        hours += t_run[-1] / 3600.0
    # measured: no detection in 6 h against a stated 4/h (the 10-minute baselines are
    # short for tau = 1 s, so the guaranteed design is conservative here)
    assert alarms / hours <= 1.0 / stated_hours
