"""Batch paths: replay a detector over a series, or a whole monitor over arrays.

* :func:`replay` feeds a detector sample by sample and returns its states; for a
  :class:`~monitor.cusum.Cusum` with a known reference the prewhitening is
  vectorized (same operations, same numbers), and the detector is left in the
  state the loop would leave it in.
* :func:`replay_monitor` runs the :class:`~monitor.monitor.Monitor` pipeline over
  whole arrays of one run: binning, gating and prewhitening are vectorized, the
  CUSUM and trend recurrences run as tight loops, and the alarm bookkeeping is the
  monitor's own, called with the same events in the same order. It gives the alarms
  of the streaming monitor fed with the same samples (then flushed).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np

from ._aggregate import bin_indices, binned_sums
from ._book import AlarmBook, Window
from ._types import FloatArray
from .alarm import Alarm
from .baseline import (
    Baseline,
    _aggregate_run,
    _Bins,
    _fit_from_bins,
    check_inputs,
    check_times,
    motion_terms,
    restart_flags,
    warmup_needed,
    warn_nonfinite,
)
from .channels import Channel, channel_sources, monitored_channels
from .classify import FaultKind
from .cusum import Cusum, CusumState, _cusum_kernel
from .determination import CauseTable
from .health import Health, ParameterHealth
from .monitor import (
    Monitor,
    _events,
    _health,
    stale_after_for,
    uncalibrated_reason,
    warmup_reason,
)
from .reference import whiten
from .settings import MonitorSettings
from .trend import TrendResult, TrendState, _filter_trend_batch, smooth_trend


def replay(detector: object, xs: Iterable[float]) -> list:
    """States of `detector` after each sample of `xs` (the loop ``[update(x) ...]``).

    Examples
    --------
    >>> import numpy as np
    >>> from monitor.reference import Reference
    >>> ref = Reference(mean=0.0, coefficients=((), (0.5,)), innovation_var=(1.0, 0.75),
    ...                 n_samples=1000, phi_sum_se=0.0)
    >>> xs = np.random.default_rng(0).normal(0.0, 1.0, 50) + 2.0 * (np.arange(50) > 30)
    >>> fast = replay(Cusum(drift=0.5, threshold=4.0, reference=ref), xs)
    >>> det = Cusum(drift=0.5, threshold=4.0, reference=ref)
    >>> fast == [det.update(x) for x in xs]
    True
    """
    if isinstance(detector, Cusum) and detector.reference is not None:
        return _replay_cusum(detector, np.asarray(list(xs), dtype=np.float64))
    return [detector.update(float(x)) for x in xs]


def _replay_cusum(det: Cusum, xs: FloatArray) -> list[CusumState]:
    if not np.all(np.isfinite(xs)):
        i = int(np.argmax(~np.isfinite(xs)))
        msg = f"x must be finite, got {xs[i]!r} at index {i}"
        raise ValueError(msg)
    ref = det.reference
    hist = list(det._history)
    u = np.concatenate((np.array(hist, dtype=np.float64), xs - ref.mean))
    z = whiten(ref, u, center=False)[len(hist):]
    n0 = det._n_seen
    gu, gd, dirs, onsets, final = _cusum_kernel(z.tolist(), det.drift, det.threshold,
                                                det._g_up, det._g_down, det._up_start,
                                                det._down_start, n0)
    states = [
        CusumState(n0 + k + 1, True, gu[k], gd[k], dirs[k] != 0, float(z[k]), dirs[k], onsets[k])
        for k in range(xs.size)
    ]
    # leave the detector where the loop would: history, statistics, starts, count
    if xs.size:
        det._history = u[u.size - ref.order:].tolist() if ref.order else []
        det._n_seen = n0 + xs.size
        det._g_up, det._g_down, det._up_start, det._down_start = final
    return states


def states_to_frame(states: Sequence[object]):
    """A pandas DataFrame with one row per state (``dataclasses.asdict``).

    Examples
    --------
    >>> from monitor.trend import TrendState
    >>> states_to_frame([TrendState(1.0, 0.0, 0.1, 0.5, 0.2)]).columns.tolist()
    ['level', 'slope', 'slope_std', 'nis', 'level_std']
    """
    import pandas as pd  # pandas only at the edges

    return pd.DataFrame([asdict(s) for s in states])


@dataclass(frozen=True, slots=True, eq=False)
class MonitorResult:
    """Output of :func:`replay_monitor`: alarms, final health and per-sample series.

    Arrays have shape (n_bins,) or (n_bins, n_channels) (channels in ``keys`` order);
    nan where a channel was not evaluated (gated, or during the baseline).

    Attributes
    ----------
    t : ndarray
        Times of the monitored samples (bins) [s].
    keys : tuple of str
        Channel keys.
    value, excitation : ndarray
        Monitored value [parameter unit] and bin excitation.
    valid : ndarray of bool
        Sample used (finite and excited).
    z, g_up, g_down : ndarray
        Whitened innovation and CUSUM statistics [z units].
    level, slope, slope_std : ndarray
        Filtered Kalman trend.
    alarms : tuple of Alarm
    health : Health
    baseline : Baseline or None
    n_baseline_bins : int
        Leading bins that formed the automatic baseline (0 with a given baseline).
    """

    t: FloatArray
    keys: tuple[str, ...]
    value: FloatArray
    excitation: FloatArray
    valid: FloatArray
    z: FloatArray
    g_up: FloatArray
    g_down: FloatArray
    level: FloatArray
    slope: FloatArray
    slope_std: FloatArray
    alarms: tuple[Alarm, ...]
    health: Health
    baseline: Baseline | None
    n_baseline_bins: int

    def __post_init__(self) -> None:
        for name in ("t", "value", "excitation", "valid", "z", "g_up", "g_down", "level",
                     "slope", "slope_std"):
            getattr(self, name).setflags(write=False)

    def smoothed_trend(self, key: str) -> TrendResult:
        """RTS-smoothed trend of one channel over its valid samples (filterpy RTS)."""
        if self.baseline is None or key not in self.baseline.keys:
            known = () if self.baseline is None else self.baseline.keys
            msg = f"key must be a calibrated channel {known}, got {key!r}"
            raise ValueError(msg)
        c = self.keys.index(key)
        ok = self.valid[:, c]
        cb = self.baseline.channel(key)
        return smooth_trend(self.t[ok], self.value[ok, c], cb.trend_noise,
                            sample_period=self.baseline.sample_period)

    def to_frame(self):
        """pandas DataFrame: ``t`` and per channel value, excitation, z, g_up, g_down,
        level, slope; ``df.attrs["units"]`` names the units."""
        import pandas as pd  # pandas only at the edges

        cols: dict[str, FloatArray] = {"t": self.t}
        units = {"t": "s"}
        for c, key in enumerate(self.keys):
            for name, unit in (("value", "parameter unit"), ("excitation", "1"),
                               ("z", "z units"), ("g_up", "z units"), ("g_down", "z units"),
                               ("level", "parameter unit"), ("slope", "parameter unit/s")):
                cols[f"{name}_{key}"] = getattr(self, name)[:, c]
                units[f"{name}_{key}"] = unit
        df = pd.DataFrame(cols)
        df.attrs["units"] = units
        return df


class _BatchRun:
    """The part of the monitor's per-channel runtime that :func:`_events` touches."""

    def __init__(self, x: FloatArray) -> None:
        self.g_ret = {1: 0.0, -1: 0.0}
        self.ret_start = {1: -1, -1: -1}
        self.pending = {1: -1, -1: -1}
        self.window_from = 0
        self.n_now = 0
        self._x = x.tolist()

    def values(self, lo: int, hi: int) -> list[float]:
        return self._x[max(lo, 0):hi + 1]

    def window(self, n_keep: int) -> tuple[int, int, int]:
        return (self.n_now, self.window_from, n_keep)


