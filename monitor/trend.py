"""Local linear trend (level, slope) of one estimate series: filterpy Kalman filter and RTS.

State s = (level, slope) with slope in [parameter unit / s]; between samples dt [s]
apart (dt may vary):

    s_i = F s_{i-1} + w_i,    F = [[1, dt], [0, 1]],
    Q = q_l [[dt, 0], [0, 0]] + q_s [[dt^3/3, dt^2/2], [dt^2/2, dt]],
    x_i = H s_i + e_i,        H = [[1, 0]],   Var(e_i) = r w_i

with q_l the level random-walk density [unit^2/s], q_s the slope density
[unit^2/s^3], r the measurement variance [unit^2] and w_i the relative variance of
sample i (1 without variances). The filter starts diffuse, P_0 = 1e4 diag(r, r/T^2),
at the first sample's value.

The noise levels are estimated from a healthy baseline by Whittle's frequency-domain
likelihood (Whittle 1953). On a regular grid of period T the second difference of
the observations, d_i = x_i - 2 x_{i-1} + x_{i-2}, is stationary with spectral density

    f(w) = q_l T |1 - e^{iw}|^2 + q_s T^3 (2 + cos w) / 3 + r |1 - e^{iw}|^4,

and (q_l, q_s, r) minimize sum_j [log f(w_j) + I(w_j) / f(w_j)] over the Fourier
frequencies of the pooled baseline periodograms I. On a healthy baseline q_s comes out
near zero (the slope does not move); the trend then is a long-memory estimate of the
slope, which is what the health report shows. Wear alarms take their slope from the
change fit since the onset instead (:mod:`monitor.classify`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter, rts_smoother
from scipy.optimize import minimize

from . import _validate as v
from ._types import FloatArray
from .reference import _is_single

#: Scale of the diffuse initial covariance.
DIFFUSE = 1e4


@dataclass(frozen=True, slots=True, kw_only=True)
class TrendNoise:
    """Noise levels of the local linear trend.

    Parameters
    ----------
    measurement_var : float
        r [unit^2], > 0.
    level_density : float
        q_l [unit^2/s], >= 0.
    slope_density : float
        q_s [unit^2/s^3], >= 0.

    Examples
    --------
    >>> TrendNoise(measurement_var=0.01, level_density=1e-4, slope_density=0.0).process(0.1)
    array([[1.e-05, 0.e+00],
           [0.e+00, 0.e+00]])
    """

    measurement_var: float
    level_density: float
    slope_density: float

    def __post_init__(self) -> None:
        v.positive(self.measurement_var, "measurement_var", "[unit^2]")
        v.non_negative(self.level_density, "level_density", "[unit^2/s]")
        v.non_negative(self.slope_density, "slope_density", "[unit^2/s^3]")

    def process(self, dt: float) -> FloatArray:
        """Q(dt), shape (2, 2)."""
        ql, qs = self.level_density, self.slope_density
        return np.array(
            [[ql * dt + qs * dt**3 / 3.0, qs * dt**2 / 2.0], [qs * dt**2 / 2.0, qs * dt]]
        )

    def to_dict(self) -> dict[str, float]:
        """JSON-ready dict."""
        return {
            "measurement_var": self.measurement_var,
            "level_density": self.level_density,
            "slope_density": self.slope_density,
        }

    @classmethod
    def from_dict(cls, d: dict) -> TrendNoise:
        """Inverse of :meth:`to_dict`."""
        return cls(**{k: float(d[k]) for k in ("measurement_var", "level_density",
                                               "slope_density")})


def estimate_trend_noise(
    segments: Sequence[FloatArray] | FloatArray, sample_period: float
) -> TrendNoise:
    """Whittle estimate of (r, q_l, q_s) from healthy, regularly sampled stretches.

    Parameters
    ----------
    segments : ndarray (n,) or sequence of ndarray
        Contiguous baseline stretches [parameter unit] sampled every `sample_period`.
    sample_period : float
        T [s].

    Returns
    -------
    TrendNoise
        With fewer than 8 contiguous samples anywhere, r is the sample variance and
        q_l = q_s = 0 (the trend is then a straight-line regression).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> level = np.cumsum(rng.normal(0.0, 0.01, 5000))        # q_l T = 1e-4
    >>> noise = estimate_trend_noise(level + rng.normal(0.0, 0.1, 5000), 0.1)
    >>> round(noise.measurement_var, 3), 0.5 < noise.level_density * 0.1 / 1e-4 < 2.0
    (0.01, True)
    """
    sample_period = v.positive(sample_period, "sample_period", "[s]")
    segs = [np.asarray(segments, dtype=np.float64)] if _is_single(segments) else [
        np.asarray(s, dtype=np.float64) for s in segments]
    freqs: list[FloatArray] = []
    pgram: list[FloatArray] = []
    for x in segs:
        if x.size < 8:
            continue
        d = np.diff(x, 2)
        n = d.size
        j = np.arange(1, (n - 1) // 2 + 1)
        # I(w_j) = |sum_t d_t exp(-i w_j t)|^2 / n: E[I] = f for the covariance-generating f.
        pgram.append(np.abs(np.fft.fft(d)[j]) ** 2 / n)
        freqs.append(2.0 * np.pi * j / n)
    if not freqs or sum(f.size for f in freqs) < 3:
        allx = np.concatenate(segs) if segs else np.zeros(0)
        var = float(np.var(allx)) if allx.size > 1 else 0.0
        return TrendNoise(measurement_var=max(var, 1e-300), level_density=0.0,
                          slope_density=0.0)
    w = np.concatenate(freqs)
    periodogram = np.concatenate(pgram)
    c = 2.0 - 2.0 * np.cos(w)
    basis = np.stack([c, (2.0 + np.cos(w)) / 3.0, c * c])  # q_l T, q_s T^3, r
    scale = float(np.mean(periodogram))

    def objective(log_theta: FloatArray) -> tuple[float, FloatArray]:
        theta = np.exp(log_theta)
        f = theta @ basis
        value = float(np.sum(np.log(f) + periodogram / f))
        # d/d log theta_k = sum (1/f - I/f^2) theta_k basis_k
        grad = theta * (basis @ (1.0 / f - periodogram / (f * f)))
        return value / w.size, grad / w.size

    start = np.log(scale * np.array([0.05, 0.01, 0.1]))
    bounds = [(math.log(scale * 1e-12), math.log(scale * 1e3))] * 3
    res = minimize(objective, start, jac=True, method="L-BFGS-B", bounds=bounds)
    a, b, r = np.exp(res.x)
    floor = math.log(scale * 1e-12) + 1e-6
    a = 0.0 if res.x[0] <= floor else a
    b = 0.0 if res.x[1] <= floor else b
    return TrendNoise(
        measurement_var=float(r),
        level_density=float(a / sample_period),
        slope_density=float(b / sample_period**3),
    )


@dataclass(frozen=True, slots=True)
class TrendState:
    """Snapshot after one :meth:`LocalTrend.update`.

    Attributes
    ----------
    level : float
        Filtered level [parameter unit].
    slope : float
        Filtered slope [parameter unit / s].
    slope_std : float
        Its standard deviation [parameter unit / s].
    nis : float
        Normalized innovation squared y^2 / S of this sample (0 on the first).
    level_std : float
        Standard deviation of the level [parameter unit].
    """

    level: float
    slope: float
    slope_std: float
    nis: float
    level_std: float


class LocalTrend:
    """Streaming local linear trend around filterpy's ``KalmanFilter``.

    Parameters
    ----------
    noise : TrendNoise
        From :func:`estimate_trend_noise` on a healthy baseline.
    sample_period : float
        Default dt [s] and the scale of the diffuse start.

    Examples
    --------
    >>> import numpy as np
    >>> trend = LocalTrend(TrendNoise(measurement_var=1e-4, level_density=0.0,
    ...                               slope_density=1e-8), sample_period=0.1)
    >>> for i in range(200):
    ...     state = trend.update(1.0 + 0.05 * 0.1 * i)           # 0.05 unit/s ramp
    >>> round(state.slope, 4), round(state.level, 3)
    (0.05, 1.995)
    """

    def __init__(self, noise: TrendNoise, *, sample_period: float = 1.0) -> None:
        if not isinstance(noise, TrendNoise):
            msg = f"noise must be a TrendNoise, got {type(noise).__name__}"
            raise TypeError(msg)
        self.noise = noise
        self.sample_period = v.positive(sample_period, "sample_period", "[s]")
        self.reset()

    def reset(self) -> None:
        """Forget the state; the next sample starts the filter again."""
        self._kf: KalmanFilter | None = None

    def initial_covariance(self) -> FloatArray:
        """Diffuse P_0 = 1e4 diag(r, r / T^2)."""
        r = self.noise.measurement_var
        return DIFFUSE * np.diag([r, r / self.sample_period**2])

    def update(self, z: float, *, dt: float | None = None, r_scale: float = 1.0) -> TrendState:
        """Consume one value z [parameter unit], dt [s] after the previous one."""
        z = v.as_float(z, "z")
        r = self.noise.measurement_var * v.positive(r_scale, "r_scale")
        if self._kf is None:
            kf = KalmanFilter(dim_x=2, dim_z=1)
            kf.x = np.array([[z], [0.0]])
            kf.P = self.initial_covariance()
            kf.H = np.array([[1.0, 0.0]])
            self._kf = kf
        else:
            step = self.sample_period if dt is None else v.non_negative(dt, "dt", "[s]")
            self._kf.predict(F=np.array([[1.0, step], [0.0, 1.0]]), Q=self.noise.process(step))
        self._kf.update(z, R=np.array([[r]]))
        return self._state()

    def _state(self) -> TrendState:
        kf = self._kf
        y = float(kf.y[0, 0])
        s = float(kf.S[0, 0])
        return TrendState(
            float(kf.x[0, 0]), float(kf.x[1, 0]), math.sqrt(max(float(kf.P[1, 1]), 0.0)),
            y * y / s, math.sqrt(max(float(kf.P[0, 0]), 0.0)),
        )

    def to_dict(self) -> dict[str, object]:
        """JSON-ready state; :meth:`from_dict` resumes exactly."""
        kf = self._kf
        return {
            "noise": self.noise.to_dict(),
            "sample_period": self.sample_period,
            "x": None if kf is None else [float(a) for a in kf.x[:, 0]],
            "P": None if kf is None else [[float(a) for a in row] for row in kf.P],
            "y": None if kf is None else float(kf.y[0, 0]),
            "S": None if kf is None else float(kf.S[0, 0]),
        }

    @classmethod
    def from_dict(cls, d: dict) -> LocalTrend:
        """Rebuild a trend filter from :meth:`to_dict` output."""
        trend = cls(TrendNoise.from_dict(d["noise"]), sample_period=float(d["sample_period"]))
        if d["x"] is not None:
            kf = KalmanFilter(dim_x=2, dim_z=1)
            kf.x = np.array([[float(d["x"][0])], [float(d["x"][1])]])
            kf.P = np.array(d["P"], dtype=np.float64)
            kf.H = np.array([[1.0, 0.0]])
            kf.y = np.array([[float(d["y"])]])
            kf.S = np.array([[float(d["S"])]])
            trend._kf = kf
        return trend


@dataclass(frozen=True, slots=True, eq=False)
class TrendResult:
    """Trend along a whole series (filtered or RTS-smoothed).

    Attributes
    ----------
    t : ndarray, shape (n_samples,)
        Times [s].
    level, level_std : ndarray, shape (n_samples,)
        [parameter unit].
    slope, slope_std : ndarray, shape (n_samples,)
        [parameter unit / s].
    """

    t: FloatArray
    level: FloatArray
    level_std: FloatArray
    slope: FloatArray
    slope_std: FloatArray

    def __post_init__(self) -> None:
        n = self.t.shape
        for name in ("level", "level_std", "slope", "slope_std"):
            arr = getattr(self, name)
            if arr.shape != n:
                msg = f"{name} must have shape {n}, got {arr.shape}"
                raise ValueError(msg)
            arr.setflags(write=False)
        self.t.setflags(write=False)


def smooth_trend(
    t: FloatArray,
    x: FloatArray,
    noise: TrendNoise,
    *,
    r_scale: FloatArray | None = None,
    sample_period: float | None = None,
) -> TrendResult:
    """RTS-smoothed local linear trend of a whole series (filterpy batch filter + RTS).

    Parameters
    ----------
    t : ndarray, shape (n_samples,)
        Times [s], non-decreasing.
    x : ndarray, shape (n_samples,)
        Values [parameter unit], finite.
    noise : TrendNoise
    r_scale : ndarray, shape (n_samples,), optional
        Relative measurement variance w_i.
    sample_period : float, optional
        Scale of the diffuse start [s]; default the median dt.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(100) * 0.1
    >>> res = smooth_trend(t, 2.0 + 0.5 * t, TrendNoise(measurement_var=1e-4,
    ...                    level_density=0.0, slope_density=1e-6))
    >>> np.allclose(res.slope, 0.5, atol=1e-6), round(float(res.level[0]), 6)
    (True, 2.0)
    """
    t = v.as_array(t, "t", ndim=1)
    x = v.as_array(x, "x", ndim=1)
    if x.shape != t.shape or t.size == 0:
        msg = f"x must have the shape of t {t.shape} (non-empty), got {x.shape}"
        raise ValueError(msg)
    dts = np.diff(t)
    if np.any(dts < 0):
        i = int(np.argmax(dts < 0)) + 1
        msg = f"t must not go backwards: sample {i} has t={t[i]!r} [s] < previous {t[i - 1]!r}"
        raise ValueError(msg)
    scale = np.ones_like(x) if r_scale is None else v.as_array(r_scale, "r_scale", ndim=1)
    period = sample_period if sample_period is not None else (
        float(np.median(dts)) if dts.size and np.median(dts) > 0 else 1.0)
    trend = LocalTrend(noise, sample_period=period)
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.x = np.array([[x[0]], [0.0]])
    kf.P = trend.initial_covariance()
    kf.H = np.array([[1.0, 0.0]])
    # The first "predict" is the identity, so that sample 0 is an update of the prior.
    fs = [np.eye(2)] + [np.array([[1.0, d], [0.0, 1.0]]) for d in dts]
    qs = [np.zeros((2, 2))] + [noise.process(float(d)) for d in dts]
    rs = [np.array([[noise.measurement_var * s]]) for s in scale]
    means, covs, _, _ = kf.batch_filter(list(x), Fs=fs, Qs=qs, Rs=rs)
    # filterpy's module-level rts_smoother takes Fs[k] as the step from k to k + 1.
    xs, ps, _, _ = rts_smoother(means, covs, fs[1:] + [np.eye(2)], qs[1:] + [np.zeros((2, 2))])
    return TrendResult(
        t=t.copy(),
        level=xs[:, 0, 0].copy(),
        level_std=np.sqrt(np.maximum(ps[:, 0, 0], 0.0)),
        slope=xs[:, 1, 0].copy(),
        slope_std=np.sqrt(np.maximum(ps[:, 1, 1], 0.0)),
    )


def _filter_trend_batch(
    t: FloatArray,
    x: FloatArray,
    valid: FloatArray,
    r: FloatArray,
    q_level: FloatArray,
    q_slope: FloatArray,
    sample_period: FloatArray,
    r_scale: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The filter of :class:`LocalTrend` over (n, c) channels (batch path).

    Each channel updates only where `valid`; dt is the time since its previous valid
    sample. Same equations as filterpy's predict / update (Joseph form), as a scalar
    loop per channel (faster than numpy on 2 x 2 matrices). Returns level, slope,
    slope_std, nis, level_std, shape (n, c), nan where a channel was not updated.
    """
    n, c = x.shape
    out = np.full((5, n, c), np.nan)
    for j in range(c):
        idx = np.nonzero(valid[:, j])[0]
        if idx.size == 0:
            continue
        rows = _trend_loop(t[idx].tolist(), x[idx, j].tolist(), (r[j] * r_scale[idx, j]).tolist(),
                           float(r[j]), float(q_level[j]), float(q_slope[j]),
                           float(sample_period[j]))
        out[:, idx, j] = np.array(rows).T
    return out[0], out[1], out[2], out[3], out[4]


