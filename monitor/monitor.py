"""The monitor: per parameter a CUSUM and a Kalman trend, alarms, health; save and resume.

Data path, per monitored channel (see :mod:`monitor.channels`):

1. raw estimate samples are gated (finite, excitation >= threshold) and averaged in
   bins of ``sample_period`` (:mod:`monitor.settings`); a bin closes when the first
   sample of a later bin arrives (or on :meth:`Monitor.flush`);
2. during the baseline (given, or the first ``baseline_duration`` seconds) the
   channel's noise model, trend noise and CUSUM design are fitted
   (:mod:`monitor.baseline`);
3. then every monitored sample updates the channel's :class:`~monitor.cusum.Cusum`
   (prewhitened, two-sided) and :class:`~monitor.trend.LocalTrend`; a gated bin
   leaves both untouched, restarts the prewhitening at the next valid sample, and
   marks the parameter not excited since the stretch began (it neither raises nor
   clears; health keeps the last trusted status for up to ``stale_after``,
   :mod:`monitor.health`);
4. a CUSUM detection is assessed over the channel's recent window: the kind from the
   step/ramp likelihood ratio (:mod:`monitor.classify`), the values before and after
   with their intervals. It opens a change record only if the change, with its
   interval, reaches the smallest change and the level after has left the baseline
   in the detection's direction (:func:`monitor._book.reaches_min_change`); a repeat
   detection updates the active record of the same axis, parameter and direction;
5. the records of one axis whose onsets fall within the estimates' correlation time
   of each other are one event and one :class:`~monitor.alarm.Alarm`: named after the
   record with the largest standardized change |magnitude| / sigma_lr, the others in
   ``side_effects`` (:class:`monitor._book.AlarmBook`);
6. an active record clears when a CUSUM for the return to the baseline crosses the
   same threshold, g_r = max(0, g_r + k - z) for an upward change (down: + k + z),
   and the mean of the values since g_r left zero is back within half the designed
   change of the baseline mean (a burst of innovations alone does not clear); the
   alarm clears when all records of its event have.

The whole state (baseline, detectors, trends, windows, alarms, pending bin)
serializes to JSON with a format version (:meth:`Monitor.to_json`); a run split by a
save and load gives exactly the alarms of the uninterrupted run. The batch path with
the same results is :func:`monitor.replay.replay_monitor`.
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from . import _validate as v
from ._aggregate import bin_index, close_bin
from ._book import AlarmBook, Window, correlation_time
from ._types import FloatArray
from .alarm import Alarm
from .baseline import (
    Baseline,
    ChannelBaseline,
    _Bins,
    _fit_from_bins,
    warmup_needed,
    warn_nonfinite,
)
from .channels import Channel, channel_sources, monitored_channels
from .classify import FaultKind
from .cusum import Cusum, CusumState, siegmund_arl
from .determination import CauseTable
from .health import Health, ParameterHealth, axis_health
from .reference import MIN_SAMPLES
from .settings import MonitorSettings
from .trend import LocalTrend, TrendState

#: Identifies a saved monitor state.
STATE_FORMAT = "torquewatch.monitor.state"
#: Version of the saved-state layout this code reads and writes.
STATE_VERSION = 2
#: Older saved-state versions this code still reads (1: one alarm per record, no
#: unexcited-stretch times).
READABLE_VERSIONS = (1, 2)


@dataclass(frozen=True, slots=True)
class Diagnosis:
    """State of one monitored parameter after a monitored sample.

    Attributes
    ----------
    key, axis, parameter : str
    kind : FaultKind
        insufficient_excitation (gated sample or no baseline; a per-sample kind, not
        a health status), break / wear / change (an active alarm names this
        parameter), else none.
    ready : bool
        Detector running (baseline known).
    value : float
        Monitored value of this sample (nan if gated).
    excitation : float
        Mean excitation of the sample's bin.
    cusum : CusumState or None
    trend : TrendState or None
    alarm_id : str or None
        Latest active alarm of the parameter.
    """

    key: str
    axis: str
    parameter: str
    kind: FaultKind
    ready: bool
    value: float
    excitation: float
    cusum: CusumState | None
    trend: TrendState | None
    alarm_id: str | None


@dataclass(frozen=True, slots=True)
class MonitorReport:
    """What :meth:`Monitor.update` returns.

    Attributes
    ----------
    t : float or None
        Time of the monitored sample (bin) evaluated on this call [s].
    evaluated : bool
        A monitored sample was completed and evaluated on this call.
    diagnoses : tuple of Diagnosis
        Per channel, the latest evaluated state.
    alarms : tuple of Alarm
        Alarms opened, updated or cleared on this call.
    """

    t: float | None
    evaluated: bool
    diagnoses: tuple[Diagnosis, ...]
    alarms: tuple[Alarm, ...]


def return_step(g: float, z: float, drift: float, direction: int) -> float:
    """Return-to-baseline CUSUM step: max(0, g + k - z) for up, max(0, g + k + z) for down.

    Examples
    --------
    >>> return_step(0.0, 0.1, 0.5, 1), return_step(0.0, 0.1, 0.5, -1)
    (0.4, 0.6)
    """
    return max(0.0, g + drift - direction * z)


class _Run:
    """Per-channel runtime: detector, trend, window, return statistics."""

    def __init__(self, window_samples: int) -> None:
        self.cusum: Cusum | None = None
        self.trend: LocalTrend | None = None
        self.cusum_offset = 0
        self.n_valid = 0
        self.last_label: int | None = None
        self.last_t: float | None = None
        self.buffer: deque[tuple] = deque(maxlen=window_samples)
        #: (t, x, w) of the latest samples set aside (finite, not compared)
        self.aside: deque[tuple] = deque(maxlen=window_samples)
        self.window_from = 0
        self.g_ret = {1: 0.0, -1: 0.0}
        self.ret_start = {1: -1, -1: -1}
        self.pending = {1: -1, -1: -1}
        self.value = math.nan
        self.excitation = math.nan
        self.gated = False
        self.gated_since: float | None = None
        self.cusum_state: CusumState | None = None
        self.trend_state: TrendState | None = None

    def values(self, lo: int, hi: int) -> list[float]:
        """Monitored values of channel samples lo..hi (those still in the buffer)."""
        return [e[2] for e in self.buffer if lo <= e[0] <= hi]

    def window(self, n_keep: int) -> Window:
        rows = [e for e in self.buffer if e[0] >= self.window_from][-n_keep:]
        cols = list(zip(*rows, strict=True)) if rows else [[]] * 6
        aside = [e for e in self.aside if rows and e[0] > rows[0][1]]
        acols = list(zip(*aside, strict=True)) if aside else [[]] * 3
        return Window(
            n=np.array(cols[0], dtype=np.int64),
            t=np.array(cols[1], dtype=np.float64),
            x=np.array(cols[2], dtype=np.float64),
            w=np.array(cols[3], dtype=np.float64),
            exc=np.array(cols[4], dtype=np.float64),
            start=np.array(cols[5], dtype=bool),
            aside_t=np.array(acols[0], dtype=np.float64),
            aside_x=np.array(acols[1], dtype=np.float64),
            aside_w=np.array(acols[2], dtype=np.float64),
        )

    def to_dict(self) -> dict[str, object]:
        return {
            "cusum": None if self.cusum is None else self.cusum.to_dict(),
            "trend": None if self.trend is None else self.trend.to_dict(),
            "cusum_offset": self.cusum_offset,
            "n_valid": self.n_valid,
            "last_label": self.last_label,
            "last_t": self.last_t,
            "buffer": [list(e) for e in self.buffer],
            "aside": [list(e) for e in self.aside],
            "window_from": self.window_from,
            "g_ret": [self.g_ret[1], self.g_ret[-1]],
            "ret_start": [self.ret_start[1], self.ret_start[-1]],
            "pending": [self.pending[1], self.pending[-1]],
            "value": _enc(self.value),
            "excitation": _enc(self.excitation),
            "gated": self.gated,
            "gated_since": self.gated_since,
            "cusum_state": None if self.cusum_state is None else asdict(self.cusum_state),
            "trend_state": None if self.trend_state is None else asdict(self.trend_state),
        }

    @classmethod
    def from_dict(cls, d: Mapping, window_samples: int) -> _Run:
        run = cls(window_samples)
        run.cusum = None if d["cusum"] is None else Cusum.from_dict(d["cusum"])
        run.trend = None if d["trend"] is None else LocalTrend.from_dict(d["trend"])
        run.cusum_offset = int(d["cusum_offset"])
        run.n_valid = int(d["n_valid"])
        run.last_label = None if d["last_label"] is None else int(d["last_label"])
        run.last_t = None if d["last_t"] is None else float(d["last_t"])
        for e in d["buffer"]:
            run.buffer.append((int(e[0]), float(e[1]), float(e[2]), float(e[3]), float(e[4]),
                               bool(e[5])))
        for e in d.get("aside", []):  # states saved before set-aside samples: none
            run.aside.append((float(e[0]), float(e[1]), float(e[2])))
        run.window_from = int(d["window_from"])
        run.g_ret = {1: float(d["g_ret"][0]), -1: float(d["g_ret"][1])}
        run.ret_start = {1: int(d["ret_start"][0]), -1: int(d["ret_start"][1])}
        pend = d.get("pending", [-1, -1])
        run.pending = {1: int(pend[0]), -1: int(pend[1])}
        run.value = _dec(d["value"])
        run.excitation = _dec(d["excitation"])
        run.gated = bool(d["gated"])
        since = d.get("gated_since")
        run.gated_since = None if since is None else float(since)
        cs = d["cusum_state"]
        run.cusum_state = None if cs is None else CusumState(**{
            **cs, "z": _dec(cs["z"])})
        ts = d["trend_state"]
        run.trend_state = None if ts is None else TrendState(**ts)
        return run


def _enc(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _dec(x: float | None) -> float:
    return math.nan if x is None else float(x)


class Monitor:
    """Streaming fault and wear monitor over adaptively estimated parameters.

    Parameters
    ----------
    labels : sequence of str
        Labels of the estimate vector (``coulomb_x``, ``periodic_sin_y``, ...).
    settings : MonitorSettings, optional
    baseline : Baseline, optional
        From :func:`monitor.baseline.fit_baseline` on healthy reference runs; without
        it the first ``settings.baseline_duration`` seconds are the baseline.
    causes : CauseTable, optional
        Determination table (default :meth:`CauseTable.default`).
    axes : sequence of str, optional
        Axis names, to disambiguate labels.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> rng = np.random.default_rng(2)
    >>> t = np.arange(0.0, 180.0, 0.1)
    >>> noise = lfilter([0.2], [1.0, -0.8], rng.normal(0.0, 0.05, t.size))
    >>> coulomb = 5.0 + noise + 1.0 * (t >= 120.0)            # a break at 120 s
    >>> mon = Monitor(["coulomb_x"], settings=MonitorSettings(
    ...     parameters=("coulomb",), sample_period=None, false_alarm_hours=100.0))
    >>> for ti, ci in zip(t, coulomb):
    ...     report = mon.update(ti, np.array([ci]))
    >>> [(a.axis, a.parameter, str(a.kind), round(a.onset, 1)) for a in mon.alarms]
    [('x', 'coulomb', 'break', 120.0)]
    >>> mon.health().to_dict()["health"]["x"]["status"]
    'break'
    >>> Monitor.from_json(mon.to_json()).to_json() == mon.to_json()
    True
    """

    def __init__(
        self,
        labels: Sequence[str],
        *,
        settings: MonitorSettings | None = None,
        baseline: Baseline | None = None,
        causes: CauseTable | None = None,
        axes: Sequence[str] | None = None,
    ) -> None:
        self.labels = tuple(str(x) for x in labels)
        self.settings = MonitorSettings() if settings is None else settings
        if not isinstance(self.settings, MonitorSettings):
            msg = f"settings must be a MonitorSettings, got {type(settings).__name__}"
            raise TypeError(msg)
        self.axes = None if axes is None else tuple(axes)
        self.channels = monitored_channels(self.labels, self.settings.parameters, axes=self.axes)
        if not self.channels:
            msg = (f"labels contain no monitored parameter {self.settings.parameters}, "
                   f"got {list(self.labels)}")
            raise ValueError(msg)
        if baseline is not None:
            keys = {c.key for c in self.channels}
            extra = sorted(set(baseline.keys) - keys)
            if extra:
                msg = f"baseline has channels {extra} that these labels do not monitor"
                raise ValueError(msg)
            period = self.settings.sample_period
            if period is not None and not 0.5 * period <= baseline.sample_period <= 1.5 * period:
                msg = (f"baseline was fitted to samples every {baseline.sample_period:.6g} [s], "
                       f"but settings.sample_period bins them every {period!r} [s]; fit the "
                       "baseline with the monitor's settings")
                raise ValueError(msg)
        self.causes = CauseTable.default() if causes is None else causes
        self._given_baseline = baseline
        self._first, self._second = channel_sources(self.channels)
        self._amplitude = np.array([c.is_amplitude for c in self.channels], dtype=bool)
        self._src = [(int(i1), int(i2), bool(amp)) for i1, i2, amp in
                     zip(self._first, self._second, self._amplitude, strict=True)]
        self.reset()

    # -- public API --------------------------------------------------------------------
    def reset(self) -> None:
        """Forget everything but the constructor arguments (an automatic baseline too)."""
        c = len(self.channels)
        self._baseline: Baseline | None = self._given_baseline
        self._n_received = 0
        self._last_t: float | None = None
        self._t0: float | None = None
        self._nonfinite = np.zeros(c, dtype=np.int64)
        self._bin_label: int | None = None
        self._sums = [[0.0] * c for _ in range(6)]
        self._aside = [False] * c  # the open bin holds a sample set aside (not compared)
        self._pending: list[tuple] = []
        self._has_var = False
        self._sum_t = 0.0
        self._n_raw = 0
        self._warm: list[tuple] = []
        self._runs = [_Run(self.settings.window_samples) for _ in self.channels]
        self._book = AlarmBook(self.channels, self.causes, self.settings)
        self._last_bin_t: float | None = None
        self._diag_cache: tuple[Diagnosis, ...] | None = None
        self._set_baseline(self._baseline)
        if self._baseline is not None:
            self._start_channels([])

    def _set_baseline(self, baseline: Baseline | None) -> None:
        self._baseline = baseline
        keys = set() if baseline is None else set(baseline.keys)
        self._cbs = [baseline.channel(c.key) if c.key in keys else None for c in self.channels]
        index = {c.key: j for j, c in enumerate(self.channels)}
        self._motion = [None if cb is None or cb.motion is None
                        else (cb.motion, [index[k] for k in cb.motion.sources])
                        for cb in self._cbs]

    def _covered(self, valid: FloatArray, exc: FloatArray) -> FloatArray:
        """valid, False where a channel's motion is one its baseline never held."""
        if not any(m is not None for m in self._motion):
            return valid
        out = np.asarray(valid, dtype=bool).copy()
        for i, m in enumerate(self._motion):
            if m is not None and out[i]:
                out[i] = m[0].covers_one([exc[j] for j in m[1]])
        return out

    def _corrected(self, i: int, x: float, exc: FloatArray) -> float:
        """Channel i's value at the baseline's average motion (:mod:`monitor.motion`)."""
        m = self._motion[i]
        if m is None:
            return x
        return x - m[0].offset_one([exc[j] for j in m[1]])

    @property
    def baseline(self) -> Baseline | None:
        """The calibration in use (None while the automatic baseline is collected)."""
        return self._baseline

    @property
    def alarms(self) -> tuple[Alarm, ...]:
        """Every alarm raised so far (active and cleared), in order of creation."""
        return tuple(self._book.alarms)

    @property
    def active_alarms(self) -> tuple[Alarm, ...]:
        """Open or acknowledged alarms."""
        return tuple(a for a in self._book.alarms if a.active)

    @property
    def n_received(self) -> int:
        """Raw estimate samples received."""
        return self._n_received

    @property
    def nonfinite_counts(self) -> dict[str, int]:
        """Raw samples skipped per channel for non-finite estimates, excitation or variance."""
        return {c.key: int(n) for c, n in zip(self.channels, self._nonfinite, strict=True)}

    def update(
        self,
        t: float,
        theta_hat: FloatArray,
        *,
        excitation: FloatArray | None = None,
        variance: FloatArray | None = None,
        compared: FloatArray | None = None,
    ) -> MonitorReport:
        """Consume one estimate sample.

        Parameters
        ----------
        t : float
            Time [s], not before the previous sample's.
        theta_hat : ndarray, shape (n_params,)
            Estimates in the order of `labels`; non-finite entries are skipped,
            counted and warned about (RuntimeWarning).
        excitation : ndarray, shape (n_params,), optional
            Excitation in [0, 1] per parameter (default 1).
        variance : ndarray, shape (n_params,), optional
            Variance per parameter [parameter unit^2].
        compared : ndarray of bool, shape (n_params,), optional
            False where an excited estimate must not be compared with the baseline
            (its motion is one the baseline never held): its bin is not compared, and
            its value only dates a step in its stretch (default all True).

        Raises
        ------
        ValueError
            A time before the previous one (naming the sample index and both times),
            or wrong shapes.
        """
        t = v.as_float(t, "t")
        if self._last_t is not None and t < self._last_t:
            msg = (f"t must not go backwards: sample {self._n_received} has t={t!r} [s] "
                   f"< previous t={self._last_t!r} [s]")
            raise ValueError(msg)
        n = len(self.labels)
        theta = v.as_vector(theta_hat, n, "theta_hat", finite=False)
        exc = None if excitation is None else v.as_vector(excitation, n, "excitation",
                                                          finite=False)
        var = None if variance is None else v.as_vector(variance, n, "variance", finite=False)
        comp = None if compared is None else v.as_vector(compared, n, "compared").tolist()
        bad = self._accumulate_sample(theta, exc, var)
        if bad:
            for j in bad:
                self._nonfinite[j] += 1
            counts = np.zeros(len(self.channels), dtype=np.int64)
            counts[bad] = 1
            warn_nonfinite(self.channels, counts, t)
        if self._t0 is None:
            self._t0 = t
        label = bin_index(t, self._t0, self.settings.sample_period, self._n_received)
        self._n_received += 1
        self._last_t = t
        changed: list[Alarm] = []
        evaluated_t: float | None = None
        if self._bin_label is not None and label != self._bin_label:
            evaluated_t = self._close_bin(changed)
        self._bin_label = label
        self._add_pending(var is not None)
        if comp is not None:
            for j, (i1, i2, _) in enumerate(self._src):
                if not (comp[i1] and comp[i2]):
                    self._aside[j] = True
        self._sum_t = self._sum_t + t
        self._n_raw += 1
        if self.settings.sample_period is None:
            evaluated_t = self._close_bin(changed)
        return self._report(evaluated_t, changed)

    def _accumulate_sample(self, theta: FloatArray, exc: FloatArray | None,
                           var: FloatArray | None) -> list[int]:
        """Channel contributions of one sample (scalar form of :func:`contributions`).

        Same IEEE operations as the vectorized batch path, so bins agree to the bit.
        Stores them in ``self._pending``; returns the channels with non-finite input.
        """
        th = theta.tolist()
        ex = None if exc is None else exc.tolist()
        va = None if var is None else var.tolist()
        thr = self.settings.excitation_threshold
        bad: list[int] = []
        pending = []
        for j, (i1, i2, amp) in enumerate(self._src):
            a, b = th[i1], th[i2]
            fin = math.isfinite(a) and math.isfinite(b)
            e = 1.0
            if ex is not None:
                e1, e2 = ex[i1], ex[i2]
                fin = fin and math.isfinite(e1) and math.isfinite(e2)
                e = min(e1, e2) if fin else 0.0
            vj = math.nan
            if va is not None:
                v1, v2 = va[i1], va[i2]
                fin = fin and math.isfinite(v1) and math.isfinite(v2) and v1 >= 0 and v2 >= 0
                if fin:
                    if amp:
                        r2 = a * a + b * b
                        vj = (a * a * v1 + b * b * v2) / r2 if r2 > 0 else 0.5 * (v1 + v2)
                    else:
                        vj = v1
            if not fin:
                bad.append(j)
            ok = fin and e >= thr
            pending.append((a if ok else 0.0, b if ok else 0.0, e if fin else 0.0,
                            1.0 if ok else 0.0, 1.0 if fin else 0.0,
                            (vj if ok else 0.0) if va is not None else math.nan))
        self._pending = pending
        return bad

    def _add_pending(self, has_var: bool) -> None:
        s = self._sums
        for j, (a, b, e, ok, fin, vj) in enumerate(self._pending):
            # running sums in arrival order (the batch path adds in the same order)
            s[0][j] = s[0][j] + a
            s[1][j] = s[1][j] + b
            s[2][j] = s[2][j] + e
            s[3][j] = s[3][j] + ok
            s[4][j] = s[4][j] + fin
            if has_var:
                s[5][j] = s[5][j] + vj
        if has_var:
            self._has_var = True

    def flush(self) -> MonitorReport:
        """Close and evaluate the pending bin (at the end of a run)."""
        changed: list[Alarm] = []
        evaluated_t = self._close_bin(changed) if self._bin_label is not None else None
        return self._report(evaluated_t, changed)

    def acknowledge(self, alarm_id: str, t: float | None = None) -> Alarm:
        """Mark an active alarm acknowledged (it is still updated and can clear)."""
        self._diag_cache = None
        return self._book.acknowledge(alarm_id, None if t is None else v.as_float(t, "t"))

    def health(self) -> Health:
        """Per-axis health and all alarms (:mod:`monitor.health`)."""
        return _health(self.channels, self._parameter_health(), tuple(self._book.alarms),
                       self._last_bin_t)

    def diagnoses(self) -> tuple[Diagnosis, ...]:
        """Latest per-channel diagnoses."""
        if self._diag_cache is None:
            self._diag_cache = tuple(self._diagnosis(i) for i in range(len(self.channels)))
        return self._diag_cache

    # -- internals ---------------------------------------------------------------------
    def _report(self, evaluated_t: float | None, changed: list[Alarm]) -> MonitorReport:
        # keep the last version of each alarm changed on this call
        latest: dict[str, Alarm] = {}
        for a in changed:
            latest[a.id] = a
        return MonitorReport(evaluated_t, evaluated_t is not None, self.diagnoses(),
                             tuple(latest.values()))

    def _close_bin(self, changed: list[Alarm]) -> float:
        s = [np.array(row, dtype=np.float64) for row in self._sums]
        value, valid, exc, var = close_bin(
            s[0], s[1], s[2], s[5] if self._has_var else None, s[3], s[4], self._amplitude
        )
        valid = valid & ~np.array(self._aside, dtype=bool)
        self._aside = [False] * len(self.channels)
        t_bin = self._sum_t / self._n_raw
        label = int(self._bin_label)
        self._sums = [[0.0] * len(self.channels) for _ in range(6)]
        self._has_var = False
        self._sum_t = 0.0
        self._n_raw = 0
        self._bin_label = None
        self._last_bin_t = t_bin
        self._diag_cache = None
        self._process(label, t_bin, value, valid, exc, var, changed)
        return t_bin

    def _process(self, label: int, t: float, value: FloatArray, valid: FloatArray,
                 exc: FloatArray, var: FloatArray | None, changed: list[Alarm]) -> None:
        if self._baseline is not None:
            valid = self._covered(valid, exc)
        for i, run in enumerate(self._runs):
            if valid[i]:
                run.gated_since = None
            elif run.gated_since is None:
                run.gated_since = t
        if self._baseline is None:
            self._warm.append((label, t, value, valid, exc, var))
            if t - self._warm[0][1] >= self.settings.baseline_duration:
                self._fit_warm()
            else:
                for i, run in enumerate(self._runs):
                    run.value, run.excitation = float(value[i]), float(exc[i])
                    run.gated = not bool(valid[i])
            return
        for i, ch in enumerate(self.channels):
            self._step_channel(i, ch, label, t, self._corrected(i, float(value[i]), exc),
                               bool(valid[i]),
                               float(exc[i]), None if var is None else float(var[i]), changed)

    def _fit_warm(self) -> None:
        rows = self._warm
        has_var = all(r[5] is not None for r in rows)
        bins = _Bins(
            labels=np.array([r[0] for r in rows], dtype=np.int64),
            t=np.array([r[1] for r in rows]),
            value=np.array([r[2] for r in rows]),
            valid=np.array([r[3] for r in rows]),
            excitation=np.array([r[4] for r in rows]),
            variance=np.array([r[5] for r in rows]) if has_var else None,
            nonfinite=np.zeros(len(self.channels)),
            first_bad_t=None,
        )
        self._set_baseline(_fit_from_bins(self.channels, [bins], self.settings))
        self._start_channels(rows)
        self._warm = []

    def _start_channels(self, primer: list[tuple]) -> None:
        """Create detectors and trends; run the trend and window over the baseline bins."""
        base = self._baseline
        for i, _ in enumerate(self.channels):
            run = self._runs[i]
            cb = self._cbs[i]
            if cb is None:
                continue
            run.trend = LocalTrend(cb.trend_noise, sample_period=base.sample_period)
            for label, t, value, valid, exc, var in primer:
                x = self._corrected(i, float(value[i]), exc)
                run.value, run.excitation = x, float(exc[i])
                run.gated = not bool(valid[i])
                if not valid[i]:
                    continue
                w = self._weight(cb, None if var is None else float(var[i]))
                start = self._is_start(run, label, t)
                run.trend_state = run.trend.update(
                    x, dt=None if run.last_t is None else t - run.last_t, r_scale=w)
                run.buffer.append((run.n_valid, t, x, w, float(exc[i]), start))
                run.n_valid += 1
                run.last_label, run.last_t = label, t
            run.cusum = Cusum(drift=cb.design.drift, threshold=cb.design.threshold,
                              reference=cb.reference)
            run.cusum_offset = run.n_valid

    @staticmethod
    def _weight(cb: ChannelBaseline, var: float | None) -> float:
        if cb.variance_ref is None or var is None or not math.isfinite(var) or var <= 0:
            return 1.0
        return var / cb.variance_ref

    def _is_start(self, run: _Run, label: int, t: float) -> bool:
        if run.last_label is None or label != run.last_label + 1:
            return True
        return t - run.last_t > self.settings.max_gap_factor * self._baseline.sample_period

    def _step_channel(self, i: int, ch: Channel, label: int, t: float, x: float, valid: bool,
                      exc: float, var: float | None, changed: list[Alarm]) -> None:
        run = self._runs[i]
        run.value, run.excitation = x, exc
        cb = self._cbs[i]
        run.gated = not valid
        if cb is None:
            return
        w = self._weight(cb, var)
        if not valid:
            if math.isfinite(x):
                run.aside.append((t, x, w))
            return
        start = self._is_start(run, label, t)
        if start:
            run.cusum.interrupt()
        cs = run.cusum.update(x, weight=w)
        ts = run.trend.update(x, dt=None if run.last_t is None else t - run.last_t, r_scale=w)
        n = run.n_valid
        run.buffer.append((n, t, x, w, exc, start))
        run.n_valid += 1
        run.last_label, run.last_t = label, t
        run.cusum_state, run.trend_state = cs, ts
        _events(self._book, ch, cb, run, cs.alarm, cs.direction,
                run.cusum_offset + cs.onset, n, t, cs.z, (cs.g_up, cs.g_down), ts,
                self.settings.window_samples, changed)

    def _diagnosis(self, i: int) -> Diagnosis:
        ch = self.channels[i]
        run = self._runs[i]
        cb = self._cbs[i]
        kind, alarm_id = self._book.channel_kind(ch)
        if run.gated or (cb is None and self._baseline is not None):
            kind = FaultKind.INSUFFICIENT_EXCITATION
        return Diagnosis(ch.key, ch.axis, ch.parameter, kind, cb is not None,
                         math.nan if run.gated else run.value, run.excitation,
                         run.cusum_state, run.trend_state, alarm_id)

    def _parameter_health(self) -> list[ParameterHealth]:
        if self._baseline is None:
            rows = self._warm
            need, elapsed = warmup_needed(
                np.array([r[1] for r in rows], dtype=np.float64),
                np.array([r[3] for r in rows], dtype=bool).reshape(len(rows),
                                                                   len(self.channels)),
                self.settings)
        out = []
        for i, ch in enumerate(self.channels):
            d = self._diagnosis(i)
            cb = self._cbs[i]
            run = self._runs[i]
            ts = run.trend_state
            if self._baseline is None:
                n_ok = sum(1 for r in self._warm if r[3][i])
                calib = {"baseline_needed": float(need[i]),
                         "reason": warmup_reason(elapsed, n_ok, self.settings)}
            else:
                calib = uncalibrated_reason(self._baseline, ch.key) if cb is None else {}
            out.append(ParameterHealth(
                parameter=ch.parameter, kind=d.kind, ready=d.ready,
                value=None if not math.isfinite(d.value) else d.value,
                level=None if ts is None else ts.level,
                slope=None if ts is None else ts.slope,
                slope_std=None if ts is None else ts.slope_std,
                level_std=None if ts is None else ts.level_std,
                excitation=None if not math.isfinite(d.excitation) else d.excitation,
                baseline=None if cb is None else cb.reference.mean,
                alarm_id=d.alarm_id,
                t_trusted=run.last_t if cb is not None else None,
                not_excited_since=run.gated_since,
                # set-aside samples are kept in time order: the latest tells
                outside_range=run.gated_since is not None and bool(run.aside)
                and run.aside[-1][0] >= run.gated_since,
                stale_after=None if cb is None else stale_after_for(cb, self.settings),
                **calib,
            ))
        return out

    # -- state -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, object]:
        """The full state as a JSON-ready dict (see :meth:`to_json`)."""
        return {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "labels": list(self.labels),
            "axes": None if self.axes is None else list(self.axes),
            "settings": self.settings.to_dict(),
            "causes": self.causes.to_dict(),
            "given_baseline": None if self._given_baseline is None
            else self._given_baseline.to_dict(),
            "baseline": None if self._baseline is None else self._baseline.to_dict(),
            "n_received": self._n_received,
            "last_t": self._last_t,
            "t0": self._t0,
            "nonfinite": [int(x) for x in self._nonfinite],
            "bin_label": self._bin_label,
            "sums": [[float(x) for x in row] for row in self._sums],
            "aside": list(self._aside),
            "has_var": self._has_var,
            "sum_t": self._sum_t,
            "n_raw": self._n_raw,
            "last_bin_t": self._last_bin_t,
            "warm": [[r[0], r[1], [_enc(float(x)) for x in r[2]], [bool(x) for x in r[3]],
                      [_enc(float(x)) for x in r[4]],
                      None if r[5] is None else [_enc(float(x)) for x in r[5]]]
                     for r in self._warm],
            "runs": [r.to_dict() for r in self._runs],
            "book": self._book.to_dict(),
        }

    def to_json(self) -> str:
        """The full state as JSON text (finite floats only; exact round trip)."""
        return json.dumps(self.to_dict(), allow_nan=False, separators=(",", ":"))

    @classmethod
    def from_dict(cls, d: Mapping) -> Monitor:
        """Resume from :meth:`to_dict` output.

        Raises
        ------
        ValueError
            Not a monitor state, an unsupported format version, or a malformed state.
        """
        if not isinstance(d, Mapping) or d.get("format") != STATE_FORMAT:
            msg = f"state must be a torquewatch monitor state (format {STATE_FORMAT!r})"
            raise ValueError(msg)
        if d.get("version") not in READABLE_VERSIONS:
            msg = (f"monitor state format version {d.get('version')!r} is not supported; "
                   f"this torquewatch reads versions {list(READABLE_VERSIONS)}")
            raise ValueError(msg)
        try:
            given = d["given_baseline"]
            mon = cls(
                d["labels"],
                settings=MonitorSettings.from_dict(d["settings"]),
                baseline=None if given is None else Baseline.from_dict(given),
                causes=CauseTable.from_dict(d["causes"]),
                axes=d["axes"],
            )
            mon._set_baseline(None if d["baseline"] is None
                              else Baseline.from_dict(d["baseline"]))
            mon._n_received = int(d["n_received"])
            mon._last_t = None if d["last_t"] is None else float(d["last_t"])
            mon._t0 = None if d["t0"] is None else float(d["t0"])
            mon._nonfinite = np.array(d["nonfinite"], dtype=np.int64)
            mon._bin_label = None if d["bin_label"] is None else int(d["bin_label"])
            mon._sums = [[float(x) for x in row] for row in d["sums"]]
            mon._aside = [bool(x) for x in d.get("aside", [False] * len(mon.channels))]
            mon._has_var = bool(d["has_var"])
            mon._sum_t = float(d["sum_t"])
            mon._n_raw = int(d["n_raw"])
            mon._last_bin_t = None if d["last_bin_t"] is None else float(d["last_bin_t"])
            mon._warm = [(int(r[0]), float(r[1]), np.array([_dec(x) for x in r[2]]),
                          np.array(r[3], dtype=bool), np.array([_dec(x) for x in r[4]]),
                          None if r[5] is None else np.array([_dec(x) for x in r[5]]))
                         for r in d["warm"]]
            runs = d["runs"]
            if len(runs) != len(mon.channels) or any(
                len(row) != len(mon.channels) for row in mon._sums
            ) or len(mon._sums) != 6:
                msg = "monitor state does not match its labels (channel count)"
                raise ValueError(msg)
            mon._runs = [_Run.from_dict(r, mon.settings.window_samples) for r in runs]
            if d["version"] == 1:  # no stretch times: a gated channel's began at the last bin
                for run in mon._runs:
                    run.gated_since = mon._last_bin_t if run.gated else None
            mon._book.load(d["book"])
        except (KeyError, TypeError, IndexError) as exc:
            msg = f"monitor state is malformed: {type(exc).__name__}: {exc}"
            raise ValueError(msg) from exc
        return mon

    @classmethod
    def from_json(cls, text: str) -> Monitor:
        """Resume from :meth:`to_json` output; refuses unparsable or foreign states."""
        try:
            d = json.loads(text)
        except (json.JSONDecodeError, TypeError) as exc:
            msg = f"monitor state is not valid JSON: {exc}"
            raise ValueError(msg) from exc
        return cls.from_dict(d)