class _Recorder:
    """Stands in for the alarm book in a per-channel pass and records the events.

    Whether a record of the channel is active depends only on the channel's own
    detections (opened if the book accepts them: :meth:`AlarmBook.accepts`, a function
    of the channel's window) and clears, so the pass can run channel by channel; the
    events are applied to the real book afterwards in the streaming order.
    """

    def __init__(self, book: AlarmBook, window: Window) -> None:
        self.active = {1: False, -1: False}
        self.events: list[tuple] = []
        self.bin = 0
        self._book = book
        self._window = window

    def is_active(self, channel: Channel, dname: str) -> bool:
        return self.active[1 if dname == "up" else -1]

    def detect(self, channel: Channel, baseline, *, t, direction, onset_n, n_now, window,
               trend) -> list:
        self.events.append((self.bin, "detect", t, direction, onset_n, n_now, window))
        if not self.active[direction]:
            self.active[direction] = self._book.accepts(
                channel, baseline, t=t, direction=direction, onset_n=onset_n,
                window=_slice(self._window, window))
        return []

    def clear(self, channel: Channel, direction: int, t: float) -> None:
        self.active[direction] = False
        self.events.append((self.bin, "clear", t, direction))
        return None


def _set_aside(t: FloatArray, compared: FloatArray, channels: Sequence[Channel],
               settings: MonitorSettings, labels: FloatArray) -> FloatArray:
    """Bins (of `labels`) holding a sample not compared, per channel: (n_bins, n_ch)."""
    first, second = channel_sources(channels)
    aside = ~(compared[:, first] & compared[:, second])
    got, (count,) = binned_sums(bin_indices(t, settings.sample_period),
                                [aside.astype(np.float64)])
    return count[np.searchsorted(got, labels)] > 0


