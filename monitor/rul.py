"""Remaining useful life: time until the trend reaches a limit of the parameter.

With the level L [unit] now, the slope beta [unit/s] and its std s_beta, and a limit
L_max in the direction of the change (d = L_max - L),

    RUL = d / beta                      (inf if the trend moves away from the limit),

and the interval at confidence c uses the slope bounds beta +- z s_beta
(z = Phi^-1((1 + c)/2)): RUL_low = d / (beta + z s_beta sign(d)),
RUL_high = d / (beta - z s_beta sign(d)), inf when that bound does not reach the
limit. A level already beyond the limit gives 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.stats import norm

from . import _validate as v


@dataclass(frozen=True, slots=True, kw_only=True)
class RemainingLife:
    """Remaining useful life and its interval [s] (inf: the limit is not approached).

    Examples
    --------
    >>> RemainingLife(value=10.0, low=8.0, high=math.inf, limit=2.0).to_dict()
    {'value': 10.0, 'low': 8.0, 'high': None, 'limit': 2.0}
    """

    value: float
    low: float
    high: float
    limit: float

    def to_dict(self) -> dict[str, float | None]:
        """JSON-ready dict; an infinite time is None."""
        return {k: (None if math.isinf(x) else x) for k, x in (
            ("value", self.value), ("low", self.low), ("high", self.high), ("limit", self.limit))}

    @classmethod
    def from_dict(cls, d: dict) -> RemainingLife:
        """Inverse of :meth:`to_dict`."""
        return cls(**{k: (math.inf if d[k] is None else float(d[k])) for k in (
            "value", "low", "high", "limit")})


def remaining_useful_life(
    level: float,
    slope: float,
    slope_std: float,
    limit: float,
    *,
    confidence: float = 0.95,
    direction: int = 0,
) -> RemainingLife:
    """Time [s] until level + slope * t reaches `limit`, with an interval.

    Parameters
    ----------
    level : float
        Current level [parameter unit].
    slope : float
        [parameter unit / s].
    slope_std : float
        Standard deviation of the slope, >= 0.
    limit : float
        The parameter's limit [parameter unit].
    confidence : float
        Interval level.
    direction : int
        +1 for an upper limit, -1 for a lower one (a level already past it gives 0);
        0 infers it from the side of the limit.

    Examples
    --------
    >>> r = remaining_useful_life(1.0, 0.01, 0.002, 2.0)
    >>> round(r.value), round(r.low), round(r.high)
    (100, 72, 164)
    >>> remaining_useful_life(1.0, -0.01, 0.002, 2.0).value
    inf
    >>> remaining_useful_life(2.5, 0.01, 0.002, 2.0, direction=1).value
    0.0
    """
    level = v.as_float(level, "level")
    slope = v.as_float(slope, "slope")
    slope_std = v.non_negative(slope_std, "slope_std", "[parameter unit / s]")
    limit = v.as_float(limit, "limit")
    confidence = v.open_unit(confidence, "confidence")
    if direction not in (-1, 0, 1):
        msg = f"direction must be -1, 0 or 1, got {direction!r}"
        raise ValueError(msg)
    d = limit - level
    if d == 0.0 or d * direction < 0.0:
        return RemainingLife(value=0.0, low=0.0, high=0.0, limit=limit)
    sign = 1.0 if d > 0 else -1.0
    z = float(norm.ppf(0.5 + confidence / 2.0))

    def time_at(rate: float) -> float:
        # a rate that does not move toward the limit never reaches it
        return d / rate if rate * sign > 0.0 else math.inf

    return RemainingLife(
        value=time_at(slope),
        low=time_at(slope + sign * z * slope_std),
        high=time_at(slope - sign * z * slope_std),
        limit=limit,
    )
