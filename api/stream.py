"""Per-machine streaming: incremental identification and monitoring, persisted per batch.

A machine is fed one of two ways (fixed by its first accepted batch):

``samples``
    t, q, f per axis: an :class:`estimator.identify.IdentificationStream` (the model of
    the machine config, :func:`api.machine_config.model_plan`) gives one estimate per
    identification window of ``[identification] window`` seconds, on the grid of the
    stream's first sample, exactly the windows ``analyze`` gives on the same recording.
    Each completed window feeds the :class:`monitor.Monitor` once (time = the window's
    midpoint, weight = the estimate's variance, a parameter with infinite std counts as
    not excited), as ``analyze`` does. The sampling period is that of the first batch.
    Excitation is relative to the motion of the baseline (the batch fit of its first
    ``[baseline] duration`` seconds of samples, u_i / n per parameter), as analyze's is
    to its first run's first 300 s: the windows are taken once those samples are in.
``estimates``
    t and theta_hat per label (with optional variance and excitation), from a drive's
    own adaptive controller: every sample updates the monitor.

The monitor's baseline is the first ``[baseline] duration`` d seconds of the stream (the
monitor's own ``baseline_duration`` when the config does not set one), by analyze's rule:
the windows whose end is at most d after the first window's start. The windows are kept
until the first window past that arrives; then the monitor is made with the baseline
span of analyze (midpoint of the last baseline window minus that of the first) and is
given them all, so its calibration is the one analyze computes on the same recording.

Model check (:mod:`api.model_check`, as analyze): a batch fit of the first
``[baseline] duration`` seconds of samples is checked once they are in; an
axis whose model does not explain its force gets status ``model_mismatch`` with the
check's figures and advice, and no break or wear alarm (its alarms are withheld, not
stored). Every axis dict carries ``model_check`` once it is known.

analyze's gating (:mod:`api.analysis`, its functions on the stream's windows), so that
the stream answers as analyze on the same recording: windows after the baseline whose
RMS speed (api.runs' rule, per raw window of the samples) is outside the baseline's
range widened by 10 %, or whose speed spread (the coefficient of variation of the
0.1-s RMS speeds the window covers, api.analysis.speed_spread) is outside the
baseline's, count as not excited (``outside_operating_range``; the range is
``MachineState.operating_range``); ``stale_after``, unless configured, is analyze's
(``stale_after_from``, from the baseline's windows); the monitor's health is read as analyze
reads it (``trusted_health``): the baseline's own step test turns an axis whose
baseline holds a persistent change (a fault inside the baseline, which the monitor,
calibrated on it, cannot see) into ``not_enough_baseline`` with ``baseline_change``;
stale estimates into ``not_excited``. The windows fed to the monitor are kept for it
(the baseline and the latest HISTORY_WINDOWS after it). Not yet: ``not_modelled`` for
serial arms (analyze knows them by their file format; a stream has none).

State: the identification stream is saved as a pickle (its arrays and counters, exact
to the bit) and the monitor as its own JSON form (:meth:`monitor.Monitor.to_json`, an
exact round trip). :class:`StreamService` writes both, with the batch's estimates,
alarms and the recomputed health document, in one transaction per batch, so that a
batch acknowledged with 2xx is never lost and a restarted service continues exactly
where it stopped.
"""

from __future__ import annotations

import json
import math
import pickle
import threading
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import sqlalchemy as sa

from estimator.identify import IdentificationStream
from monitor import Monitor
from monitor.health import FAULT_STATUSES

from ._json import json_clean
from ._types import FloatArray
from .machine_config import MachineConfig, machine_config_from_mapping, model_plan
from .model_check import check_model
from .runs import PROFILE_PERIOD, _add_binned
from .store import Store, alarms, estimates, machines

#: Layout of the pickled identification state (bump when IdentificationStream changes).
STREAM_STATE_VERSION = 3
_RETRIES = 50
#: Windows after the baseline kept for analyze's gating (the baseline's step test reads
#: the level after the baseline on them; the operating range's share): the state is
#: written with every batch, so it is bounded; 1800 windows = 1 h at 2 s (a stream
#: longer than that is tested against its latest hour, analyze against all of it).
HISTORY_WINDOWS = 1800
#: Least estimates in a baseline (the monitor's minimum for a noise model), unless
#: ``[baseline] min_samples`` says otherwise.
BASELINE_SAMPLES = 20


class BatchError(ValueError):
    """A rejected batch: `loc` names the field (and index), `msg` what is wrong."""

    def __init__(self, loc: Sequence[str | int], msg: str) -> None:
        super().__init__(msg)
        self.loc = tuple(loc)
        self.msg = msg


class NotFound(KeyError):
    """Unknown machine or alarm."""


class Conflict(ValueError):
    """The request conflicts with the resource's state (409)."""


# -- per-machine state ------------------------------------------------------------------
def monitor_settings(config: MachineConfig):  # noqa: ANN201 (MonitorSettings)
    """The monitor settings of a stream: the config's, baseline from [baseline] duration."""
    if config.baseline_duration is None:
        return config.monitor
    return replace(config.monitor, baseline_duration=config.baseline_duration)


def baseline_duration(config: MachineConfig) -> float:
    """Seconds of the stream that calibrate the monitor: [baseline] duration, else the
    monitor's own default (MonitorSettings.baseline_duration)."""
    d = config.baseline_duration
    return float(config.monitor.baseline_duration if d is None else d)


def stream_window(config: MachineConfig) -> float:
    """Identification window of a stream [s]: ``[identification] window``, else the
    longest of 0.5, 1, 2, 5, 10 s that gives ``[baseline] min_samples`` estimates in the
    baseline duration (0.5 s if none does): a stream cannot look at its whole
    recording as analyze does to choose one. Overlapping windows (``window_step``) are
    analyze's only: the stream's speed gating reads one raw window per estimate."""
    if config.window_step is not None and config.window_step != config.window:
        msg = (f"[identification] window_step = {config.window_step:g} s: overlapping "
               "windows are not supported for streams yet; give window alone")
        raise ValueError(msg)
    if config.window is not None:
        return float(config.window)
    least = config.baseline_min_samples or BASELINE_SAMPLES
    per = baseline_duration(config) / least
    return max([w for w in (0.5, 1.0, 2.0, 5.0, 10.0) if w <= per], default=0.5)


