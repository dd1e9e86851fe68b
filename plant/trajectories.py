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
* :class:`VaryingCircle`: the circle with an angular speed that swings slowly, so the
  slides sweep a range of speeds (as a contouring machine does with its feed rate).
* :class:`Mixed`: a cycle of segments of other trajectories, blended so that
  position, velocity and acceleration stay continuous.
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


@dataclass(frozen=True, slots=True, kw_only=True)
class VaryingCircle:
    """A circle whose angular speed swings: w(t) = w0 + dw sin(2 pi t / T).

    The angle is phi(t) = w0 t + (dw T / 2 pi) (1 - cos(2 pi t / T)), and
    x = cx + r cos(phi), y = cy + r sin(phi); so
    dq = r phi' (-sin phi, cos phi) and ddq = r phi'' (-sin phi, cos phi) - r phi'^2
    (cos phi, sin phi), analytic.

    Parameters
    ----------
    radius : float
        Circle radius [m], default 0.2.
    angular_velocity : float
        Mean angular speed w0 [rad/s], default pi (as :class:`Circle`).
    swing : float
        Amplitude dw of the speed swing [rad/s], default pi / 2 (the speed swings
        between 0.5 and 1.5 times the mean); |swing| < |angular_velocity| keeps the
        direction of travel, a larger swing reverses it.
    swing_period : float
        Period T of the swing [s], default 20 (slow against the 2 s turn).
    center : tuple of float
        (cx, cy) [m], default the table centre (0.5, 0.5).

    Examples
    --------
    >>> c = VaryingCircle(swing_period=8.0)
    >>> _, dq, _ = c.sample(np.array([0.0, 2.0, 6.0]))    # w = pi, 1.5 pi, 0.5 pi
    >>> (np.hypot(dq[:, 0], dq[:, 1]) / 0.2 / np.pi).round(6).tolist()
    [1.0, 1.5, 0.5]
    """

    radius: float = 0.2
    angular_velocity: float = math.pi
    swing: float = 0.5 * math.pi
    swing_period: float = 20.0
    center: tuple[float, float] = (0.5, 0.5)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            msg = f"radius must be > 0 [m], got {self.radius!r}"
            raise ValueError(msg)
        if not (math.isfinite(self.angular_velocity) and math.isfinite(self.swing)):
            msg = (
                "angular_velocity and swing must be finite [rad/s], "
                f"got {self.angular_velocity!r}, {self.swing!r}"
            )
            raise ValueError(msg)
        if self.angular_velocity == 0 and self.swing == 0:
            msg = "angular_velocity and swing are both 0: the circle would not move"
            raise ValueError(msg)
        if not (math.isfinite(self.swing_period) and self.swing_period > 0):
            msg = f"swing_period must be > 0 [s], got {self.swing_period!r}"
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
        r, w0, dw = self.radius, self.angular_velocity, self.swing
        nu = 2.0 * math.pi / self.swing_period
        phi = w0 * t + dw / nu * (1.0 - np.cos(nu * t))
        dphi = w0 + dw * np.sin(nu * t)
        ddphi = dw * nu * np.cos(nu * t)
        c, s = np.cos(phi), np.sin(phi)
        q = np.stack((self.center[0] + r * c, self.center[1] + r * s), axis=-1)
        dq = np.stack((-r * dphi * s, r * dphi * c), axis=-1)
        ddq = np.stack((-r * ddphi * s - r * dphi**2 * c, r * ddphi * c - r * dphi**2 * s), axis=-1)
        return q, dq, ddq


def _default_segments() -> tuple[tuple[object, float], ...]:
    return (
        (Circle(), 12.0),
        (PointToPoint(), 8.0),
        (MultiSine(), 12.0),
    )