def _events(book: AlarmBook, ch: Channel, cb: ChannelBaseline, run: _Run, alarm: bool,
            direction: int, onset_n: int, n: int, t: float, z: float, g: tuple[float, float],
            trend: TrendState | None, window_samples: int, changed: list[Alarm]) -> None:
    """Detection and clearing for one monitored sample (shared with the batch path).

    A detection the book does not accept (its change does not reach min_change yet) is
    pending: it is offered again on every following sample, with its onset, while the
    CUSUM statistic of its direction stays above zero (`g` = (g_up, g_down)), so that
    a growing change is alarmed as soon as it reaches min_change rather than at the
    next crossing of the restarted statistic.
    """
    if alarm:
        changed.extend(book.detect(ch, cb, t=t, direction=direction, onset_n=onset_n,
                                   n_now=n, window=run.window(window_samples), trend=trend))
        run.g_ret[direction] = 0.0
        run.ret_start[direction] = -1
        accepted = book.is_active(ch, "up" if direction > 0 else "down")
        run.pending[direction] = -1 if accepted else onset_n
    for d in (1, -1):
        if run.pending[d] < 0 or (alarm and d == direction):
            continue
        if (g[0] if d > 0 else g[1]) <= 0.0:
            run.pending[d] = -1
            continue
        changed.extend(book.detect(ch, cb, t=t, direction=d, onset_n=run.pending[d],
                                   n_now=n, window=run.window(window_samples), trend=trend))
        if book.is_active(ch, "up" if d > 0 else "down"):
            run.pending[d] = -1
    for d in (1, -1):
        if (alarm and d == direction) or not book.is_active(ch, "up" if d > 0 else "down"):
            continue
        g_prev = run.g_ret[d]
        g = return_step(g_prev, z, cb.design.drift, d)
        if g > 0.0 and g_prev == 0.0:
            run.ret_start[d] = n
        elif g == 0.0:
            run.ret_start[d] = -1
        if g > cb.design.threshold and _back(run, cb, d, run.ret_start[d], n, window_samples):
            cleared = book.clear(ch, d, t)
            if cleared is not None:
                changed.append(cleared)
            run.window_from = run.ret_start[d] if run.ret_start[d] >= 0 else n
            g = 0.0
            run.ret_start[d] = -1
        run.g_ret[d] = g