def _axis_units(config: MachineConfig, axes: Sequence[str]) -> tuple[str, ...]:
    units = config.model.axis_units
    if units is None:
        return tuple("m" for _ in axes)
    if isinstance(units, str):
        return tuple(units for _ in axes)
    return tuple(str(units.get(a, "m")) for a in axes)


@dataclass(eq=False)
class MachineState:
    """The in-memory state of one machine's stream (see the module doc)."""

    config: MachineConfig
    mode: str | None = None
    axes: tuple[str, ...] | None = None
    stream: IdentificationStream | None = None
    monitor: Monitor | None = None
    t_last: float | None = None
    n_samples: int = 0
    units: tuple[str, ...] = ()
    pending: list = field(default_factory=list)
    base_t0: float | None = None
    t_end_last: float | None = None
    base_fit: IdentificationStream | None = None
    model_check: dict | None = None
    t_first: float | None = None
    # analyze's gating (module doc): raw-window speed sums, from raw window speed_j0 on
    speed_j0: int = 0
    speed_sum: FloatArray = field(default_factory=lambda: np.zeros(0))
    speed_n: FloatArray = field(default_factory=lambda: np.zeros(0))
    q_prev: FloatArray | None = None
    # ... and the speed profile's bin sums (api.runs.PROFILE_PERIOD bins), from bin prof_j0
    prof_j0: int = 0
    prof_sum: FloatArray = field(default_factory=lambda: np.zeros(0))
    prof_n: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: the windows fed to the monitor: t_mid, theta, excitation (as fed), variance,
    #: speed, speed spread
    hist: dict | None = None
    base_n: int = 0
    operating_range: dict | None = None
    stale_after: float | None = None
    base_info: tuple | None = None
    _trusted: tuple | None = field(default=None, repr=False, compare=False)

    # -- persistence --------------------------------------------------------------------
    def dump_stream(self) -> bytes | None:
        """Pickle of the identification state (None before the first samples batch)."""
        if self.stream is None and self.mode is None:
            return None
        return pickle.dumps({"version": STREAM_STATE_VERSION, "axes": self.axes,
                             "stream": self.stream, "units": self.units,
                             "pending": self.pending, "base_t0": self.base_t0,
                             "t_end_last": self.t_end_last, "base_fit": self.base_fit,
                             "model_check": self.model_check, "t_first": self.t_first,
                             "speed": (self.speed_j0, self.speed_sum, self.speed_n,
                                       self.q_prev),
                             "profile": (self.prof_j0, self.prof_sum, self.prof_n),
                             "hist": self.hist, "base_n": self.base_n,
                             "operating_range": self.operating_range,
                             "stale_after": self.stale_after,
                             "base_info": self.base_info},
                            protocol=pickle.HIGHEST_PROTOCOL)

    def dump_monitor(self) -> str | None:
        """The monitor's JSON state (None before the first estimates)."""
        return None if self.monitor is None else self.monitor.to_json()

    @classmethod
    def load(cls, config: MachineConfig, mode: str | None, stream_state: bytes | None,
             monitor_state: str | None, t_last: float | None, n_samples: int) -> MachineState:
        """Rebuild from the stored columns."""
        st = cls(config=config, mode=mode, t_last=t_last, n_samples=int(n_samples))
        if stream_state is not None:
            d = pickle.loads(stream_state)  # noqa: S301 (written by this service only)
            if d.get("version") != STREAM_STATE_VERSION:
                msg = (f"stream state version {d.get('version')!r} is not supported "
                       f"(this torquewatch reads {STREAM_STATE_VERSION})")
                raise ValueError(msg)
            st.axes, st.stream, st.units = d["axes"], d["stream"], tuple(d["units"])
            st.pending, st.base_t0, st.t_end_last = d["pending"], d["base_t0"], d["t_end_last"]
            st.base_fit, st.model_check = d["base_fit"], d["model_check"]
            st.t_first = d["t_first"]
            st.speed_j0, st.speed_sum, st.speed_n, st.q_prev = d["speed"]
            # a state written before the speed spread: its windows have none (NaN), and
            # a baseline without it is not checked for it
            st.prof_j0, st.prof_sum, st.prof_n = d.get("profile", (0, np.zeros(0),
                                                                    np.zeros(0)))
            st.pending = [(*x[:7], np.full(np.shape(x[0]), np.nan), x[7]) if len(x) == 8
                          else x for x in st.pending]  # windows kept before calibration
            st.hist, st.base_n = d["hist"], d["base_n"]
            if st.hist is not None and "spread" not in st.hist:
                st.hist["spread"] = np.full(st.hist["t"].shape, np.nan)
            st.operating_range, st.stale_after = d["operating_range"], d["stale_after"]
            st.base_info = d["base_info"]
        if monitor_state is not None:
            st.monitor = Monitor.from_json(monitor_state)
        return st

    # -- samples ------------------------------------------------------------------------
    def _configured_axes(self) -> tuple[str, ...] | None:
        if self.axes is not None:
            return self.axes
        return None if self.config.model.axes is None else tuple(self.config.model.axes)

    def ingest_samples(self, t: FloatArray, axes: Mapping[str, Mapping[str, object]]
                       ) -> tuple[list[dict], list]:
        """Validate and consume a samples batch; returns (estimate rows, changed alarms).

        Raises BatchError (nothing consumed) on bad input.
        """
        if self.mode == "estimates":
            raise BatchError(("body",), "this machine is fed estimates (POST .../estimates); "
                             "samples batches are refused")
        n = _check_times(t, self.t_last)
        want = self._configured_axes()
        names = tuple(axes)
        if not names:
            raise BatchError(("body", "axes"), "at least one axis is required")
        if want is not None:
            for a in names:
                if a not in want:
                    raise BatchError(("body", "axes", a),
                                     f"unknown axis {a!r}; this machine has axes {list(want)}")
            for a in want:
                if a not in axes:
                    raise BatchError(("body", "axes", a), f"axis {a!r} is missing")
        order = want if want is not None else names
        q = np.empty((n, len(order)))
        f = np.empty((n, len(order)))
        for j, a in enumerate(order):
            ax = axes[a]
            for name in ("q", "f", "v", "q_ref"):
                col = ax.get(name)
                if col is None:
                    continue
                arr = _finite_vector(col, ("body", "axes", a, name))
                if arr.shape[0] != n:
                    raise BatchError(("body", "axes", a, name),
                                     f"has {arr.shape[0]} values, t has {n}")
                if name == "q":
                    q[:, j] = arr
                elif name == "f":
                    f[:, j] = arr
        if self.stream is None:
            if n < 2:
                raise BatchError(("body", "t"), "the first batch needs at least 2 samples "
                                 "(it sets the sampling period)")
            dt = float((t[-1] - t[0]) / (n - 1))
            try:
                units = _axis_units(self.config, order)
                plan = model_plan(self.config, order, units, where="machine config")
                stream = IdentificationStream(plan.spec(), dt=dt, filters=self.config.filters,
                                              window=stream_window(self.config),
                                              forgetting_time=None)
                Monitor(stream.spec.param_labels, settings=monitor_settings(self.config),
                        causes=self.config.causes, axes=order)  # refuses bad settings now
            except ValueError as exc:
                raise BatchError(("body", "axes"), str(exc)) from None
            try:
                stream.update(t, q, f)
            except ValueError as exc:
                raise BatchError(("body", "t"), str(exc)) from None
            self.base_fit = IdentificationStream(plan.spec(), dt=dt, filters=self.config.filters,
                                                 window=None, forgetting_time=None)
            self.t_first = float(t[0])
            self.stream, self.axes, self.mode = stream, order, "samples"
            self.units = stream.spec.param_units
        else:
            try:
                self.stream.update(t, q, f)
            except ValueError as exc:
                raise BatchError(("body", "t"), str(exc)) from None
        self._add_speed(q)
        self.t_last = float(t[-1])
        self.n_samples += n
        if self.base_fit is not None:
            end = self.t_first + baseline_duration(self.config)
            keep = t <= end
            if keep.any():
                self.base_fit.update(t[keep], q[keep], f[keep])
            if not t[-1] > end:
                return [], []  # the windows wait for the excitation reference
            self._finish_base_fit()
        w = self.stream.take_windows()
        if w.t_start.size == 0:
            return [], []
        diag = np.diagonal(w.covariance, axis1=-2, axis2=-1)
        std = np.where(diag >= 0.0, np.sqrt(np.abs(diag)), np.inf)
        t_mid = 0.5 * (w.t_start + w.t_end)
        bad = ~np.isfinite(std)
        exc = np.where(bad, 0.0, w.excitation)
        var = np.where(bad, 0.0, std * std)
        self.t_end_last = float(w.t_end[-1])
        spread = self._window_spread(w.t_start, w.t_end)
        speed = self._window_speed(w.t_start)
        if self.monitor is not None:
            var = self._floor(var, exc, bad)
            outside = self._outside_range(t_mid, speed, spread, exc)
            self._remember(t_mid, w.theta, np.where(outside, 0.0, exc), var, speed, spread)
            changed = self._monitor_rows(t_mid, w.theta, exc, var, outside)
        else:
            changed = self._calibrate((w.t_start, w.t_end, t_mid, w.theta, exc, var, speed,
                                       spread, bad))
        data = np.column_stack([w.t_start, w.t_end, w.relative_error, w.theta, std,
                                w.excitation]).astype("<f8")
        rows = [{"t": float(t_mid[i]), "data": data[i].tobytes()} for i in range(t_mid.size)]
        return rows, changed

    def _calibrate(self, part: tuple) -> list:
        """Keep the windows until the baseline stretch is complete, then start the
        monitor on all of them (module doc); returns the alarms changed."""
        self.pending.append(part)
        t_start, t_end, t_mid, theta, exc, var, speed, spread, bad = (
            np.concatenate(x) for x in zip(*self.pending, strict=True))
        if self.base_t0 is None:
            self.base_t0 = float(t_start[0])
        d = baseline_duration(self.config)
        if not (t_end - t_start[0] > d).any():
            return []
        n = max(1, int(np.count_nonzero(t_end - t_start[0] <= d)))
        span = float(t_mid[n - 1] - t_mid[0])
        settings = replace(monitor_settings(self.config),
                           baseline_duration=span if span > 0 else 1e-9)
        self.base_n = n
        self.base_info = (var[:n].copy(), exc[:n].copy(), bad[:n].copy())
        var = self._floor(var, exc, bad, from_start=True)
        self.stale_after = self._derived_stale_after(t_mid, exc, var, settings)
        if settings.stale_after is None:
            settings = replace(settings, stale_after=self.stale_after)
        self.monitor = Monitor(self.stream.spec.param_labels, settings=settings,
                               causes=self.config.causes, axes=self.axes)
        self.pending = []
        self._remember(t_mid[:n], theta[:n], exc[:n], var[:n], speed[:n], spread[:n])
        outside = np.zeros(theta.shape, dtype=bool)
        if t_mid.size > n:  # the windows past the baseline: compared only where it saw
            outside[n:] = self._outside_range(t_mid[n:], speed[n:], spread[n:], exc[n:])
            self._remember(t_mid[n:], theta[n:], np.where(outside[n:], 0.0, exc[n:]),
                           var[n:], speed[n:], spread[n:])
        return self._monitor_rows(t_mid, theta, exc, var, outside)

    # -- analyze's gating ---------------------------------------------------------------
    def _raw_window(self) -> int:
        """Samples per raw window of the speed sums (api.runs' rule)."""
        dt = self.stream.dt
        return max(self.config.filters.decimation, round(stream_window(self.config) / dt))

    def _add_speed(self, q: FloatArray) -> None:
        """Add |dq|^2 of the batch to its raw windows (as api.runs does for analyze: sample
        k's squared finite-difference speed sum_i ((q_ik - q_i,k-1) / dt)^2, to window
        (k // samples per window))."""
        dt = self.stream.dt
        prev = q[:1] if self.q_prev is None else self.q_prev
        v2 = np.sum(np.diff(np.concatenate((prev, q)), axis=0) ** 2, axis=1) / dt**2
        j = (self.n_samples + np.arange(q.shape[0])) // self._raw_window() - self.speed_j0
        size = int(j[-1]) + 1
        if size > self.speed_n.size:
            grow = np.zeros(size - self.speed_n.size)
            self.speed_sum = np.concatenate((self.speed_sum, grow))
            self.speed_n = np.concatenate((self.speed_n, grow))
        self.speed_sum = self.speed_sum + np.bincount(j, weights=v2, minlength=size)
        self.speed_n = self.speed_n + np.bincount(j, minlength=size)
        self.q_prev = q[-1:].copy()
        width = self._profile_width()
        self.prof_sum, self.prof_n = _add_binned(self.prof_sum, self.prof_n, v2,
                                                 self.n_samples - self.prof_j0 * width, width)

    def _profile_width(self) -> int:
        """Samples per speed-profile bin (api.runs' PROFILE_PERIOD rule)."""
        return max(1, round(PROFILE_PERIOD / self.stream.dt))

    def _window_spread(self, t_start: FloatArray, t_end: FloatArray) -> FloatArray:
        """Speed spread of the windows [t_start, t_end] (api.analysis.speed_spread, on
        the bins of this stream's speed profile); the bins before the last window's
        start are then dropped (later windows start after it)."""
        from .analysis import profile_spread

        if self.prof_n.size == 0:
            return np.full(t_start.shape, np.nan)
        bin_s = self._profile_width() * self.stream.dt
        t0 = self.t_first + self.prof_j0 * bin_s
        prof = np.sqrt(self.prof_sum / np.maximum(self.prof_n, 1.0))
        spread = profile_spread(prof, t_start - t0, t_end - t0, bin_s)
        drop = int(np.clip(np.floor((t_start[-1] - t0) / bin_s + 1e-9), 0, prof.size - 1))
        self.prof_sum, self.prof_n = self.prof_sum[drop:], self.prof_n[drop:]
        self.prof_j0 += drop
        return spread

    def _window_speed(self, t_start: FloatArray) -> FloatArray:
        """RMS speed of the windows starting at `t_start` (api.runs' rule); the sums of
        the windows before the last one are then dropped."""
        dt = self.stream.dt
        jw = np.round((t_start - self.t_first) / dt).astype(np.int64) // self._raw_window()
        k = np.clip(jw - self.speed_j0, 0, max(0, self.speed_n.size - 1))
        speed = np.sqrt(self.speed_sum[k] / np.maximum(self.speed_n[k], 1.0))
        drop = int(min(k[-1], self.speed_n.size))
        self.speed_sum, self.speed_n = self.speed_sum[drop:], self.speed_n[drop:]
        self.speed_j0 += drop
        return speed

    def _floor(self, var: FloatArray, exc: FloatArray, bad: FloatArray, *,
               from_start: bool = False) -> FloatArray:
        """analyze's floor of the variances by their window's information
        (api.analysis.information_floor: v >= v_ref / excitation, v_ref from the
        baseline's excited estimates), for windows after the baseline's (`from_start`:
        the rows begin with the baseline's own windows)."""
        from .analysis import information_floor

        bv, be, bb = self.base_info
        nb = bv.shape[0]
        if from_start:
            allv, alle, allb, cut = var, exc, bad, 0
        else:
            allv, alle, allb = np.vstack((bv, var)), np.vstack((be, exc)), np.vstack((bb, bad))
            cut = nb
        thr = monitor_settings(self.config).excitation_threshold
        return information_floor(allv, alle, allb, nb, thr)[cut:]

    def _remember(self, t: FloatArray, theta: FloatArray, exc: FloatArray, var: FloatArray,
                  speed: FloatArray, spread: FloatArray) -> None:
        """Keep what the gating reads of the windows fed to the monitor: per window its
        time and RMS speed; per monitor bin (the monitor's channels, binned by its
        sample_period as replay_monitor bins analyze's table: one bin per window, since
        windows are at least 0.5 s apart) its time, value and validity."""
        from monitor.baseline import _aggregate_run

        bins = _aggregate_run(t, theta, exc, var, self.monitor.channels,
                              monitor_settings(self.config), flush=True)
        new = {"t": t, "speed": speed, "spread": spread, "bin_t": bins.t,
               "value": bins.value, "valid": bins.valid}
        if self.hist is None:
            self.hist = {k: np.array(v) for k, v in new.items()}
            self.hist["base_bins"] = bins.t.size  # the baseline's windows come first
        else:
            self.hist.update({k: np.concatenate((self.hist[k], v)) for k, v in new.items()})
        for keys, first in ((("t", "speed", "spread"), self.base_n),
                            (("bin_t", "value", "valid"), self.hist["base_bins"])):
            size = self.hist[keys[0]].shape[0]
            extra = size - first - HISTORY_WINDOWS
            if extra > 0:  # the baseline and the latest HISTORY_WINDOWS after it
                keep = np.r_[0:first, first + extra:size]
                self.hist.update({k: self.hist[k][keep] for k in keys})

    def _outside_range(self, t: FloatArray, speed: FloatArray, spread: FloatArray,
                       exc: FloatArray) -> FloatArray:
        """(n, n_params) parameters of windows (after the baseline) not to compare: at an
        RMS speed or a speed spread the baseline did not see, or excited less than its
        baseline's estimates were (api.analysis' operating-range check); the monitor
        keeps them aside."""
        from types import SimpleNamespace

        from .analysis import outside_operating_range

        base = self.hist["speed"][:self.base_n]
        old = self.hist["speed"][self.base_n:]
        all_speed = np.concatenate((base, old, speed))
        all_spread = np.concatenate((self.hist["spread"], spread))
        t_all = np.concatenate((self.hist["t"], t))
        base_exc = self.base_info[1]
        n_par = base_exc.shape[1]
        # only the baseline's excitation is read: the windows between are left unmasked
        all_exc = np.vstack((base_exc, np.zeros((old.size, n_par)), exc))
        table = SimpleNamespace(speed=all_speed, speed_spread=all_spread,
                                theta=np.zeros((all_speed.size, n_par)),
                                n_rows=all_speed.size, t_history=t_all,
                                labels=self.stream.spec.param_labels)
        thr = monitor_settings(self.config).excitation_threshold
        mask, ranges = outside_operating_range(table, self.axes, self.base_n, all_exc, thr)
        if ranges:
            self.operating_range = ranges
        return mask[all_speed.size - speed.size:]

    def _derived_stale_after(self, t: FloatArray, exc: FloatArray, var: FloatArray,
                             settings) -> float:  # noqa: ANN001
        """analyze's stale_after from the baseline's windows (api.analysis.stale_after_from)."""
        from types import SimpleNamespace

        from monitor import monitored_channels

        from .analysis import stale_after_from

        channels = monitored_channels(self.stream.spec.param_labels, settings.parameters,
                                      axes=self.axes)
        table = SimpleNamespace(n_rows=t.size, t_history=t, excitation=exc,
                                std=np.where(exc > 0, np.sqrt(var), np.inf))
        used = replace(self.config, monitor=settings)
        return stale_after_from(table, channels, self.base_n, stream_window(self.config), used)

    def _trusted_health(self, health: dict) -> dict:
        """analyze's reading of the monitor's health (api.analysis.trusted_health): the
        baseline's own step test (a fault inside the baseline -> not_enough_baseline with
        baseline_change), not_excited after stale_after, not_enough_baseline with the
        reason; cached until the next window."""
        from types import SimpleNamespace

        from .analysis import BaselineChoice, trusted_health

        key = self.t_end_last  # a new window changes it
        if self._trusted is not None and self._trusted[0] == key:
            return {a: dict(h) for a, h in self._trusted[1].items()}
        mon = self.monitor
        settings = monitor_settings(self.config)
        h = self.hist
        if h is not None:
            t, valid, value = h["bin_t"], h["valid"], h["value"]
            base_rows = h["base_bins"]
        else:
            t, valid, value = np.zeros(0), np.zeros((0, len(mon.channels)), bool), None
            base_rows = self.base_n
        result = SimpleNamespace(baseline=mon.baseline, t=t, valid=valid, value=value)
        # the speed of each row, where the bins are the windows (analyze's table rows)
        speed = h["speed"] if h is not None and h["speed"].size == t.size else None
        table = SimpleNamespace(t_history=t, n_rows=int(t.size), speed=speed)
        base = BaselineChoice(n_rows=max(1, base_rows), reason="[baseline] duration")
        used = replace(self.config, monitor=settings)
        stale = self.stale_after if self.stale_after is not None else math.inf
        out = trusted_health(health, result, mon.channels, stale, base, table, used, [])
        self._trusted = (key, out)
        return {a: dict(h) for a, h in out.items()}

    def _finish_base_fit(self) -> None:
        """The batch fit of the first [baseline] duration seconds of samples, once they
        are all in: the model check of analyze (api.model_check) and the excitation
        reference of every window (u_i / n = excitation * column mean square, as
        analyze's reference run); neither if that stretch cannot be fitted."""
        fit, self.base_fit = self.base_fit, None
        try:
            b = fit.finish().batch
        except ValueError:
            return
        diag = np.diagonal(b.covariance)
        std = np.where(diag >= 0.0, np.sqrt(np.abs(diag)), np.inf)
        checks = check_model(b.labels, b.axis_names, theta=b.theta[None], std=std[None],
                             relative_error_axis=np.asarray(b.relative_error_axis)[None],
                             inflation=np.asarray(b.inflation)[None])
        self.model_check = {a: c.to_dict() for a, c in checks.items()}
        ref = b.excitation * b.column_mean_square
        if np.isfinite(ref).all() and (ref > 0).all():
            self.stream.set_excitation_reference(ref)

    def mismatched_axes(self) -> set[str]:
        """Axes whose model does not fit: no break or wear alarm is given for them."""
        if not self.model_check:
            return set()
        return {a for a, c in self.model_check.items() if not c["fits"]}

    def _monitor_rows(self, t: FloatArray, theta: FloatArray, exc: FloatArray | None,
                      var: FloatArray | None, outside: FloatArray | None = None) -> list:
        """Feed windows to the monitor; `outside` (n, n_params): parameters outside the
        operating range, not compared (analyze's ``compared``)."""
        changed: dict[str, object] = {}
        mon = self.monitor
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            for i in range(t.shape[0]):  # the monitor is a streaming detector: one sample
                rep = mon.update(float(t[i]), theta[i],
                                 excitation=None if exc is None else exc[i],
                                 variance=None if var is None else var[i],
                                 compared=None if outside is None or not outside[i].any()
                                 else ~outside[i])
                for a in rep.alarms:
                    changed[a.id] = a
        return list(changed.values())

    # -- estimates ----------------------------------------------------------------------
    def ingest_estimates(self, t: FloatArray, est: Mapping[str, Sequence[float]],
                         variance: Mapping[str, Sequence[float]] | None,
                         excitation: Mapping[str, Sequence[float]] | None
                         ) -> tuple[list[dict], list]:
        """Validate and consume an estimates batch; returns (estimate rows, changed alarms)."""
        if self.mode == "samples":
            raise BatchError(("body",), "this machine is fed samples (POST .../samples); "
                             "estimates batches are refused")
        n = _check_times(t, self.t_last)
        labels = tuple(est)
        if not labels:
            raise BatchError(("body", "estimates"), "at least one parameter is required")
        if self.monitor is not None:
            want = self.monitor.labels
            for k in labels:
                if k not in want:
                    raise BatchError(("body", "estimates", k),
                                     f"unknown parameter {k!r}; this machine has {list(want)}")
            for k in want:
                if k not in est:
                    raise BatchError(("body", "estimates", k), f"parameter {k!r} is missing")
            labels = want
        theta = _matrix(est, labels, n, "estimates")
        var = None if variance is None else _matrix(variance, labels, n, "variance")
        exc = None if excitation is None else _matrix(excitation, labels, n, "excitation")
        if var is not None and (var < 0).any():
            i, j = np.argwhere(var < 0)[0]
            raise BatchError(("body", "variance", labels[j], int(i)), "must be >= 0")
        if self.monitor is None:
            axes = self._configured_axes()
            try:
                mon = Monitor(labels, settings=monitor_settings(self.config),
                              causes=self.config.causes, axes=axes)
            except ValueError as exc_:
                raise BatchError(("body", "estimates"), str(exc_)) from None
            self.monitor, self.mode = mon, "estimates"
            self.axes = tuple(dict.fromkeys(c.axis for c in mon.channels))
        self.t_last = float(t[-1])
        self.n_samples += n
        changed = self._monitor_rows(t, theta, exc, var)
        nan = np.full(n, np.nan)
        data = np.column_stack([t, t, nan, theta,
                                nan[:, None] * np.ones(theta.shape) if var is None
                                else np.sqrt(var),
                                nan[:, None] * np.ones(theta.shape) if exc is None else exc
                                ]).astype("<f8")
        rows = [{"t": float(t[i]), "data": data[i].tobytes()} for i in range(n)]
        return rows, changed

    # -- health -------------------------------------------------------------------------
    @property
    def labels(self) -> tuple[str, ...]:
        """Labels of the estimate vector (empty before the first batch)."""
        if self.stream is not None:
            return tuple(self.stream.spec.param_labels)
        return () if self.monitor is None else self.monitor.labels

    def health(self, cleared: Mapping[str, str], machine: str | None = None
               ) -> dict[str, object]:
        """``{"t_last", "health": {axis: {...}}, "alarms": [...]}``; manually cleared alarms
        (id -> reason) no longer count as open; with `machine`, alarms carry ``machine``
        and ``uid`` (``<machine>:<id>``, the id of the alarm endpoints)."""
        if self.monitor is None:
            axes = self._configured_axes() or ()
            d = baseline_duration(self.config)
            if self.base_t0 is not None and self.t_end_last is not None:
                need = max(0.0, self.base_t0 + d - self.t_end_last)
                why = f"calibrating the monitor on the first {d:g} s of estimates"
            elif self.t_first is not None and self.t_last is not None:
                need = max(0.0, self.t_first + d - self.t_last)
                why = f"collecting the first {d:g} s of samples (the reference motion)"
            else:
                need, why = d, "no samples yet"
            health = {a: {"status": "not_enough_baseline", "ready": False, "open_alarms": [],
                          "parameters": {}, "baseline_needed": need,
                          "reason": why} for a in axes}
            return {"t_last": self.t_last, "health": health, "alarms": []}
        doc = self.monitor.health().to_dict()
        health = {a: dict(h) for a, h in doc["health"].items()}
        if self.mode == "samples":
            health = self._trusted_health(health)
        all_alarms = []
        for a in doc["alarms"]:
            a = dict(a)
            if machine is not None:
                a["machine"], a["uid"] = machine, f"{machine}:{a['id']}"
            if a["id"] in cleared:
                a["status"] = "cleared"
                a["cleared_reason"] = cleared[a["id"]]
            all_alarms.append(a)
        bad = self.mismatched_axes()
        withheld = {a: sum(1 for x in all_alarms if x["axis"] == a) for a in bad}
        all_alarms = [a for a in all_alarms if a["axis"] not in bad]
        active = [a for a in all_alarms if a["status"] in ("open", "acknowledged")]
        for axis, h in health.items():
            if self.model_check and axis in self.model_check:
                h["model_check"] = self.model_check[axis]
            if axis in bad:
                h["status"] = "model_mismatch"
                h["reason"] = ("the model does not fit: "
                               + "; ".join(self.model_check[axis]["reasons"]))
                h["open_alarms"] = []
                if withheld[axis]:
                    h["alarms_withheld"] = withheld[axis]
                for k in ("baseline_needed", "recording_needed", "baseline_change"):
                    h.pop(k, None)
                continue
            mine = [a for a in active if a["axis"] == axis]
            h["open_alarms"] = [a["id"] for a in mine]
            if h.get("status") in FAULT_STATUSES:
                # the first of break, wear, change that an active alarm of the axis has
                kinds = {a["kind"] for a in mine}
                h["status"] = next((s for s in FAULT_STATUSES if s in kinds), "healthy")
            if not h.get("ready", True) and "reason" not in h:
                h["reason"] = "baseline not complete"
        return {"t_last": self.t_last, "health": health, "alarms": active,
                "all_alarms": all_alarms}


