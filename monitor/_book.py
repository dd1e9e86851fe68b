"""Alarm bookkeeping shared by the streaming monitor and the batch replay.

Both paths call :meth:`AlarmBook.detect` and :meth:`AlarmBook.clear` with the same
arguments in the same order (by monitored sample, then by channel), so that they
produce the same alarms.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.stats import norm

from ._types import FloatArray
from .alarm import Alarm, AlarmStatus
from .baseline import ChannelBaseline
from .channels import Channel
from .classify import (
    MIN_WINDOW,
    ChangeFit,
    FaultKind,
    GapDating,
    date_ramp_in_gap,
    date_step_in_gap,
    fit_change,
    fit_line,
    told_apart,
)
from .determination import CauseTable, determine
from .rul import remaining_useful_life
from .settings import MonitorSettings
from .trend import TrendState

#: A repeated detection re-runs the classification once the samples since the onset
#: have grown by this factor (a geometric schedule: O(log n) assessments per alarm).
REASSESS_GROWTH = 1.5


@dataclass(frozen=True, slots=True, eq=False)
class Window:
    """Recent monitored samples of one channel (oldest first), shape (n,) each, and
    the samples set aside since the first of them (their motion one the baseline
    never held: not compared, but they date a step inside their stretch), shape (m,)."""

    n: FloatArray       # channel sample counter (int)
    t: FloatArray       # [s]
    x: FloatArray       # [parameter unit]
    w: FloatArray       # relative variance
    exc: FloatArray     # excitation
    start: FloatArray   # predictor restart (bool)
    aside_t: FloatArray = field(default_factory=lambda: np.zeros(0))   # [s]
    aside_x: FloatArray = field(default_factory=lambda: np.zeros(0))   # [parameter unit]
    aside_w: FloatArray = field(default_factory=lambda: np.zeros(0))   # relative variance


#: A step that the compared samples place between two of them with no set-aside
#: sample in between is dated over the nearest set-aside stretch too, across at most
#: this many compared samples (:func:`_dating_span`).
DATING_REACH = 2


def _dating_span(t: FloatArray, aside_t: FloatArray, k: int) -> tuple[int, int]:
    """Indices (j0, j1) of the compared samples bounding the stretch in which a step
    fitted between compared samples k-1 and k is dated (:meth:`AlarmBook._with_gap`,
    where the fit is a break; a ramp's fit keeps the gap (k-1, k)).

    Where set-aside samples lie between t[k-1] and t[k], that gap: (k-1, k). Where none
    do, the compared samples next to the step are the first after (or the last before)
    a stretch of motion the baseline never held: a window at the hand-over of two
    motions holds some of each, and its estimate is biased part of the way, so one of
    them decides on which side of the stretch the step falls. The span then reaches
    across at most DATING_REACH compared samples to the nearest gap holding set-aside
    samples, on each side, and the samples inside it date the step together (the
    compared ones without the set-aside ones' common bias; the break's kind stays the
    compared samples', which are in Lambda already). On a 60-s mix whose 11-s
    baseline held only the circle, a Coulomb break in the multi-sine segment was dated
    at the circle's return, 14.6 s late, for one compared estimate at the hand-over
    between them; across it, 0.1 s late.

    >>> import numpy as np
    >>> t = np.array([10.0, 25.0, 40.0, 41.0, 42.0])
    >>> _dating_span(t, np.array([30.0, 35.0]), 2)     # the stretch holds the step
    (1, 2)
    >>> _dating_span(t, np.array([30.0, 35.0]), 3)     # one compared sample (40) across
    (1, 3)
    >>> _dating_span(t, np.array([5.0]), 4)            # no set-aside stretch within reach
    (3, 4)
    """
    def holds(i: int) -> bool:
        return bool(np.any((aside_t > t[i]) & (aside_t < t[i + 1])))

    if holds(k - 1):
        return k - 1, k
    j0, j1 = k - 1, k
    for i in range(k - 2, max(-1, k - 2 - DATING_REACH), -1):
        if holds(i):
            j0 = i
            break
    for i in range(k, min(t.size - 1, k + DATING_REACH + 1)):
        if holds(i):
            j1 = i + 1
            break
    return j0, j1


def direction_name(direction: int) -> str:
    """'up' for +1, 'down' for -1."""
    return "up" if direction > 0 else "down"


class AlarmBook:
    """All alarms of a monitor: per-channel change records grouped into events.

    A *record* is the change of one channel in one direction (key (axis, parameter,
    direction)), with the classification and values of its latest assessment; at most
    one record per key is active. An *event* groups the records of one axis that
    belong to one physical change; each event is one public :class:`Alarm`
    (:attr:`alarms`), named after its member with the largest standardized change
    |magnitude| / sigma_lr, the others listed in ``side_effects``.

    Rules (the module docstring of :mod:`monitor.monitor` states them for users):

    * a detection opens a record only if its change reaches the smallest change with
      its interval (:func:`reaches_min_change`); a repeat detection of an active record
      updates it (a re-assessment that does not reach it keeps the previous values);
    * a new record joins an open event of its axis that already holds its key (a
      cleared member detected again), or an event of its axis (open, or cleared: it
      opens again) whose onset span, widened by the grouping window W on both sides,
      meets the record's onset interval; W is the larger
      correlation time of the two channels (:func:`correlation_time`): the estimates
      of one axis are coupled through the estimator's adaptation, whose transient after
      a change lasts about the time over which its estimates are correlated; among
      several such events the one with the nearest onset is joined;
    * an event is cleared when all its records are.
    """

    def __init__(self, channels: Sequence[Channel], causes: CauseTable,
                 settings: MonitorSettings) -> None:
        self.channels = tuple(channels)
        self.causes = causes
        self.settings = settings
        self._z = float(norm.ppf(0.5 + settings.confidence / 2.0))
        self.records: list[Alarm] = []
        self.active: dict[tuple[str, str, str], int] = {}
        self.info: dict[str, dict[str, object]] = {}
        self.events: list[dict[str, object]] = []
        self.alarms: list[Alarm] = []
        self.counter = 0
        self.n_records = 0
        #: {channel key: {t, onset, change}}: a change seen on a finished history's last
        #: sample alone (``final``), which opened no alarm; not part of the state
        self.unconfirmed: dict[str, dict[str, float]] = {}

    # -- queries ---------------------------------------------------------------------
    def is_active(self, channel: Channel, direction: str) -> bool:
        return (channel.axis, channel.parameter, direction) in self.active

    def _event_of(self, record: int) -> int:
        for e, ev in enumerate(self.events):
            if record in ev["members"]:
                return e
        msg = f"record {record} belongs to no event"
        raise RuntimeError(msg)

    def channel_kind(self, channel: Channel) -> tuple[FaultKind, str | None]:
        """Kind shown for a channel and the id of the latest active alarm it is part of.

        The kind is that of the active alarms the channel is the named parameter of
        (break wins); a channel that is only a side effect shows none, with the id.
        """
        kinds: list[FaultKind] = []
        latest: tuple[float, str] | None = None
        for ev, alarm in zip(self.events, self.alarms, strict=True):
            if not alarm.active or alarm.axis != channel.axis:
                continue
            params = {self.records[i].parameter for i in ev["members"]}
            if channel.parameter not in params:
                continue
            if alarm.parameter == channel.parameter:
                kinds.append(alarm.kind)
            mark = (alarm.last_detection, alarm.id)
            latest = mark if latest is None or mark > latest else latest
        if latest is None:
            return FaultKind.NONE, None
        if not kinds:
            return FaultKind.NONE, latest[1]
        kind = next(k for k in (FaultKind.BREAK, FaultKind.WEAR, FaultKind.CHANGE)
                    if k in kinds)
        return kind, latest[1]

    # -- events ----------------------------------------------------------------------
    def accepts(self, channel: Channel, baseline: ChannelBaseline, *, t: float,
                direction: int, onset_n: int, window: Window) -> bool:
        """Whether a detection on a channel without an active record of its direction
        opens one (its change reaches the smallest change; no state is changed)."""
        fields, onset_fit_n = self._assessment(
            channel, baseline, window, self._fit(window, baseline), onset_n,
            self._time_of(window, onset_n), t, direction)
        return (reaches_min_change(fields, baseline, direction)
                and _on_its_side(window, onset_fit_n, baseline, direction))

    def detect(
        self,
        channel: Channel,
        baseline: ChannelBaseline,
        *,
        t: float,
        direction: int,
        onset_n: int,
        n_now: int,
        window: Window,
        trend: TrendState | None,
        final: bool = False,
    ) -> list[Alarm]:
        """A CUSUM detection: open or update a record, and publish its alarm.

        ``final``: the detection is at the channel's last sample of a finished history
        (a replay flushed to its end): no later sample can confirm a change that the
        fit sees on this sample alone, so such a change opens no alarm
        (:func:`_seen_twice`). A stream is never final: it opens the alarm, and the
        next samples update or clear it."""
        dname = direction_name(direction)
        key = (channel.axis, channel.parameter, dname)
        idx = self.active.get(key)
        trend_fields = {
            "trend_level": math.nan if trend is None else trend.level,
            "trend_slope": math.nan if trend is None else trend.slope,
            "trend_slope_std": math.nan if trend is None else trend.slope_std,
        }
        asymmetric = self._asymmetric(channel, dname)
        det = determine(self.causes, channel.parameter, dname, asymmetric=asymmetric)
        onset_cusum = self._time_of(window, onset_n)
        if idx is None:
            fit = self._fit(window, baseline)
            fields, onset_fit_n = self._assessment(channel, baseline, window, fit, onset_n,
                                                   onset_cusum, t, direction)
            if not (reaches_min_change(fields, baseline, direction)
                    and _on_its_side(window, onset_fit_n, baseline, direction)):
                return []
            if final and not _seen_twice(window, fit, fields):
                # what the last estimate shows: its departure from the baseline mean
                self.unconfirmed[channel.key] = {
                    "t": float(t), "onset": float(fields["onset"]),  # type: ignore[arg-type]
                    "change": float(window.x[-1]) - baseline.reference.mean}
                return []
            self.n_records += 1
            record = Alarm(
                id=f"{channel.key}-{dname}-{self.n_records}",
                axis=channel.axis,
                parameter=channel.parameter,
                direction=dname,
                status=AlarmStatus.OPEN,
                onset_cusum=onset_cusum,
                detected_at=t,
                last_detection=t,
                n_detections=1,
                baseline=baseline.reference.mean,
                part=det.part,
                causes=det.causes,
                asymmetric=asymmetric,
                settings=self._settings(baseline),
                **fields,
                **trend_fields,
            )
            e = self._event_for(record)
            self.records.append(record)
            r = len(self.records) - 1
            if e is None:
                self.counter += 1
                self.events.append({"id": f"{channel.axis}-{self.counter}", "members": [r],
                                    "acknowledged_at": None, "acknowledged": False})
                self.alarms.append(record)  # placeholder, published below
                e = len(self.events) - 1
            else:
                members = self.events[e]["members"]
                same = [j for j, i in enumerate(members) if self.records[i].key == record.key]
                if same:  # a cleared member detected again: it takes its place
                    old = self.records[members[same[0]]]
                    self.records[r] = replace(record, detected_at=old.detected_at,
                                              n_detections=old.n_detections + 1)
                    members[same[0]] = r
                else:
                    members.append(r)
            self.active[key] = r
            self.info[record.id] = {"onset_n": onset_fit_n, "n_post": n_now - onset_fit_n + 1}
            touched = [e, *self._refresh_partner(channel, dname)]
            return [self._publish(x) for x in dict.fromkeys(touched)]
        record = self.records[idx]
        info = self.info[record.id]
        onset_prev = int(info["onset_n"])
        n_post = n_now - onset_prev + 1
        update: dict[str, object] = {
            "last_detection": t,
            "n_detections": record.n_detections + 1,
            "asymmetric": asymmetric,
            "part": det.part,
            "causes": det.causes,
            **trend_fields,
        }
        enough_before = window.n.size > 0 and int(window.n[0]) <= onset_prev - 2
        if (not record.assessed and window.n.size >= MIN_WINDOW) or (
            n_post >= REASSESS_GROWTH * int(info["n_post"]) and enough_before
        ):
            fit = self._fit(window, baseline)
            fields, onset_fit_n = self._assessment(channel, baseline, window, fit, onset_n,
                                                   record.onset_cusum, t, direction)
            info["n_post"] = n_now - onset_fit_n + 1
            if (reaches_min_change(fields, baseline, direction)
                    and _on_its_side(window, onset_fit_n, baseline, direction)):
                update.update(fields)
                info["onset_n"] = onset_fit_n
        elif record.kind is FaultKind.WEAR and not enough_before and window.n.size >= 3:
            # the onset has left the window: keep kind and onset, follow the ramp
            update.update(self._wear_refresh(channel, baseline, window, direction,
                                             record))
        self.records[idx] = replace(record, **update)
        return [self._publish(self._event_of(idx))]

    def _event_for(self, record: Alarm) -> int | None:
        """The open event of the record's axis that it joins, if any (class docstring)."""
        lo, hi = _span([record])
        tau = _tau(record)
        best: tuple[float, int] | None = None
        for e, ev in enumerate(self.events):
            alarm = self.alarms[e]
            if alarm.axis != record.axis:
                continue
            members = [self.records[i] for i in ev["members"]]
            if alarm.active and any(m.key == record.key for m in members):
                return e
            m_lo, m_hi = _span(members)
            w = max(tau, *(_tau(m) for m in members))
            if lo - w <= m_hi and hi + w >= m_lo:
                dist = abs(record.onset - self.alarms[e].onset)
                if best is None or dist < best[0]:
                    best = (dist, e)
        return None if best is None else best[1]

    def _publish(self, e: int) -> Alarm:
        """Rebuild the public alarm of event `e` from its records."""
        ev = self.events[e]
        members = [self.records[i] for i in ev["members"]]
        primary = max(members, key=_standardized)  # first of equals: earliest member
        cleared = all(not m.active for m in members)
        if cleared:
            status = AlarmStatus.CLEARED
        elif ev["acknowledged"]:
            status = AlarmStatus.ACKNOWLEDGED
        else:
            status = AlarmStatus.OPEN
        others = sorted((m for m in members if m is not primary),
                        key=lambda m: (m.detected_at, m.id))
        alarm = replace(
            primary,
            id=str(ev["id"]),
            status=status,
            detected_at=min(m.detected_at for m in members),
            last_detection=max(m.last_detection for m in members),
            n_detections=sum(m.n_detections for m in members),
            side_effects=tuple({"parameter": m.parameter, "kind": str(m.kind),
                                "direction": m.direction, "magnitude": m.magnitude,
                                "detected_at": m.detected_at} for m in others),
            acknowledged_at=ev["acknowledged_at"],
            cleared_at=max(m.cleared_at for m in members) if cleared else None,
        )
        self.alarms[e] = alarm
        return alarm

    def _wear_refresh(self, channel: Channel, baseline: ChannelBaseline, window: Window,
                      direction: int, record: Alarm) -> dict[str, object]:
        """Slope, current value, magnitude and remaining life of an old wear alarm (line
        fit; the value before and its interval are kept)."""
        z = self._z
        level, level_std, slope, slope_std = fit_line(
            window.t, window.x, baseline.reference, weights=window.w, starts=window.start)
        mean = baseline.reference.mean
        limit = self.settings.limit_for(channel, mean, direction,
                                        baseline.design.min_change_used)
        lo, hi = record.value_before_interval
        return {
            "value_after": level,
            "value_after_interval": (level - z * level_std, level + z * level_std),
            "magnitude": level - record.value_before,
            "magnitude_interval": _interval(level - record.value_before, 0.5 * (hi - lo),
                                            z * level_std),
            "slope": slope,
            "slope_interval": (slope - z * slope_std, slope + z * slope_std),
            "relative_change": (level - mean) / abs(mean) if mean != 0 else None,
            "remaining_life": remaining_useful_life(level, slope, slope_std, limit,
                                                    confidence=self.settings.confidence,
                                                    direction=direction),
        }

    def clear(self, channel: Channel, direction: int, t: float) -> Alarm | None:
        """The parameter is back within bounds: clear its record (and the alarm once all
        records of its event are cleared); returns the alarm."""
        key = (channel.axis, channel.parameter, direction_name(direction))
        idx = self.active.pop(key, None)
        if idx is None:
            return None
        self.records[idx] = replace(self.records[idx], status=AlarmStatus.CLEARED,
                                    cleared_at=t)
        return self._publish(self._event_of(idx))

    def acknowledge(self, alarm_id: str, t: float | None) -> Alarm:
        """Mark an active alarm acknowledged."""
        for e, alarm in enumerate(self.alarms):
            if alarm.id == alarm_id:
                if not alarm.active:
                    msg = f"alarm_id {alarm_id!r} is cleared and cannot be acknowledged"
                    raise ValueError(msg)
                self.events[e]["acknowledged"] = True
                self.events[e]["acknowledged_at"] = t
                return self._publish(e)
        msg = f"alarm_id must name an alarm of this monitor, got {alarm_id!r}"
        raise ValueError(msg)

    # -- helpers ---------------------------------------------------------------------
    def _partner(self, channel: Channel) -> Channel | None:
        if channel.side not in ("pos", "neg"):
            return None
        other = "neg" if channel.side == "pos" else "pos"
        for c in self.channels:
            if c.axis == channel.axis and c.parameter == f"{channel.base}_{other}":
                return c
        return None

    def _asymmetric(self, channel: Channel, dname: str) -> bool:
        partner = self._partner(channel)
        return partner is not None and not self.is_active(partner, dname)

    def _refresh_partner(self, channel: Channel, dname: str) -> list[int]:
        """Events whose record of the partner direction is no longer asymmetric."""
        partner = self._partner(channel)
        if partner is None:
            return []
        idx = self.active.get((partner.axis, partner.parameter, dname))
        if idx is None or not self.records[idx].asymmetric:
            return []
        det = determine(self.causes, partner.parameter, dname, asymmetric=False)
        self.records[idx] = replace(self.records[idx], asymmetric=False, part=det.part,
                                    causes=det.causes)
        return [self._event_of(idx)]

    @staticmethod
    def _time_of(window: Window, n: int) -> float:
        hit = np.nonzero(window.n >= n)[0]
        return float(window.t[hit[0]]) if hit.size else float(window.t[0])

    def _fit(self, window: Window, baseline: ChannelBaseline,
             model: FaultKind | None = None) -> ChangeFit | None:
        if window.n.size < MIN_WINDOW:
            return None
        return fit_change(window.t, window.x, baseline.reference, weights=window.w,
                          starts=window.start, confidence=self.settings.confidence,
                          earliest=baseline.t_end, model=model)

    def _with_gap(self, window: Window, baseline: ChannelBaseline, fit: ChangeFit
                  ) -> tuple[ChangeFit, GapDating | None, float, tuple[float, float]]:
        """The fit, its date inside the gap, Lambda = RSS_ramp - RSS_step, and the times
        of the compared samples around the gap, with the samples set
        aside between the compared samples around the best step
        (:func:`monitor.classify.date_step_in_gap`) where there are any: they date the
        step, and their misfit to each model adds to Lambda (the kind may change; the
        fit then reports the other model). A set-aside sample's variance is its
        relative variance times the baseline's long-run variance (the larger, as its
        motion adds a bias of its own)."""
        lam = 2.0 * fit.log_likelihood_ratio
        k = int(np.searchsorted(window.t, fit.step_onset))
        if not window.aside_t.size or not 0 < k < window.t.size:
            return fit, None, lam, (math.nan, math.nan)
        late = window.aside_t >= baseline.t_end
        long_run_var = baseline.reference.long_run_std ** 2
        aside_t, aside_x = window.aside_t[late], window.aside_x[late]
        aside_v = window.aside_w[late] * long_run_var
        # a ramp is not dated by the step's place (its own span is the stretch's)
        j0, j1 = (_dating_span(window.t, aside_t, k) if fit.kind is FaultKind.BREAK
                  else (k - 1, k))
        unbiased = np.zeros(aside_t.size, dtype=bool)
        if j1 - j0 > 1:
            # the compared samples inside the span date the step with the set-aside
            # ones, without their common bias
            inner = slice(j0 + 1, j1)
            aside_t = np.concatenate((aside_t, window.t[inner]))
            order = np.argsort(aside_t, kind="stable")
            aside_t = aside_t[order]
            aside_x = np.concatenate((aside_x, window.x[inner]))[order]
            aside_v = np.concatenate((aside_v, window.w[inner] * long_run_var))[order]
            unbiased = np.concatenate((unbiased, np.ones(j1 - j0 - 1, dtype=bool)))[order]
        gap = (float(window.t[j0]), float(window.t[j1]), aside_t, aside_x, aside_v)
        conf = self.settings.confidence
        step = date_step_in_gap(*gap, fit.step_before, fit.step_after, confidence=conf,
                                unbiased=unbiased)
        if step is not None and j1 - j0 > 1:
            # reached across compared samples: the stretch dates the break, and the kind
            # stays the compared samples' (they are in Lambda already)
            return fit, step, lam, gap[:2]
        ramp = None if step is None else date_ramp_in_gap(*gap, fit, confidence=conf)
        if step is None or ramp is None:
            return fit, None, lam, (math.nan, math.nan)
        lam += ramp.rss - step.rss
        kind = FaultKind.BREAK if lam > 0.0 else FaultKind.WEAR
        if kind is not fit.kind:
            fit = self._fit(window, baseline, model=kind)
        if kind is FaultKind.BREAK:
            return fit, step, lam, gap[:2]
        # a ramp that the compared samples start just before the stretch may have
        # begun inside it: dated there
        return fit, ramp if fit.ramp_onset == gap[0] else None, lam, gap[:2]

    def _settings(self, baseline: ChannelBaseline) -> dict[str, object]:
        s = self.settings
        return {
            **baseline.design.to_dict(),
            "ar_order": baseline.reference.order,
            "baseline_samples": baseline.reference.n_samples,
            "excitation_threshold": s.excitation_threshold,
            "confidence": s.confidence,
            "window_samples": s.window_samples,
            "correlation_time": correlation_time(baseline),
        }

    def _assessment(
        self,
        channel: Channel,
        baseline: ChannelBaseline,
        window: Window,
        fit: ChangeFit | None,
        onset_n: int,
        onset_cusum: float,
        t: float,
        direction: int,
    ) -> tuple[dict[str, object], int]:
        """Alarm fields from a change fit (or from the CUSUM alone on a short window)."""
        z = self._z
        ref = baseline.reference
        mean = ref.mean
        if fit is None:
            post = window.n >= onset_n
            xs = window.x[post] if post.any() else window.x[-1:]
            after = float(np.mean(xs))
            half_after = z * ref.long_run_std / math.sqrt(xs.size)
            half_before = z * ref.long_run_std / math.sqrt(ref.n_samples)
            fields: dict[str, object] = {
                "kind": FaultKind.CHANGE,
                "onset": onset_cusum,
                "onset_interval": (onset_cusum, t),
                "onset_dated": True,
                "value_before": mean,
                "value_before_interval": (mean - half_before, mean + half_before),
                "value_after": after,
                "value_after_interval": (after - half_after, after + half_after),
                "magnitude": after - mean,
                "magnitude_interval": _interval(after - mean, half_before, half_after),
                "relative_change": (after - mean) / abs(mean) if mean != 0 else None,
                "slope": None,
                "slope_interval": None,
                "excitation": float(np.mean(window.exc[post])) if post.any()
                else float(window.exc[-1]),
                "remaining_life": None,
                "log_likelihood_ratio": math.nan,
                "distinguishable": False,
                "assessed": False,
            }
            return fields, onset_n
        fit, dated, lam, (t_before, t_after) = self._with_gap(window, baseline, fit)
        post = window.t >= fit.onset
        onset_fit_n = int(window.n[post][0]) if post.any() else int(window.n[-1])
        wear = fit.kind is FaultKind.WEAR
        onset, onset_interval = fit.onset, (fit.onset_low, fit.onset_high)
        if dated is not None:
            # the dated span replaces the gap's; the fit's other candidates within its
            # interval stay in it (a step's beyond the gap, a ramp's at any later start)
            onset = dated.onset
            low = fit.onset_low if fit.onset_low < t_before else dated.onset_low
            if wear:
                high = max(dated.onset_high, fit.onset_high)
            else:
                high = fit.onset_high if fit.onset_high > t_after else dated.onset_high
            onset_interval = (low, high)
        # Lambda (with the set-aside samples' part) in units of the window's misfit
        distinguishable = told_apart(lam, fit.misfit, self.settings.confidence)
        life = None
        if wear:
            limit = self.settings.limit_for(channel, mean, direction,
                                            baseline.design.min_change_used)
            life = remaining_useful_life(fit.value_after, fit.slope, fit.slope_std, limit,
                                         confidence=self.settings.confidence,
                                         direction=direction)
        fields = {
            # a kind is named only where step and ramp are told apart at the confidence
            # level; otherwise the alarm says so ("change") until a repeat detection can
            "kind": fit.kind if distinguishable else FaultKind.CHANGE,
            "onset": onset,
            "onset_interval": onset_interval,
            # dated inside a stretch of set-aside samples that do not tell where
            "onset_dated": dated is None or not dated.whole,
            "value_before": fit.value_before,
            "value_before_interval": (fit.value_before - z * fit.value_before_std,
                                      fit.value_before + z * fit.value_before_std),
            "value_after": fit.value_after,
            "value_after_interval": (fit.value_after - z * fit.value_after_std,
                                     fit.value_after + z * fit.value_after_std),
            "magnitude": fit.value_after - fit.value_before,
            "magnitude_interval": _interval(fit.value_after - fit.value_before,
                                            z * fit.value_before_std, z * fit.value_after_std),
            "relative_change": (fit.value_after - mean) / abs(mean) if mean != 0 else None,
            "slope": fit.slope if wear else None,
            "slope_interval": (fit.slope - z * fit.slope_std, fit.slope + z * fit.slope_std)
            if wear else None,
            "excitation": float(np.mean(window.exc[post])) if post.any()
            else float(window.exc[-1]),
            "remaining_life": life,
            "log_likelihood_ratio": 0.5 * lam,
            "distinguishable": distinguishable,
            "assessed": True,
        }
        return fields, onset_fit_n

    # -- state -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, object]:
        return {
            "records": [a.to_dict() for a in self.records],
            "active": [[list(k), i] for k, i in self.active.items()],
            "info": {k: dict(x) for k, x in self.info.items()},
            "events": [{"id": ev["id"], "members": list(ev["members"]),
                        "acknowledged": ev["acknowledged"],
                        "acknowledged_at": ev["acknowledged_at"]} for ev in self.events],
            "counter": self.counter,
            "n_records": self.n_records,
        }

    def load(self, d: Mapping) -> None:
        """Inverse of :meth:`to_dict`; also reads the book of a version-1 state (one
        alarm per record, no events: each alarm becomes an event of its own)."""
        if "records" in d:
            self.records = [Alarm.from_dict(a) for a in d["records"]]
            self.events = [{"id": str(ev["id"]), "members": [int(i) for i in ev["members"]],
                            "acknowledged": bool(ev["acknowledged"]),
                            "acknowledged_at": None if ev["acknowledged_at"] is None
                            else float(ev["acknowledged_at"])} for ev in d["events"]]
            self.n_records = int(d["n_records"])
        else:
            self.records = [Alarm.from_dict(a) for a in d["alarms"]]
            self.events = [{"id": a.id, "members": [i],
                            "acknowledged": a.status is AlarmStatus.ACKNOWLEDGED,
                            "acknowledged_at": a.acknowledged_at}
                           for i, a in enumerate(self.records)]
            self.n_records = int(d["counter"])
        self.active = {tuple(k): int(i) for k, i in d["active"]}
        self.info = {str(k): {"onset_n": int(x["onset_n"]), "n_post": int(x["n_post"])}
                     for k, x in d["info"].items()}
        self.counter = int(d["counter"])
        self.alarms = list(self.records[: len(self.events)])
        for e in range(len(self.events)):
            self._publish(e)


def reaches_min_change(fields: Mapping[str, object], baseline: ChannelBaseline,
                       direction: int) -> bool:
    """Whether an assessed change is worth an alarm: it reaches the smallest change.

    With m the channel's smallest change (``design.min_change`` [parameter unit]),
    d = +1 / -1 the direction, h_b, h_a the half-widths of the values before and
    after and h = sqrt(h_b^2 + h_a^2) that of the magnitude, both must hold:

    * the change, with its interval, reaches m: d (value_after - value_before) + h >= m;
    * so does the level after, from the baseline mean mu: d (value_after - mu) + h_a >= m.

    (:class:`AlarmBook` also asks that the values from the onset on lie, on average, on
    the change's side of mu.)

    A change whose whole interval lies below m is not an alarm; nor is a detection
    whose level has not left the baseline in its direction (a wiggle after a larger
    change, seen by the prewhitened CUSUM as a burst of innovations).

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> cb = NS(design=NS(min_change=0.5), reference=NS(mean=5.0))
    >>> f = {"magnitude": 3.0, "magnitude_interval": (2.8, 3.2), "value_after": 8.0,
    ...      "value_after_interval": (7.9, 8.1)}
    >>> reaches_min_change(f, cb, 1), reaches_min_change(f, cb, -1)
    (True, False)
    >>> wiggle = {"magnitude": -0.05, "magnitude_interval": (-0.2, 0.1),
    ...           "value_after": 7.95, "value_after_interval": (7.85, 8.05)}
    >>> reaches_min_change(wiggle, cb, -1)
    False
    """
    m = float(baseline.design.min_change)
    lo, hi = fields["magnitude_interval"]
    a_lo, a_hi = fields["value_after_interval"]
    h = 0.5 * (hi - lo)
    h_a = 0.5 * (a_hi - a_lo)
    change = direction * float(fields["magnitude"]) + h
    level = direction * (float(fields["value_after"]) - baseline.reference.mean) + h_a
    return bool(change >= m and level >= m)


#: Fewest monitored samples after a fitted change before it opens an alarm.
MIN_CHANGE_SAMPLES = 2


def _seen_twice(window: Window, fit: ChangeFit | None, fields: Mapping[str, object]) -> bool:
    """The fitted change reaches at least MIN_CHANGE_SAMPLES samples after its onset.
    A step always does (its change time is searched with two samples after it); a ramp
    may start at the last sample but one and then fit the last sample alone, and one
    estimate off its neighbours, at the end of a recording, is no change that anything
    confirms. The last, partial window of a 90-s multi-sine read x's Coulomb friction
    2.2 N (19 %) below the full windows before it and opened a "wear" there. Without a
    fit (a window too short for one) the CUSUM's own onset stands. Only at the end of
    a replayed history (``final``): a stream opens such an alarm at once (waiting for
    a second estimate doubled the closed-loop campaign's median break delay, 2.0 ->
    3.9 s) and its next samples update or clear it."""
    if fit is None:
        return True
    onset = float(fields["onset"])  # type: ignore[arg-type]
    return int(np.count_nonzero(window.t > onset)) >= MIN_CHANGE_SAMPLES


def _on_its_side(window: Window, onset_n: int, baseline: ChannelBaseline,
                 direction: int) -> bool:
    """The monitored values from the onset on lie, on average, on the change's side of
    the baseline mean: d (mean(x[n >= onset]) - mu) > 0 (a change model fitted to a
    last outlier can extrapolate beyond the baseline while the data stay on the
    other side)."""
    post = window.x[window.n >= onset_n]
    if post.size == 0:
        return True
    return bool(direction * (math.fsum(post.tolist()) / post.size - baseline.reference.mean) > 0)


def correlation_time(baseline: ChannelBaseline) -> float:
    """Integrated correlation time of a channel's baseline estimates [s].

    tau = T_s (sigma_lr / sigma)^2 = T_s sum_k rho_k (k over all lags): the time over
    which the estimates are correlated (T_s for white estimates), with sigma_lr the
    long-run and sigma the marginal std of the baseline's AR model and T_s the
    monitored sample period.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> ref = NS(std=0.1, long_run_std=0.3)
    >>> round(correlation_time(NS(reference=ref, design=NS(sample_period=0.5))), 6)
    4.5
    """
    ref = baseline.reference
    period = float(baseline.design.sample_period)
    if not ref.std > 0:
        return period
    return period * max(1.0, (ref.long_run_std / ref.std) ** 2)


def _interval(mag: float, half_before: float, half_after: float) -> tuple[float, float]:
    h = math.hypot(half_before, half_after)
    return (mag - h, mag + h)


def _standardized(record: Alarm) -> float:
    """|magnitude| / sigma_lr of a record (0 when unknown)."""
    std = record.settings.get("long_run_std")
    if not isinstance(std, float | int) or not std > 0 or not math.isfinite(record.magnitude):
        return 0.0
    return abs(record.magnitude) / float(std)


def _tau(record: Alarm) -> float:
    """The grouping window of a record's channel [s] (its correlation time)."""
    tau = record.settings.get("correlation_time", record.settings.get("sample_period", 0.0))
    return float(tau) if tau is not None and math.isfinite(float(tau)) else 0.0


def _span(records: Sequence[Alarm]) -> tuple[float, float]:
    """Onset span of records: the union of their onset intervals [s]."""
    lo, hi = math.inf, -math.inf
    for r in records:
        a, b = r.onset_interval
        a = r.onset if not math.isfinite(a) else a
        b = r.onset if not math.isfinite(b) else b
        lo, hi = min(lo, a, r.onset), max(hi, b, r.onset)
    return lo, hi