def _back(run: object, cb: ChannelBaseline, direction: int, n_from: int, n: int,
          window_samples: int) -> bool:
    """The level since the return began is back within half the designed change.

    The mean of the monitored values since the return statistic left zero (as far as
    the window reaches), x_bar, must satisfy d (x_bar - mu) < min_change_used / 2: the
    return CUSUM runs on prewhitened innovations, which a burst (a wiggle after a
    change) can drive without the level having come back.
    """
    lo = max(n_from if n_from >= 0 else n, n - window_samples + 1)
    xs = run.values(lo, n)
    if not xs:
        return True
    mean = math.fsum(xs) / len(xs)
    return direction * (mean - cb.reference.mean) < 0.5 * cb.design.min_change_used


def stale_after_for(cb: ChannelBaseline, settings: MonitorSettings) -> float:
    """Staleness age of a calibrated channel [s] (:mod:`monitor.settings`).

    ``settings.stale_after`` if given; else max(tau, ARL1 T_s): tau the estimates'
    correlation time, ARL1 the designed CUSUM's average run length [samples] at a
    shift of the smallest change (z mean 2k, Siegmund's approximation) and T_s the
    sample period.
    """
    if settings.stale_after is not None:
        return float(settings.stale_after)
    k, h = cb.design.drift, cb.design.threshold
    arl1 = siegmund_arl(k, h, shift=2.0 * k)
    delay = arl1 * cb.design.sample_period if math.isfinite(arl1) else 0.0
    return max(correlation_time(cb), delay)