#: Largest magnitude of a time [s] or value accepted (SI units: no position, force or
#: time of a machine comes near it; far-off values would only overflow the arithmetic).
VALUE_LIMIT = 1e12


def _check_range(arr: FloatArray, loc: tuple) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise BatchError((*loc, k), f"must be finite, got {arr[k]!r}")
    big = np.abs(arr) > VALUE_LIMIT
    if big.any():
        k = int(np.flatnonzero(big)[0])
        raise BatchError((*loc, k), f"must be within +-{VALUE_LIMIT:g} (SI units), "
                         f"got {arr[k]!r}")


def _check_times(t: FloatArray, t_last: float | None) -> int:
    n = t.shape[0]
    if n == 0:
        raise BatchError(("body", "t"), "at least one sample is required")
    _check_range(t, ("body", "t"))
    steps = np.diff(t)
    if (steps <= 0).any():
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise BatchError(("body", "t", k),
                         f"times must increase: t[{k}] = {t[k]!r} <= t[{k - 1}] = {t[k - 1]!r}")
    if t_last is not None and not t[0] > t_last:
        raise BatchError(("body", "t", 0), f"must be after the last accepted sample's time "
                         f"{t_last!r} [s], got {t[0]!r}")
    return n


def _finite_vector(values: object, loc: tuple) -> FloatArray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1:
        raise BatchError(loc, "must be a list of numbers")
    _check_range(arr, loc)
    return arr