@dataclass(frozen=True, slots=True, kw_only=True)
class Mixed:
    """A cycle of trajectory segments (trajectory, duration [s]), blended continuously.

    Segment k runs on its own clock, tau = t - T_k (T_k its start within the cycle),
    for its duration; after the last segment the cycle starts again with the first.
    Over the first `blend_time` of each segment the previous segment (continued on
    its clock) hands over with the quintic weight s(u) = 10u^3 - 15u^4 + 6u^5,
    u = (t - T_k) / blend_time:

        q = q_a + s (q_b - q_a)
        dq = dq_a + s (dq_b - dq_a) + s' (q_b - q_a)
        ddq = ddq_a + s (ddq_b - ddq_a) + 2 s' (dq_b - dq_a) + s'' (q_b - q_a)

    s, s', s'' are 0, 0, 0 at u = 0 and 1, 0, 0 at u = 1, so q, dq and ddq are
    continuous. The segments must have the same number of axes.

    Parameters
    ----------
    segments : tuple of (trajectory, float)
        The trajectories and their durations [s] (each > blend_time); default a
        12 s circle, 8 s of point-to-point moves and 12 s of multi-sine.
    blend_time : float
        Length of each hand-over [s], default 1.

    Examples
    --------
    >>> m = Mixed(segments=((Circle(), 4.0), (PointToPoint(), 4.0)), blend_time=1.0)
    >>> q, dq, _ = m.sample(np.array([2.0, 5.0, 7.0]))
    >>> bool(np.allclose(q[0], Circle().sample(np.array([2.0]))[0][0]))
    True
    >>> bool(np.allclose(q[1], PointToPoint().sample(np.array([1.0]))[0][0]))  # own clock
    True
    >>> m.cycle_time
    8.0
    """

    segments: tuple[tuple[object, float], ...] = ()
    blend_time: float = 1.0

    def __post_init__(self) -> None:
        if not self.segments:
            object.__setattr__(self, "segments", _default_segments())
        if not (math.isfinite(self.blend_time) and self.blend_time > 0):
            msg = f"blend_time must be > 0 [s], got {self.blend_time!r}"
            raise ValueError(msg)
        n_dof = None
        for i, item in enumerate(self.segments):
            if not (isinstance(item, tuple) and len(item) == 2):
                msg = f"segments[{i}] must be (trajectory, duration), got {item!r}"
                raise ValueError(msg)
            traj, duration = item
            if not (hasattr(traj, "sample") and hasattr(traj, "n_dof")):
                msg = f"segments[{i}] needs a trajectory with n_dof and sample(t), got {traj!r}"
                raise ValueError(msg)
            if not (isinstance(duration, int | float) and duration > self.blend_time):
                msg = (
                    f"segments[{i}] duration must be > blend_time = {self.blend_time} [s], "
                    f"got {duration!r}"
                )
                raise ValueError(msg)
            if n_dof is None:
                n_dof = traj.n_dof
            elif traj.n_dof != n_dof:
                msg = f"segments[{i}] has {traj.n_dof} axes, segments[0] {n_dof}"
                raise ValueError(msg)

    @property
    def n_dof(self) -> int:
        """Number of axes (that of the segments)."""
        return int(self.segments[0][0].n_dof)  # type: ignore[attr-defined]

    @property
    def cycle_time(self) -> float:
        """Length of one cycle through all segments [s]."""
        return float(sum(d for _, d in self.segments))

    def segment_at(self, t: FloatArray) -> FloatArray:
        """Index of the segment running at each time t (blends count to the new one)."""
        t = _times(t)
        starts = np.cumsum([0.0] + [float(d) for _, d in self.segments])
        return np.searchsorted(starts, np.mod(t, self.cycle_time), side="right") - 1

    def sample(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q_d, dq_d, ddq_d at times t, each (n_samples, n_dof)."""
        t = _times(t)
        durations = np.array([float(d) for _, d in self.segments])
        starts = np.concatenate(([0.0], np.cumsum(durations)[:-1]))
        cycle = float(durations.sum())
        n_seg = durations.size
        cycle_start = np.floor(t / cycle) * cycle
        k = np.clip(self.segment_at(t), 0, n_seg - 1)
        t_k = cycle_start + starts[k]  # absolute start of the running segment
        out = [np.empty((t.size, self.n_dof)) for _ in range(3)]
        for i, (traj, _) in enumerate(self.segments):
            idx = np.flatnonzero(k == i)
            if idx.size:
                for arr, part in zip(out, traj.sample(t[idx] - t_k[idx]), strict=True):  # type: ignore[attr-defined]
                    arr[idx] = part
        u = (t - t_k) / self.blend_time
        blending = u < 1.0
        if np.any(blending):
            b = np.flatnonzero(blending)
            prev = (k[b] - 1) % n_seg
            # the previous segment started durations[prev] before this one
            t_prev = t_k[b] - durations[prev]
            qa, dqa, ddqa = (np.empty((b.size, self.n_dof)) for _ in range(3))
            for i, (traj, _) in enumerate(self.segments):
                sel = np.flatnonzero(prev == i)
                if sel.size:
                    parts = traj.sample(t[b][sel] - t_prev[sel])  # type: ignore[attr-defined]
                    qa[sel], dqa[sel], ddqa[sel] = parts
            ub = u[b][:, None]
            s = ub**3 * (10 - 15 * ub + 6 * ub * ub)
            ds = 30 * ub**2 * (1 - ub) ** 2 / self.blend_time
            dds = 60 * ub * (1 - ub) * (1 - 2 * ub) / self.blend_time**2
            qb, dqb, ddqb = out[0][b], out[1][b], out[2][b]
            out[0][b] = qa + s * (qb - qa)
            out[1][b] = dqa + s * (dqb - dqa) + ds * (qb - qa)
            out[2][b] = ddqa + s * (ddqb - ddqa) + 2 * ds * (dqb - dqa) + dds * (qb - qa)
        return out[0], out[1], out[2]
