"""Monitor objects cross process boundaries (campaign and analysis workers): pickling."""

from __future__ import annotations

import pickle

import numpy as np

from monitor import CauseTable, MonitorSettings, fit_baseline
from monitor.alarm import _example_alarm


def test_settings_tables_alarms_and_baselines_pickle_exactly() -> None:
    settings = MonitorSettings(min_change_abs={"periodic": 0.2}, limits={"coulomb_x": 10.0})
    assert pickle.loads(pickle.dumps(settings)) == settings
    table = CauseTable.default()
    assert pickle.loads(pickle.dumps(table)).to_dict() == table.to_dict()
    alarm = _example_alarm()
    assert pickle.loads(pickle.dumps(alarm)).to_dict() == alarm.to_dict()
    rng = np.random.default_rng(0)
    t = np.arange(3000) * 0.1
    x = (5 + 0.05 * rng.standard_normal(3000))[:, None]
    base = fit_baseline(t, x, ["coulomb_x"], settings=MonitorSettings(parameters=("coulomb",)))
    assert pickle.loads(pickle.dumps(base)).to_dict() == base.to_dict()