def _slice(win: Window, spec: tuple[int, int, int]) -> Window:
    """The window the streaming monitor holds: (n_now, window_from, n_keep) of `win`."""
    n_now, window_from, n_keep = spec
    lo = max(window_from, n_now - n_keep + 1)
    sel = slice(lo, n_now + 1)
    # the streaming monitor's set-aside deque: the latest n_keep before now
    end = int(np.searchsorted(win.aside_t, win.t[n_now]))
    start = max(int(np.searchsorted(win.aside_t, win.t[lo], side="right")), end - n_keep)
    aside = slice(start, max(start, end))
    return Window(n=win.n[sel], t=win.t[sel], x=win.x[sel], w=win.w[sel],
                  exc=win.exc[sel], start=win.start[sel], aside_t=win.aside_t[aside],
                  aside_x=win.aside_x[aside], aside_w=win.aside_w[aside])


def replay_monitor(
    t: FloatArray,
    theta: FloatArray,
    labels: Sequence[str],
    *,
    excitation: FloatArray | None = None,
    variance: FloatArray | None = None,
    settings: MonitorSettings | None = None,
    baseline: Baseline | None = None,
    causes: CauseTable | None = None,
    axes: Sequence[str] | None = None,
    flush: bool = True,
    compared: FloatArray | None = None,
) -> MonitorResult:
    """Run a fresh monitor over one run of estimates (the batch path).

    Parameters
    ----------
    t : ndarray, shape (n_samples,)
        Times [s], non-decreasing.
    theta : ndarray, shape (n_samples, n_params)
        Estimates in the order of `labels` (non-finite entries skipped with a warning).
    labels : sequence of str
    excitation, variance : ndarray, shape (n_samples, n_params), optional
    settings, baseline, causes, axes
        As for :class:`~monitor.monitor.Monitor`.
    flush : bool
        Evaluate the last, possibly incomplete bin (as :meth:`Monitor.flush`).
    compared : ndarray of bool, shape (n_samples, n_params), optional
        As for :meth:`Monitor.update`: False where an excited estimate is not compared
        (default all True).

    Returns
    -------
    MonitorResult

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> rng = np.random.default_rng(2)
    >>> t = np.arange(0.0, 180.0, 0.1)
    >>> noise = lfilter([0.2], [1.0, -0.8], rng.normal(0.0, 0.05, t.size))
    >>> theta = (5.0 + noise + 1.0 * (t >= 120.0))[:, None]
    >>> res = replay_monitor(t, theta, ["coulomb_x"], settings=MonitorSettings(
    ...     parameters=("coulomb",), sample_period=None))
    >>> [(a.parameter, str(a.kind), round(a.onset, 1)) for a in res.alarms]
    [('coulomb', 'break', 120.0)]
    """
    settings = MonitorSettings() if settings is None else settings
    channels = monitored_channels(labels, settings.parameters, axes=axes)
    if not channels:
        msg = f"labels contain no monitored parameter {settings.parameters}, got {list(labels)}"
        raise ValueError(msg)
    if baseline is not None:  # the same checks as the streaming monitor
        Monitor(labels, settings=settings, baseline=baseline, axes=axes)
    t, theta, excitation, variance = check_inputs(t, theta, excitation, variance, len(labels))
    check_times(t)
    causes = CauseTable.default() if causes is None else causes
    c_n = len(channels)
    if compared is not None:
        compared = np.asarray(compared, dtype=bool)
        if compared.shape != theta.shape:
            msg = f"compared must have shape {theta.shape}, got {compared.shape}"
            raise ValueError(msg)
    if t.size:
        bins = _aggregate_run(t, theta, excitation, variance, channels, settings, flush=flush)
        warn_nonfinite(channels, bins.nonfinite, bins.first_bad_t, stacklevel=2)
        if compared is not None:
            bins = replace(bins, valid=bins.valid & ~_set_aside(t, compared, channels,
                                                                 settings, bins.labels))
    else:
        bins = _Bins(labels=np.zeros(0, dtype=np.int64), t=np.zeros(0),
                     value=np.zeros((0, c_n)), valid=np.zeros((0, c_n), dtype=bool),
                     excitation=np.zeros((0, c_n)), variance=None, nonfinite=np.zeros(c_n),
                     first_bad_t=None)
    m = bins.t.size
    warm_end = 0
    if baseline is None and m:
        reach = np.nonzero(bins.t - bins.t[0] >= settings.baseline_duration)[0]
        if reach.size:
            warm_end = int(reach[0]) + 1
            head = _Bins(labels=bins.labels[:warm_end], t=bins.t[:warm_end],
                         value=bins.value[:warm_end], valid=bins.valid[:warm_end],
                         excitation=bins.excitation[:warm_end],
                         variance=None if bins.variance is None else bins.variance[:warm_end],
                         nonfinite=np.zeros(c_n), first_bad_t=None)
            baseline = _fit_from_bins(channels, [head], settings)
        else:
            warm_end = m
    book = AlarmBook(channels, causes, settings)
    shape = (m, c_n)
    z_all = np.full(shape, np.nan)
    gu_all = np.full(shape, np.nan)
    gd_all = np.full(shape, np.nan)
    trend = tuple(np.full(shape, np.nan) for _ in range(5))
    calibrated = [None] * c_n
    if baseline is not None:
        calibrated = [baseline.channel(ch.key) if ch.key in baseline.keys else None
                      for ch in channels]
        if m and any(cb is not None and cb.motion is not None for cb in calibrated):
            # like with like (monitor.motion): every bin, the baseline's too, is
            # watched at the baseline's average motion
            offsets, covered = motion_terms(baseline, channels, bins.excitation)
            bins = replace(bins, value=bins.value - offsets, valid=bins.valid & covered)
    if baseline is not None and m:
        period = baseline.sample_period
        weights = np.ones(shape)
        if bins.variance is not None:
            for c, cb in enumerate(calibrated):
                if cb is not None and cb.variance_ref is not None:
                    var = bins.variance[:, c]
                    ok = np.isfinite(var) & (var > 0)
                    weights[:, c] = np.where(ok, var / cb.variance_ref, 1.0)
        use = bins.valid & np.array([cb is not None for cb in calibrated])[None, :]
        starts = restart_flags(bins.labels, bins.t, bins.valid, period, settings.max_gap_factor)
        noises = [cb.trend_noise if cb is not None else None for cb in calibrated]
        trend = _filter_trend_batch(
            bins.t, np.where(use, bins.value, 0.0), use,
            np.array([n.measurement_var if n else 1.0 for n in noises]),
            np.array([n.level_density if n else 0.0 for n in noises]),
            np.array([n.slope_density if n else 0.0 for n in noises]),
            np.full(c_n, period), weights,
        )
        events: list[tuple] = []
        windows: list[Window] = []
        for c, (ch, cb) in enumerate(zip(channels, calibrated, strict=True)):
            if cb is None:
                continue
            idx = np.nonzero(bins.valid[:, c])[0]
            if idx.size == 0:
                continue
            x = bins.value[idx, c]
            w = weights[idx, c]
            st = starts[idx, c]
            aside = np.nonzero(~bins.valid[:, c] & np.isfinite(bins.value[:, c])
                               & (np.arange(m) >= warm_end))[0]
            windows.append(Window(n=np.arange(idx.size), t=bins.t[idx], x=x, w=w,
                                  exc=bins.excitation[idx, c], start=st,
                                  aside_t=bins.t[aside], aside_x=bins.value[aside, c],
                                  aside_w=weights[aside, c]))
            det = idx >= warm_end
            offset = int(np.count_nonzero(~det))
            if not det.any():
                continue
            d_idx = idx[det]
            d_start = st[det].copy()
            d_start[0] = True  # a fresh detector: empty predictor history
            z = whiten(cb.reference, x[det], weights=w[det], starts=d_start)
            gu, gd, dirs, onsets, _ = _cusum_kernel(z.tolist(), cb.design.drift,
                                                    cb.design.threshold, offset=0)
            z_all[d_idx, c] = z
            gu_all[d_idx, c] = gu
            gd_all[d_idx, c] = gd
            rec = _Recorder(book, windows[-1])
            run = _BatchRun(x)
            zl = z.tolist()
            for k in range(d_idx.size):
                alarm = dirs[k] != 0
                if not alarm and not (rec.active[1] or rec.active[-1]
                                      or run.pending[1] >= 0 or run.pending[-1] >= 0):
                    continue
                rec.bin = int(d_idx[k])
                run.n_now = offset + k
                _events(rec, ch, cb, run, alarm, dirs[k], offset + onsets[k], offset + k,
                        float(bins.t[d_idx[k]]), zl[k], (gu[k], gd[k]), None,
                        settings.window_samples, [])
            for e in rec.events:
                events.append((e[0], c, len(events), e, len(windows) - 1))
        events.sort(key=lambda e: (e[0], e[1], e[2]))
        for i_bin, c, _, e, wi in events:
            ch, cb = channels[c], calibrated[c]
            if e[1] == "detect":
                _, _, t_e, direction, onset_n, n_now, spec = e
                window = _slice(windows[wi], spec)
                ts = TrendState(*(float(a[i_bin, c]) for a in trend))
                # at the channel's last sample of a history replayed to its end nothing
                # later can confirm a change seen there alone (AlarmBook.detect)
                book.detect(ch, cb, t=t_e, direction=direction, onset_n=onset_n,
                            n_now=n_now, window=window, trend=ts,
                            final=flush and t_e >= float(windows[wi].t[-1]))
            else:
                book.clear(ch, e[3], e[2])
    health = _batch_health(channels, bins, calibrated, baseline, trend, book, settings)
    return MonitorResult(
        t=bins.t, keys=tuple(ch.key for ch in channels), value=bins.value,
        excitation=bins.excitation, valid=bins.valid, z=z_all, g_up=gu_all, g_down=gd_all,
        level=trend[0], slope=trend[1], slope_std=trend[2], alarms=tuple(book.alarms),
        health=health, baseline=baseline, n_baseline_bins=warm_end,
    )