def warmup_reason(elapsed: float, n_excited: int, settings: MonitorSettings) -> str:
    """Plain words for a channel whose automatic baseline is being collected."""
    return (f"the baseline is being collected: {elapsed:.4g} s of "
            f"{settings.baseline_duration:.4g} s, {n_excited} excited samples "
            f"(at least {MIN_SAMPLES} needed)")


def uncalibrated_reason(baseline: Baseline, key: str) -> dict[str, object]:
    """baseline_needed and reason of a channel the baseline could not calibrate."""
    why = baseline.uncalibrated.get(key, "not in the given baseline")
    need = baseline.needed.get(key)
    if need is not None:
        why += f" (calibrate again with {need:.4g} s more of excited baseline)"
    return {"baseline_needed": need, "reason": why}


def _health(channels: Sequence[Channel], params: list[ParameterHealth],
            alarms: tuple[Alarm, ...], t: float | None) -> Health:
    axes: list[str] = []
    for c in channels:
        if c.axis not in axes:
            axes.append(c.axis)
    out = []
    for axis in axes:
        ps = tuple(p for c, p in zip(channels, params, strict=True) if c.axis == axis)
        out.append(axis_health(axis, ps, alarms, t=t))
    return Health(t=t, axes=tuple(out), alarms=alarms)
