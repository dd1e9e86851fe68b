"""Alarm bookkeeping shared by the streaming monitor and the batch replay.

Both paths call :meth:`AlarmBook.detect` and :meth:`AlarmBook.clear` with the same
arguments in the same order (by monitored sample, then by channel), so that they
produce the same alarms.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.stats import norm

from ._types import FloatArray
from .alarm import Alarm, AlarmStatus
from .baseline import ChannelBaseline
from .channels import Channel
from .classify import MIN_WINDOW, ChangeFit, FaultKind, fit_change, fit_line
from .determination import CauseTable, determine
from .rul import remaining_useful_life
from .settings import MonitorSettings
from .trend import TrendState

#: A repeated detection re-runs the classification once the samples since the onset
#: have grown by this factor (a geometric schedule: O(log n) assessments per alarm).
REASSESS_GROWTH = 1.5


@dataclass(frozen=True, slots=True, eq=False)
class Window:
    """Recent monitored samples of one channel (oldest first), shape (n,) each."""

    n: FloatArray       # channel sample counter (int)
    t: FloatArray       # [s]
    x: FloatArray       # [parameter unit]
    w: FloatArray       # relative variance
    exc: FloatArray     # excitation
    start: FloatArray   # predictor restart (bool)


def direction_name(direction: int) -> str:
    """'up' for +1, 'down' for -1."""
    return "up" if direction > 0 else "down"


class AlarmBook:
    """All alarms of a monitor, the active one per (axis, parameter, direction)."""

    def __init__(self, channels: Sequence[Channel], causes: CauseTable,
                 settings: MonitorSettings) -> None:
        self.channels = tuple(channels)
        self.causes = causes
        self.settings = settings
        self._z = float(norm.ppf(0.5 + settings.confidence / 2.0))
        self.alarms: list[Alarm] = []
        self.active: dict[tuple[str, str, str], int] = {}
        self.info: dict[str, dict[str, object]] = {}
        self.counter = 0

    # -- queries ---------------------------------------------------------------------
    def is_active(self, channel: Channel, direction: str) -> bool:
        return (channel.axis, channel.parameter, direction) in self.active

    def active_for(self, channel: Channel) -> list[Alarm]:
        """Active alarms of a channel, most recent detection last."""
        found = [self.alarms[i] for (ax, p, _), i in self.active.items()
                 if ax == channel.axis and p == channel.parameter]
        return sorted(found, key=lambda a: (a.last_detection, a.id))

    def channel_kind(self, channel: Channel) -> tuple[FaultKind, str | None]:
        """Kind shown for a channel with active alarms (break wins) and the latest id."""
        act = self.active_for(channel)
        if not act:
            return FaultKind.NONE, None
        kind = FaultKind.BREAK if any(a.kind is FaultKind.BREAK for a in act) else FaultKind.WEAR
        return kind, act[-1].id

    # -- events ----------------------------------------------------------------------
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
    ) -> list[Alarm]:
        """A CUSUM detection: open a new alarm or update the active one."""
        dname = direction_name(direction)
        key = (channel.axis, channel.parameter, dname)
        changed: list[Alarm] = []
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
            self.counter += 1
            alarm_id = f"{channel.key}-{dname}-{self.counter}"
            fields, onset_fit_n = self._assessment(channel, baseline, window, fit, onset_n,
                                                   onset_cusum, t, direction)
            alarm = Alarm(
                id=alarm_id,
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
            self.alarms.append(alarm)
            self.active[key] = len(self.alarms) - 1
            self.info[alarm_id] = {
                "onset_n": onset_fit_n,
                "n_post": n_now - onset_fit_n + 1,
            }
            changed.append(alarm)
            changed.extend(self._refresh_partner(channel, dname))
            return changed
        alarm = self.alarms[idx]
        info = self.info[alarm.id]
        onset_prev = int(info["onset_n"])
        n_post = n_now - onset_prev + 1
        update: dict[str, object] = {
            "last_detection": t,
            "n_detections": alarm.n_detections + 1,
            "asymmetric": asymmetric,
            "part": det.part,
            "causes": det.causes,
            **trend_fields,
        }
        enough_before = window.n.size > 0 and int(window.n[0]) <= onset_prev - 2
        if (not alarm.assessed and window.n.size >= MIN_WINDOW) or (
            n_post >= REASSESS_GROWTH * int(info["n_post"]) and enough_before
        ):
            fit = self._fit(window, baseline)
            fields, onset_fit_n = self._assessment(channel, baseline, window, fit, onset_n,
                                                   alarm.onset_cusum, t, direction)
            update.update(fields)
            info["onset_n"] = onset_fit_n
            info["n_post"] = n_now - onset_fit_n + 1
        elif alarm.kind is FaultKind.WEAR and not enough_before and window.n.size >= 3:
            # the onset has left the window: keep kind and onset, follow the ramp
            update.update(self._wear_refresh(channel, baseline, window, direction))
        alarm = replace(alarm, **update)
        self.alarms[idx] = alarm
        changed.append(alarm)
        return changed

    def _wear_refresh(self, channel: Channel, baseline: ChannelBaseline, window: Window,
                      direction: int) -> dict[str, object]:
        """Slope, current value and remaining life of an old wear alarm (line fit)."""
        z = self._z
        level, level_std, slope, slope_std = fit_line(
            window.t, window.x, baseline.reference, weights=window.w, starts=window.start)
        mean = baseline.reference.mean
        limit = self.settings.limit_for(channel, mean, direction,
                                        baseline.design.min_change_used)
        return {
            "value_after": level,
            "value_after_interval": (level - z * level_std, level + z * level_std),
            "slope": slope,
            "slope_interval": (slope - z * slope_std, slope + z * slope_std),
            "relative_change": (level - mean) / abs(mean) if mean != 0 else None,
            "remaining_life": remaining_useful_life(level, slope, slope_std, limit,
                                                    confidence=self.settings.confidence,
                                                    direction=direction),
        }

    def clear(self, channel: Channel, direction: int, t: float) -> Alarm | None:
        """The parameter is back within bounds: clear the active alarm."""
        key = (channel.axis, channel.parameter, direction_name(direction))
        idx = self.active.pop(key, None)
        if idx is None:
            return None
        alarm = replace(self.alarms[idx], status=AlarmStatus.CLEARED, cleared_at=t)
        self.alarms[idx] = alarm
        return alarm

    def acknowledge(self, alarm_id: str, t: float | None) -> Alarm:
        """Mark an active alarm acknowledged."""
        for i, alarm in enumerate(self.alarms):
            if alarm.id == alarm_id:
                if not alarm.active:
                    msg = f"alarm_id {alarm_id!r} is cleared and cannot be acknowledged"
                    raise ValueError(msg)
                new = replace(alarm, status=AlarmStatus.ACKNOWLEDGED, acknowledged_at=t)
                self.alarms[i] = new
                return new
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

    def _refresh_partner(self, channel: Channel, dname: str) -> list[Alarm]:
        partner = self._partner(channel)
        if partner is None:
            return []
        idx = self.active.get((partner.axis, partner.parameter, dname))
        if idx is None or not self.alarms[idx].asymmetric:
            return []
        det = determine(self.causes, partner.parameter, dname, asymmetric=False)
        alarm = replace(self.alarms[idx], asymmetric=False, part=det.part, causes=det.causes)
        self.alarms[idx] = alarm
        return [alarm]

    @staticmethod
    def _time_of(window: Window, n: int) -> float:
        hit = np.nonzero(window.n >= n)[0]
        return float(window.t[hit[0]]) if hit.size else float(window.t[0])

    def _fit(self, window: Window, baseline: ChannelBaseline) -> ChangeFit | None:
        if window.n.size < MIN_WINDOW:
            return None
        return fit_change(window.t, window.x, baseline.reference, weights=window.w,
                          starts=window.start, confidence=self.settings.confidence)

    def _settings(self, baseline: ChannelBaseline) -> dict[str, object]:
        s = self.settings
        return {
            **baseline.design.to_dict(),
            "ar_order": baseline.reference.order,
            "baseline_samples": baseline.reference.n_samples,
            "excitation_threshold": s.excitation_threshold,
            "confidence": s.confidence,
            "window_samples": s.window_samples,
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
                "kind": FaultKind.BREAK,
                "onset": onset_cusum,
                "onset_interval": (onset_cusum, t),
                "value_before": mean,
                "value_before_interval": (mean - half_before, mean + half_before),
                "value_after": after,
                "value_after_interval": (after - half_after, after + half_after),
                "magnitude": after - mean,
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
        post = window.t >= fit.onset
        onset_fit_n = int(window.n[post][0]) if post.any() else int(window.n[-1])
        wear = fit.kind is FaultKind.WEAR
        life = None
        if wear:
            limit = self.settings.limit_for(channel, mean, direction,
                                            baseline.design.min_change_used)
            life = remaining_useful_life(fit.value_after, fit.slope, fit.slope_std, limit,
                                         confidence=self.settings.confidence,
                                         direction=direction)
        fields = {
            "kind": fit.kind,
            "onset": fit.onset,
            "onset_interval": (fit.onset_low, fit.onset_high),
            "value_before": fit.value_before,
            "value_before_interval": (fit.value_before - z * fit.value_before_std,
                                      fit.value_before + z * fit.value_before_std),
            "value_after": fit.value_after,
            "value_after_interval": (fit.value_after - z * fit.value_after_std,
                                     fit.value_after + z * fit.value_after_std),
            "magnitude": fit.value_after - fit.value_before,
            "relative_change": (fit.value_after - mean) / abs(mean) if mean != 0 else None,
            "slope": fit.slope if wear else None,
            "slope_interval": (fit.slope - z * fit.slope_std, fit.slope + z * fit.slope_std)
            if wear else None,
            "excitation": float(np.mean(window.exc[post])) if post.any()
            else float(window.exc[-1]),
            "remaining_life": life,
            "log_likelihood_ratio": fit.log_likelihood_ratio,
            "distinguishable": fit.distinguishable,
            "assessed": True,
        }
        return fields, onset_fit_n

    # -- state -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, object]:
        return {
            "alarms": [a.to_dict() for a in self.alarms],
            "active": [[list(k), i] for k, i in self.active.items()],
            "info": {k: dict(x) for k, x in self.info.items()},
            "counter": self.counter,
        }

    def load(self, d: Mapping) -> None:
        self.alarms = [Alarm.from_dict(a) for a in d["alarms"]]
        self.active = {tuple(k): int(i) for k, i in d["active"]}
        self.info = {str(k): {"onset_n": int(x["onset_n"]), "n_post": int(x["n_post"])}
                     for k, x in d["info"].items()}
        self.counter = int(d["counter"])
