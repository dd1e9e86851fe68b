"""Desired trajectories q_d(t), dq_d(t), ddq_d(t) for the tasks of the paper and beyond.

Every trajectory is a frozen dataclass with ``n_dof`` and ``sample(t)`` returning
three arrays of shape (n_samples, n_dof) for times t of shape (n_samples,) [s]:
position [m or rad], velocity [m/s] and acceleration [m/s^2], analytic (no numerical
differentiation).

* :class:`Circle`: the circle at constant angular velocity of seed section 4.2,
  harmonic motion of the x and y slides.
* :class:`PointToPoint`: positioning moves between waypoints with a quintic
  (minimum-jerk) profile, zero velocity and acceleration at both ends, and a dwell.
* :class:`MultiSine`: a sum of sines per axis with Schroeder-like seeded phases, the
  standard persistently exciting signal for identification.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._types import FloatArray


def _times(t: FloatArray) -> FloatArray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        msg = f"t must have shape (n_samples,), got {t.shape}"
        raise ValueError(msg)
    return t


@dataclass(frozen=True, slots=True, kw_only=True)
class Circle:
    """x = cx + r cos(w t), y = cy + r sin(w t) (seed section 4.2).

    Parameters
    ----------
    radius : float
        Circle radius [m], default 0.2 (inside the 1 m x 1 m working area).
    angular_velocity : float
        w [rad/s], default pi (one circle per 2 s, 0.63 m/s peak slide speed).
    center : tuple of float
        (cx, cy) [m], default the table centre (0.5, 0.5).

    Examples
    --------
    >>> q, dq, ddq = Circle().sample(np.array([0.0, 0.5]))
    >>> q.round(3).tolist(), (dq.round(3) + 0.0).tolist()
    ([[0.7, 0.5], [0.5, 0.7]], [[0.0, 0.628], [-0.628, 0.0]])
    """

    radius: float = 0.2
    angular_velocity: float = math.pi
    center: tuple[float, float] = (0.5, 0.5)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            msg = f"radius must be > 0 [m], got {self.radius!r}"
            raise ValueError(msg)
        if not (math.isfinite(self.angular_velocity) and self.angular_velocity != 0):
            w = self.angular_velocity
            msg = f"angular_velocity must be finite and non-zero [rad/s], got {w!r}"
            raise ValueError(msg)
        if len(self.center) != 2:
            msg = f"center must be (cx, cy) [m], got {self.center!r}"
            raise ValueError(msg)

    @property
    def n_dof(self) -> int:
        """Two axes, x and y."""
        return 2

    def sample(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q_d, dq_d, ddq_d at times t, each (n_samples, 2)."""
        t = _times(t)
        w, r = self.angular_velocity, self.radius
        c, s = np.cos(w * t), np.sin(w * t)
        q = np.stack((self.center[0] + r * c, self.center[1] + r * s), axis=-1)
        dq = np.stack((-r * w * s, r * w * c), axis=-1)
        ddq = np.stack((-r * w * w * c, -r * w * w * s), axis=-1)
        return q, dq, ddq