def _batch_health(channels: Sequence[Channel], bins: _Bins, calibrated: list,
                  baseline: Baseline | None, trend: tuple, book: AlarmBook,
                  settings: MonitorSettings) -> Health:
    params = []
    m = bins.t.size
    if baseline is None:
        need, elapsed = warmup_needed(bins.t, bins.valid.reshape(m, len(channels)), settings)
    for c, ch in enumerate(channels):
        cb = calibrated[c]
        kind, alarm_id = book.channel_kind(ch)
        gated = bool(m) and not bool(bins.valid[-1, c])
        if gated or (cb is None and baseline is not None):
            kind = FaultKind.INSUFFICIENT_EXCITATION
        ok = np.nonzero(np.isfinite(trend[0][:, c]))[0]
        last = int(ok[-1]) if ok.size else None
        value = float(bins.value[-1, c]) if m and not gated else math.nan
        exc = float(bins.excitation[-1, c]) if m else math.nan
        valid_idx = np.nonzero(bins.valid[:, c])[0]
        since, outside = None, False
        if gated:
            first = int(valid_idx[-1]) + 1 if valid_idx.size else 0
            since = float(bins.t[first])
            outside = bool(np.isfinite(bins.value[first:, c]).any())  # set aside
        if baseline is None:
            calib = {"baseline_needed": float(need[c]),
                     "reason": warmup_reason(elapsed, int(valid_idx.size), settings)}
        else:
            calib = uncalibrated_reason(baseline, ch.key) if cb is None else {}
        params.append(ParameterHealth(
            parameter=ch.parameter, kind=kind, ready=cb is not None,
            value=value if math.isfinite(value) else None,
            level=None if last is None else float(trend[0][last, c]),
            slope=None if last is None else float(trend[1][last, c]),
            slope_std=None if last is None else float(trend[2][last, c]),
            level_std=None if last is None else float(trend[4][last, c]),
            excitation=exc if math.isfinite(exc) else None,
            baseline=None if cb is None else cb.reference.mean,
            alarm_id=alarm_id,
            t_trusted=float(bins.t[valid_idx[-1]]) if cb is not None and valid_idx.size
            else None,
            not_excited_since=since,
            outside_range=outside,
            stale_after=None if cb is None else stale_after_for(cb, settings),
            unconfirmed=book.unconfirmed.get(ch.key),
            **calib,
        ))
    return _health(channels, params, tuple(book.alarms), float(bins.t[-1]) if m else None)