def _matrix(d: Mapping[str, Sequence[float]], labels: Sequence[str], n: int,
            name: str) -> FloatArray:
    for k in d:
        if k not in labels:
            raise BatchError(("body", name, k), f"unknown parameter {k!r}; expected {list(labels)}")
    out = np.empty((n, len(labels)))
    for j, k in enumerate(labels):
        if k not in d:
            raise BatchError(("body", name, k), f"parameter {k!r} is missing")
        arr = _finite_vector(d[k], ("body", name, k))
        if arr.shape[0] != n:
            raise BatchError(("body", name, k), f"has {arr.shape[0]} values, t has {n}")
        out[:, j] = arr
    return out


# -- the service: transactions over the store ---------------------------------------------
class _Retry(Exception):
    pass


class StreamService:
    """Batches, acknowledgements and health over a :class:`api.store.Store`.

    Every write is one transaction that also bumps the machine's version, guarded by
    the version read before the computation (optimistic concurrency): batches of one
    machine are serialized (a concurrent one is recomputed on the new state), those of
    different machines run in parallel. A per-process cache keeps the unpickled state
    of the version it wrote, so a steady stream is not reloaded on every batch.
    """

    def __init__(self, store: Store, *, concurrency: int = 1,
                 overlap_commit: bool = False) -> None:
        self.store = store
        # overlap_commit: give the computation slot back before the commit, so that its
        # wait for the disk (fsync) overlaps the next batch's computation: measured
        # (bench_service, PostgreSQL with fsync, 2 workers) 52 000 -> 102 000 samples/s,
        # but machine health p99 75 -> 186 ms (reads then wait behind computations)
        self.overlap_commit = overlap_commit
        # Computations at once in this process: they hold the GIL, so more threads only
        # make every request (health reads too) wait longer for it.
        self._slots = threading.BoundedSemaphore(concurrency)
        self._cache: dict[str, tuple[int, MachineState, dict[str, str]]] = {}
        self._lock = threading.Lock()
        self._machine_locks: dict[str, threading.Lock] = {}
        self._held = threading.local()  # does this thread hold a computation slot

    def _mlock(self, machine: str) -> threading.Lock:
        with self._lock:
            return self._machine_locks.setdefault(machine, threading.Lock())

    def _version(self, machine: str) -> int:
        with self.store.read() as conn:
            version = conn.execute(sa.select(machines.c.version).where(
                machines.c.id == machine)).scalar_one_or_none()
        if version is None:
            msg = f"machine {machine!r} is not registered"
            raise NotFound(msg)
        return int(version)

    def _load(self, machine: str) -> tuple[int, MachineState, dict[str, str]]:
        with self.store.read() as conn:
            row = conn.execute(sa.select(
                machines.c.version, machines.c.config, machines.c.mode,
                machines.c.stream_state, machines.c.monitor_state, machines.c.t_last,
                machines.c.n_samples).where(machines.c.id == machine)).first()
            if row is None:
                msg = f"machine {machine!r} is not registered"
                raise NotFound(msg)
            cleared = dict(conn.execute(sa.select(alarms.c.uid, alarms.c.cleared_reason).where(
                alarms.c.machine == machine, alarms.c.cleared_manually.is_(True))).all())
        cleared = {uid.split(":", 1)[1]: reason for uid, reason in cleared.items()}
        config = machine_config_from_mapping(json.loads(row.config), where="machine config")
        state = MachineState.load(config, row.mode, row.stream_state, row.monitor_state,
                                  row.t_last, row.n_samples)
        return int(row.version), state, cleared

    def _commit(self, machine: str, version: int, state: MachineState, cleared: dict,
                rows: list[dict], changed: list, *, monitor_changed: bool,
                alarm_updates: Mapping[str, dict] | None = None) -> None:
        values: dict[str, object] = {
            "version": version + 1, "mode": state.mode, "t_last": state.t_last,
            "n_samples": state.n_samples, "stream_state": state.dump_stream(),
            "labels": json.dumps(list(state.labels)), "units": json.dumps(list(state.units))}
        if monitor_changed or changed or alarm_updates:
            # the health document changes only with the monitor (t_last is its own column)
            values["health"] = _health_text(state.health(cleared, machine))
        if monitor_changed:
            values["monitor_state"] = state.dump_monitor()
        if self.overlap_commit:
            self._release_slot()  # the computation is done: the commit waits for the disk
        with self.store.write() as conn:
            res = conn.execute(machines.update().where(
                machines.c.id == machine, machines.c.version == version).values(**values))
            if res.rowcount != 1:
                raise _Retry
            if rows:
                conn.execute(estimates.insert(), [{"machine": machine, **r} for r in rows])
            bad = state.mismatched_axes()
            changed = [a for a in changed if a.axis not in bad]
            if changed:
                _upsert_alarms(conn, machine, changed, cleared)
            for uid, vals in (alarm_updates or {}).items():
                conn.execute(alarms.update().where(alarms.c.uid == uid).values(**vals))
        self._cache[machine] = (version + 1, state, cleared)

    def _run(self, machine: str, fn) -> object:  # noqa: ANN001
        """Run fn(version, state, cleared) on the latest state, retried on a conflict.

        The cached state of this process is used without a read; the write's version
        check finds out if another process wrote in between (then: reload, recompute).
        A refusal computed on a cached state is only given once the version is
        confirmed current (a stale state must not refuse a good batch).
        """
        with self._mlock(machine):
            try:
                for _ in range(_RETRIES):
                    self._acquire_slot()
                    out = self._attempt(machine, fn)
                    if out is not _Retry:
                        return out
            finally:
                self._release_slot()
        msg = f"machine {machine!r}: too many concurrent writers, try again"
        raise Conflict(msg)

    def _acquire_slot(self) -> None:
        if not getattr(self._held, "slot", False):
            self._slots.acquire()
            self._held.slot = True

    def _release_slot(self) -> None:
        """Give the computation slot back (with overlap_commit also before a commit)."""
        if getattr(self._held, "slot", False):
            self._held.slot = False
            self._slots.release()

    def _attempt(self, machine: str, fn) -> object:  # noqa: ANN001
        """One try of :meth:`_run`: the result, or _Retry (the class) on a conflict."""
        cached = self._cache.pop(machine, None)
        if cached is None:
            version, state, cleared = self._load(machine)
        else:
            version, state, cleared = cached
        try:
            return fn(version, state, {**cleared})
        except _Retry:
            return _Retry
        except BatchError:
            if cached is not None and self._version(machine) != version:
                return _Retry
            # a refused batch leaves the state as it was: keep it
            self._cache[machine] = (version, state, cleared)
            raise

    def ingest_samples(self, machine: str, t: FloatArray,
                       axes: Mapping[str, Mapping[str, object]]) -> dict[str, object]:
        """Consume a samples batch; ``{"accepted": n, "t_last": ...}``."""
        def fn(version: int, state: MachineState, cleared: dict) -> dict:
            rows, changed = state.ingest_samples(t, axes)
            first = state.n_samples == t.shape[0]  # the axes are known from now on
            self._commit(machine, version, state, cleared, rows, changed,
                         monitor_changed=bool(rows) or first)
            return {"accepted": int(t.shape[0]), "t_last": state.t_last}
        return self._run(machine, fn)

    def ingest_estimates(self, machine: str, t: FloatArray, est: Mapping, variance: Mapping |
                         None, excitation: Mapping | None) -> dict[str, object]:
        """Consume an estimates batch; ``{"accepted": n, "t_last": ...}``."""
        def fn(version: int, state: MachineState, cleared: dict) -> dict:
            rows, changed = state.ingest_estimates(t, est, variance, excitation)
            self._commit(machine, version, state, cleared, rows, changed, monitor_changed=True)
            return {"accepted": int(t.shape[0]), "t_last": state.t_last}
        return self._run(machine, fn)

    def acknowledge(self, uid: str) -> dict[str, object]:
        """Acknowledge an active alarm (write role); returns its document."""
        machine, alarm_id = _split_uid(uid)

        def fn(version: int, state: MachineState, cleared: dict) -> dict:
            row = self._alarm_row(uid)
            if row.status not in ("open", "acknowledged"):
                msg = f"alarm {uid!r} is {row.status}; only an active alarm can be acknowledged"
                raise Conflict(msg)
            a = state.monitor.acknowledge(alarm_id, state.t_last)
            doc = _alarm_doc(a.to_dict(), machine)
            self._commit(machine, version, state, cleared, [], [], monitor_changed=True,
                         alarm_updates={uid: {"status": str(a.status),
                                              "doc": json.dumps(doc, allow_nan=False)}})
            return doc
        self._alarm_row(uid)
        return self._run(machine, fn)

    def clear(self, uid: str, reason: str) -> dict[str, object]:
        """Clear an active alarm by hand, with the reason (e.g. "bearing replaced")."""
        machine, alarm_id = _split_uid(uid)

        def fn(version: int, state: MachineState, cleared: dict) -> dict:
            row = self._alarm_row(uid)
            if row.status not in ("open", "acknowledged"):
                msg = f"alarm {uid!r} is {row.status} already"
                raise Conflict(msg)
            doc = json.loads(row.doc)
            doc.update(status="cleared", cleared_at=state.t_last, cleared_reason=reason,
                       cleared_manually=True)
            cleared = {**cleared, alarm_id: reason}
            self._commit(machine, version, state, cleared, [], [], monitor_changed=False,
                         alarm_updates={uid: {"status": "cleared", "cleared_manually": True,
                                              "cleared_reason": reason,
                                              "doc": json.dumps(doc, allow_nan=False)}})
            return doc
        self._alarm_row(uid)
        return self._run(machine, fn)

    def _alarm_row(self, uid: str):  # noqa: ANN202
        with self.store.read() as conn:
            row = conn.execute(sa.select(alarms).where(alarms.c.uid == uid)).first()
        if row is None:
            msg = f"alarm {uid!r} does not exist"
            raise NotFound(msg)
        return row

    def forget(self, machine: str) -> None:
        """Drop the cached state of a machine (deleted)."""
        with self._lock:
            self._cache.pop(machine, None)