def _trend_loop(ts: list[float], zs: list[float], rs: list[float], r0: float, ql: float,
                qs: float, period: float) -> list[tuple[float, ...]]:
    rows = []
    lev = slo = p00 = p01 = p10 = p11 = 0.0
    last = 0.0
    for k, (t, z, rr) in enumerate(zip(ts, zs, rs, strict=True)):
        if k == 0:
            # diffuse start at the first value
            lev, slo = z, 0.0
            p00, p01, p10, p11 = DIFFUSE * r0, 0.0, 0.0, DIFFUSE * r0 / period**2
        else:
            dt = t - last
            # predict: s = F s, P = F P F' + Q
            lev = lev + dt * slo
            a = p00 + dt * p10
            b = p01 + dt * p11
            q01 = qs * dt * dt / 2.0
            p00, p01, p10, p11 = (a + dt * b + ql * dt + qs * dt**3 / 3.0, b + q01,
                                  p10 + dt * p11 + q01, p11 + qs * dt)
        # update: y = z - level, S = P00 + R, K = P H' / S, Joseph form for P
        y = z - lev
        s = p00 + rr
        k0 = p00 / s
        k1 = p10 / s
        lev = lev + k0 * y
        slo = slo + k1 * y
        ap00 = (1.0 - k0) * p00
        ap01 = (1.0 - k0) * p01
        ap10 = -k1 * p00 + p10
        ap11 = -k1 * p01 + p11
        p00, p01, p10, p11 = (ap00 * (1.0 - k0) + rr * k0 * k0, -ap00 * k1 + ap01 + rr * k0 * k1,
                              ap10 * (1.0 - k0) + rr * k1 * k0, -ap10 * k1 + ap11 + rr * k1 * k1)
        last = t
        rows.append((lev, slo, math.sqrt(max(p11, 0.0)), y * y / s, math.sqrt(max(p00, 0.0))))
    return rows