@dataclass(frozen=True, slots=True, kw_only=True)
class PointToPoint:
    """Cyclic positioning moves through `waypoints` with a quintic profile.

    Each move of `move_time` [s] follows s(u) = 10u^3 - 15u^4 + 6u^5 (u = elapsed /
    move_time), then the axes dwell for `dwell_time` [s]; after the last waypoint the
    cycle returns to the first.

    Examples
    --------
    >>> p = PointToPoint(waypoints=((0.0,), (0.1,)), move_time=1.0, dwell_time=0.5)
    >>> q, dq, _ = p.sample(np.array([0.0, 0.5, 1.2]))
    >>> q[:, 0].round(4).tolist(), dq[:, 0].round(4).tolist()
    ([0.0, 0.05, 0.1], [0.0, 0.1875, 0.0])
    """

    waypoints: tuple[tuple[float, ...], ...] = ((0.3, 0.3), (0.7, 0.6), (0.4, 0.7))
    move_time: float = 1.0
    dwell_time: float = 0.3

    def __post_init__(self) -> None:
        pts = np.asarray(self.waypoints, dtype=float)
        if pts.ndim != 2 or pts.shape[0] < 2 or not np.all(np.isfinite(pts)):
            msg = f"waypoints must be >= 2 finite points of equal length, got {self.waypoints!r}"
            raise ValueError(msg)
        if not (self.move_time > 0 and self.dwell_time >= 0):
            msg = (
                "move_time must be > 0 and dwell_time >= 0 [s], "
                f"got {self.move_time!r}, {self.dwell_time!r}"
            )
            raise ValueError(msg)

    @property
    def n_dof(self) -> int:
        """Length of a waypoint."""
        return len(self.waypoints[0])

    def sample(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q_d, dq_d, ddq_d at times t, each (n_samples, n_dof)."""
        t = _times(t)
        pts = np.asarray(self.waypoints, dtype=float)
        n_moves = pts.shape[0]
        seg = self.move_time + self.dwell_time
        k = np.floor(t / seg).astype(np.int64)
        start = pts[k % n_moves]
        step = pts[(k + 1) % n_moves] - start
        u = np.clip((t - k * seg) / self.move_time, 0.0, 1.0)[:, None]
        s = u**3 * (10 - 15 * u + 6 * u * u)
        ds = 30 * u**2 * (1 - u) ** 2 / self.move_time
        dds = 60 * u * (1 - u) * (1 - 2 * u) / self.move_time**2
        return start + s * step, ds * step, dds * step


@dataclass(frozen=True, slots=True, kw_only=True)
class MultiSine:
    """q_d = center + sum_k a_k sin(2 pi f_k t + phi_k) per axis, with seeded phases.

    Parameters
    ----------
    amplitude : tuple of float
        Total amplitude per axis [m]; split equally over the frequencies.
    frequencies : tuple of float
        f_k [Hz], shared by all axes.
    center : tuple of float
        Mean position per axis [m].
    seed : int
        Seed of the random phases (different per axis).

    Examples
    --------
    >>> m = MultiSine(amplitude=(0.1,), center=(0.5,), frequencies=(0.5, 1.3), seed=1)
    >>> q, dq, ddq = m.sample(np.linspace(0, 2, 5))
    >>> q.shape, bool(np.all(np.abs(q - 0.5) <= 0.1))
    ((5, 1), True)
    """

    amplitude: tuple[float, ...] = (0.15, 0.15)
    frequencies: tuple[float, ...] = (0.2, 0.45, 0.7, 1.1)
    center: tuple[float, ...] = (0.5, 0.5)
    seed: int = 0

    def __post_init__(self) -> None:
        if len(self.amplitude) != len(self.center) or not self.amplitude:
            msg = (
                "amplitude and center need one value per axis, "
                f"got {self.amplitude!r}, {self.center!r}"
            )
            raise ValueError(msg)
        if not self.frequencies or any(not (f > 0 and math.isfinite(f)) for f in self.frequencies):
            msg = f"frequencies must be > 0 [Hz], got {self.frequencies!r}"
            raise ValueError(msg)

    @property
    def n_dof(self) -> int:
        """Number of axes."""
        return len(self.amplitude)

    def sample(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q_d, dq_d, ddq_d at times t, each (n_samples, n_dof)."""
        t = _times(t)
        rng = np.random.default_rng(self.seed)
        freq = np.asarray(self.frequencies, dtype=float)
        phase = rng.uniform(0.0, 2.0 * np.pi, size=(self.n_dof, freq.size))
        amp = np.asarray(self.amplitude, dtype=float)[:, None] / freq.size
        w = 2.0 * np.pi * freq
        arg = t[:, None, None] * w[None, None, :] + phase[None]
        q = np.asarray(self.center)[None] + np.sum(amp * np.sin(arg), axis=-1)
        dq = np.sum(amp * w * np.cos(arg), axis=-1)
        ddq = -np.sum(amp * w * w * np.sin(arg), axis=-1)
        return q, dq, ddq