def _split_uid(uid: str) -> tuple[str, str]:
    if ":" not in uid:
        msg = f"alarm {uid!r} does not exist (ids are <machine>:<alarm>)"
        raise NotFound(msg)
    machine, alarm_id = uid.split(":", 1)
    return machine, alarm_id


def _alarm_doc(d: Mapping[str, object], machine: str) -> dict[str, object]:
    out = json_clean(dict(d))
    out["machine"] = machine
    out["uid"] = f"{machine}:{d['id']}"
    return out


def _upsert_alarms(conn, machine: str, changed: Sequence, cleared: Mapping[str, str]) -> None:  # noqa: ANN001
    uids = [f"{machine}:{a.id}" for a in changed]
    existing = set(conn.execute(sa.select(alarms.c.uid).where(alarms.c.uid.in_(uids))).scalars())
    for a, uid in zip(changed, uids, strict=True):
        if a.id in cleared:
            continue  # cleared by hand: kept as the person left it
        doc = _alarm_doc(a.to_dict(), machine)
        vals = {"axis": a.axis, "parameter": a.parameter, "kind": str(a.kind),
                "status": str(a.status), "detected_at": float(a.detected_at),
                "doc": json.dumps(doc, allow_nan=False)}
        if uid in existing:
            conn.execute(alarms.update().where(alarms.c.uid == uid).values(**vals))
        else:
            conn.execute(alarms.insert().values(uid=uid, machine=machine,
                                                cleared_manually=False, **vals))


