"""Remaining useful life from level, slope and the slope's standard deviation."""

from __future__ import annotations

import math

import pytest

from monitor.rul import RemainingLife, remaining_useful_life


def test_hand_computed_interval():
    r = remaining_useful_life(5.0, 0.01, 0.002, 7.5, confidence=0.95)
    z = 1.959963984540054
    assert r.value == pytest.approx(250.0, rel=1e-12)
    assert r.low == pytest.approx(2.5 / (0.01 + z * 0.002), rel=1e-12)
    assert r.high == pytest.approx(2.5 / (0.01 - z * 0.002), rel=1e-12)


def test_downward_wear_toward_a_lower_limit():
    r = remaining_useful_life(15.0, -0.05, 0.01, 10.0, direction=-1)
    assert r.value == pytest.approx(100.0) and r.low < 100.0 < r.high


def test_unbounded_when_the_slope_may_not_reach_the_limit():
    r = remaining_useful_life(5.0, 0.01, 0.01, 7.5)
    assert r.value == pytest.approx(250.0) and math.isinf(r.high)
    assert RemainingLife.from_dict(r.to_dict()) == r and r.to_dict()["high"] is None


def test_already_beyond_the_limit():
    assert remaining_useful_life(8.0, 0.01, 0.0, 7.5, direction=1).value == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"slope_std": -1.0}, "slope_std"), ({"confidence": 0.0}, "confidence"),
     ({"direction": 2}, "direction"), ({"level": math.nan}, "level")],
)
def test_invalid_arguments(kwargs, match):
    args = {"level": 1.0, "slope": 0.1, "slope_std": 0.01, "limit": 2.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        remaining_useful_life(args.pop("level"), args.pop("slope"), args.pop("slope_std"),
                              args.pop("limit"), **args)
