"""Alarm and Health dataclasses: frozen, JSON-ready dicts with the documented keys."""

from __future__ import annotations

import dataclasses
import json

import pytest

from monitor.alarm import Alarm, AlarmStatus, _example_alarm
from monitor.classify import FaultKind
from monitor.health import Health, HealthStatus, ParameterHealth, axis_health


def _param(kind: FaultKind, alarm_id: str | None = None) -> ParameterHealth:
    return ParameterHealth(parameter="coulomb", kind=kind, ready=True, value=5.0, level=5.0,
                           slope=0.0, slope_std=0.01, excitation=0.9, baseline=5.0,
                           alarm_id=alarm_id)


def test_alarm_is_frozen_and_round_trips_through_json():
    alarm = _example_alarm()
    with pytest.raises(dataclasses.FrozenInstanceError):
        alarm.kind = FaultKind.WEAR  # type: ignore[misc]
    d = json.loads(json.dumps(alarm.to_dict(), allow_nan=False))
    for key in ("axis", "parameter", "kind", "onset", "magnitude", "part", "causes",
                "value_before", "value_after", "relative_change", "excitation", "settings",
                "remaining_life", "status"):
        assert key in d
    assert Alarm.from_dict(d) == alarm


def test_lifecycle_states_and_non_finite_values():
    alarm = dataclasses.replace(_example_alarm(), status=AlarmStatus.CLEARED, cleared_at=12.0,
                                trend_slope=float("nan"))
    assert not alarm.active and alarm.to_dict()["trend_slope"] is None
    with pytest.raises(ValueError, match="direction"):
        dataclasses.replace(alarm, direction="left")


def test_health_status_priority_and_dict_shape():
    wear = dataclasses.replace(_example_alarm(), id="viscous_x-up-2", parameter="viscous",
                               kind=FaultKind.WEAR)
    healthy = axis_health("y", (_param(FaultKind.NONE),), (wear,))
    assert healthy.status is HealthStatus.HEALTHY
    x = axis_health("x", (_param(FaultKind.WEAR, wear.id),), (wear,))
    assert x.status is HealthStatus.WEAR and x.open_alarms == (wear.id,)
    both = axis_health("x", (_param(FaultKind.BREAK),), (wear, _example_alarm()))
    assert both.status is HealthStatus.BREAK
    # the latest sample unexcited: a short stretch keeps the trusted status
    starved = dataclasses.replace(_param(FaultKind.INSUFFICIENT_EXCITATION), t_trusted=2.0,
                                  not_excited_since=2.5, stale_after=1.5)
    short = axis_health("y", (starved,), (), t=3.0)
    assert short.status is HealthStatus.HEALTHY and not short.stale
    assert short.not_excited == {"coulomb": 2.5} and short.t_trusted == 2.0
    long = axis_health("y", (starved,), (), t=3.6)   # 1.6 s > 1.5 s since trusted
    assert long.status is HealthStatus.NOT_EXCITED and long.stale
    assert "coulomb since t = 2.5 s" in long.reason
    unready = dataclasses.replace(_param(FaultKind.NONE), ready=False, baseline_needed=4.0,
                                  reason="a reference needs at least 20 baseline samples")
    nb = axis_health("y", (starved, unready), (), t=3.6)
    assert nb.status is HealthStatus.NOT_ENOUGH_BASELINE and nb.baseline_needed == 4.0
    assert "20 baseline samples" in nb.reason and not nb.ready
    assert "insufficient_excitation" not in {str(s) for s in HealthStatus}
    d = json.loads(json.dumps(Health(t=3.0, axes=(x, healthy), alarms=(wear,)).to_dict()))
    assert d["health"]["x"]["status"] == "wear" and d["health"]["y"]["status"] == "healthy"
    assert d["alarms"][0]["kind"] == "wear" and d["alarms"][0]["axis"] == "x"
    assert set(d["health"]["x"]["parameters"]) == {"coulomb"}
    for key in ("t_trusted", "stale", "stale_after", "not_excited", "baseline_needed",
                "reason", "open_alarms", "ready"):
        assert key in d["health"]["x"], key
    assert d["health"]["x"]["parameters"]["coulomb"]["status"] == "wear"


def test_side_effects_round_trip_and_are_checked():
    import pickle

    alarm = _example_alarm()
    d = json.loads(json.dumps(alarm.to_dict(), allow_nan=False))
    assert d["side_effects"] == [{"parameter": "viscous", "kind": "wear", "direction": "down",
                                  "magnitude": -0.4, "detected_at": 9.0}]
    assert Alarm.from_dict(d) == alarm and pickle.loads(pickle.dumps(alarm)) == alarm
    old = {k: v for k, v in d.items() if k not in ("side_effects", "magnitude_interval")}
    assert Alarm.from_dict(old).side_effects == ()      # a dict of an older torquewatch
    with pytest.raises(ValueError, match=r"side_effects\[0\].*detected_at"):
        dataclasses.replace(alarm, side_effects=({"parameter": "viscous", "kind": "wear",
                                                  "direction": "down", "magnitude": 1.0},))