def _health_text(health: Mapping[str, object]) -> str:
    """The cached health document: health and open alarms (JSON text).

    The monitor's dicts are JSON-ready already (finite floats or None), so they are
    dumped as they are; only where that fails (a NaN, a numpy integer) the document is
    cleaned first (api._json.json_clean: half a millisecond per batch otherwise)."""
    doc = {"health": health["health"], "alarms": health["alarms"]}
    try:
        return json.dumps(doc, allow_nan=False, separators=(",", ":"))
    except (ValueError, TypeError):
        return json.dumps(json_clean(doc), allow_nan=False, separators=(",", ":"))


def initial_health(config: MachineConfig) -> str:
    """Health document of a machine registered and not yet fed."""
    return _health_text(MachineState(config=config).health({}))


def decode_estimates(blobs: Sequence[bytes], n_params: int) -> dict[str, FloatArray]:
    """Stored estimate rows to arrays: t_start, t_end, rel (n,), theta, std, exc (n, p)."""
    width = 3 + 3 * n_params
    x = np.frombuffer(b"".join(blobs), dtype="<f8").reshape(-1, width)
    p = n_params
    return {"t_start": x[:, 0], "t_end": x[:, 1], "relative_error": x[:, 2],
            "theta": x[:, 3:3 + p], "std": x[:, 3 + p:3 + 2 * p], "excitation": x[:, 3 + 2 * p:]}


def downsample_minmax(t: FloatArray, y: FloatArray, max_points: int) -> FloatArray:
    """Indices of a min/max downsampling of (t, y) to at most `max_points` points.

    The series is cut into max_points // 2 buckets of equal count; each keeps its
    smallest and largest value (in time order), so a step or a spike stays visible.

    Examples
    --------
    >>> y = np.array([0.0, 1, 0, 5, 0, 0, 0, -3, 0, 0])
    >>> downsample_minmax(np.arange(10.0), y, 4).tolist()
    [0, 3, 5, 7]
    """
    n = y.shape[0]
    if n <= max_points:
        return np.arange(n)
    nb = max(1, max_points // 2)
    size = math.ceil(n / nb)
    nb = math.ceil(n / size)
    pad = nb * size - n
    yy = np.concatenate([y, np.full(pad, np.nan)]).reshape(nb, size)
    lo = np.where(np.isnan(yy), np.inf, yy).argmin(axis=1)
    hi = np.where(np.isnan(yy), -np.inf, yy).argmax(axis=1)
    base = np.arange(nb) * size
    idx = np.unique(np.concatenate([base + lo, base + hi]))
    return idx[idx < n][:max_points]


__all__ = [
    "BatchError",
    "Conflict",
    "MachineState",
    "NotFound",
    "StreamService",
    "decode_estimates",
    "downsample_minmax",
    "initial_health",
    "baseline_duration",
    "monitor_settings",
    "stream_window",
]
