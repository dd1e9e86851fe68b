"""Cycle-synchronous comparison: a repeating motion's estimates, compared phase by phase.

A machine that repeats a cycle of moves (pick and place, a test cycle, a mix of
segments) gives window estimates that repeat with the cycle: a window's bias (what the
model leaves out, the split of the collinear friction terms) is a function of the motion
it holds, and the same phase of the cycle holds the same motion. On a healthy 180-s
simulated mix of circle, point-to-point and multi-sine segments (40-s cycle), the
baseline's Coulomb estimates of x scatter by 0.75 N across the cycle, but an estimate
differs from the one a cycle earlier by 0.12 N: the scatter across the cycle, not the
noise, set what the monitor could resolve, and the axis was ``not_enough_baseline``.

Where a single recording's motion repeats (``api.analysis.motion_cycle``), analyze
therefore

1. refines the period from the recording's 0.1-s speed profile (:func:`refine_period`:
   the autocorrelation's peak at the largest whole multiple of the period, to a
   fraction of a bin);
2. tries the comparison on the chosen windows (each against the reference window
   nearest in phase, to half a step; :data:`PRECHECK_GAIN`) and, where it roughly
   pays, places the windows on a grid that the period holds a whole number of times
   (:func:`aligned_grid`: a step of a whole number of decimated samples that divides
   the period's, as near the chosen step as may be), so that the window k cycles later
   holds the same motion;
3. takes the first whole cycle of windows as the *reference cycle* and compares every
   later estimate with the reference estimate of its phase (:func:`reference_cycle`):

       x'_j = x_j - x_ref(phase_j) + mean(x_ref),
       var'_j = var_j + var_ref(phase_j),  excitation'_j = min(e_j, e_ref(phase_j)),

   the reference cycle itself is then not compared (it is the reference), and the
   monitor's baseline is the stretch after it. x' is in the parameter's unit at its
   reference level, and a change of the parameter passes through unchanged.

A monitored parameter is compared phase by phase only where that pays: the robust
scatter of x' over the baseline after the reference cycle must be below
:data:`CYCLE_GAIN` of that of x (a circle at constant speed, whose estimates do not
follow the phase, keeps its plain comparison; x' would have twice the variance). The
baseline must then hold the reference cycle and the monitor's minimum of compared
estimates after it, in at most half the recording; otherwise nothing changes.

A fault inside the reference cycle would be in the reference: the estimates after it
then differ from the reference at the phases before the fault. The baseline after the
reference must agree with it (:func:`reference_offset`): a mean phase-matched difference
of at least half the smallest change, and 3.3 of its standard errors, makes the axis
``not_enough_baseline`` (a change inside the reference cycle?).

One cycle: where the default baseline cannot decide an axis and two cycles do not fit
in half the recording (a 120-s recording of a 40-s cycle), the baseline is the
reference cycle and the monitor's minimum of compared estimates after it, one estimate
every half window. Its noise model then sees the reference's errors only at the phases
those estimates hold; at the others the reference's own error would read as a change
that comes back every cycle (a healthy 60-s circle, 20-s cycle, showed two such
"breaks" 20 s apart). Later estimates are therefore compared only at the phases the
baseline compared (``seen_only``); the others are set aside, and a change among them is
dated from them (``monitor.classify.date_step_in_gap``).

Not yet: the service (a configured ``[baseline] duration``) and histories of several
runs compare as before.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from monitor.channels import Channel, channel_values

from ._types import FloatArray

#: A parameter is compared phase by phase when that cuts the robust scatter of its
#: baseline estimates to below this share (a variance below a quarter).
CYCLE_GAIN = 0.5
#: The period is refined at most at this many multiples of it (its precision grows
#: with the multiple; 8 gives milliseconds on the test set's cycles, and the cost of the
#: search grows with it).
MAX_MULTIPLE = 8
#: Before the recording is identified again on the aligned grid, the comparison is
#: tried on the chosen grid (each window against the reference window nearest in phase,
#: to half a step): it must cut the scatter below this share, or nothing is done.
PRECHECK_GAIN = 0.8
#: The grid's phase may drift over the recording by at most this share of its step.
CYCLE_DRIFT = 0.1
#: An aligned step is taken within this factor of the chosen one.
STEP_FACTOR = 1.5
#: The reference cycle's offset test: z at least this (two-sided 0.001) ...
OFFSET_Z = 3.3
#: ... and at least this many smallest changes.
OFFSET_FACTOR = 0.5


def refine_period(profile: FloatArray, bin_s: float,
                  coarse: float) -> tuple[float, float] | None:
    """The period [s] of a speed profile (``bin_s`` [s] bins) near ``coarse`` [s], and
    how well the profile determines it [s].

    The mean squared difference of the profile and itself shifted by a lag L,
    d(L) = mean((v_t - v_{t+L})^2), has its minimum at k periods. For k = 1, 2, ...
    (lags up to half the profile, k at most MAX_MULTIPLE) the minimum near k times the
    last period is located to a fraction of a bin (parabola through it and its
    neighbours), and divided by k. The
    uncertainty is the lag shift that doubles the remaining mismatch d_min (the part of
    the motion that does not repeat), sqrt(2 d_min / d''), over k: a smooth profile
    (a slow speed swing) has a flat minimum and determines its period poorly, sharp
    moves well. None when no minimum is found.

    Examples
    --------
    >>> t = np.arange(0.0, 60.0, 0.1)
    >>> v = 1.0 + np.sin(2 * np.pi * t / 7.23) + 0.3 * np.sin(4 * np.pi * t / 7.23)
    >>> period, uncertainty = refine_period(v, 0.1, 7.0)
    >>> round(period, 2), bool(uncertainty < 0.01)
    (7.23, True)
    """
    x = np.asarray(profile, dtype=float)
    if x.size < 8 or not np.all(np.isfinite(x)) or not (coarse > 0 and bin_s > 0):
        return None
    n = x.size
    period = float(coarse)
    k_max = min(MAX_MULTIPLE, int(0.5 * n * bin_s // period))
    found = None
    for k in range(1, k_max + 1):
        centre = k * period / bin_s
        lo = max(1, int(math.floor(centre - max(2.0, 0.05 * centre))))
        hi = min(n // 2, int(math.ceil(centre + max(2.0, 0.05 * centre))))
        if hi - lo < 2:
            break
        lags = np.arange(lo, hi + 1)
        d = np.array([np.mean((x[:n - L] - x[L:]) ** 2) for L in lags])
        i = int(np.argmin(d))
        if i == 0 or i == d.size - 1:
            break  # the minimum is at the edge of the search: no minimum here
        a, b, c = d[i - 1], d[i], d[i + 1]
        curv = a - 2.0 * b + c
        if not curv > 0:
            break
        frac = float(np.clip(0.5 * (a - c) / curv, -0.5, 0.5))
        b_min = max(0.0, b - 0.125 * (a - c) ** 2 / curv)
        period = float((lags[i] + frac) * bin_s / k)
        found = (period, float(math.sqrt(2.0 * b_min / curv) * bin_s / k))
    return found


@dataclass(frozen=True, slots=True, kw_only=True)
class CycleGrid:
    """Windows aligned with the motion's cycle.

    Attributes
    ----------
    period : float
        The refined period [s].
    step, window : float
        The aligned window step and length [s] (window a whole number of steps).
    n_phases : int
        Steps per cycle.
    drift : float
        How far the grid's phase may drift over the recording [s] (the rounding of the
        period to whole samples and its uncertainty).
    """

    period: float
    step: float
    window: float
    n_phases: int
    drift: float


def aligned_grid(period: float, unit: float, window: float, step: float,
                 duration: float, uncertainty: float = 0.0) -> CycleGrid | None:
    """A window step of whole decimated samples that divides the period's (module doc).

    The period holds N = round(period / unit) decimated samples (``unit`` [s] apart); of the
    divisors m of N with N / m decimated samples per step within STEP_FACTOR of `step`,
    the one nearest it. The window keeps its number of steps. None where no divisor
    fits, or the phase would drift by more than CYCLE_DRIFT of a step over `duration`
    [s], with the period's `uncertainty` [s] counted as drift.

    Examples
    --------
    >>> g = aligned_grid(7.2, 0.01, 0.5, 0.5, 60.0)
    >>> g.n_phases, round(g.step, 3), round(g.window, 3), g.drift
    (15, 0.48, 0.48, 0.0)
    """
    n_dec = round(period / unit)
    blocks = max(1, round(window / step))
    if n_dec < 2:
        return None
    best = None
    for m in range(1, n_dec + 1):
        if n_dec % m:
            continue
        s = round(n_dec // m * unit, 9)
        if not (step / STEP_FACTOR <= s <= step * STEP_FACTOR):
            continue
        if best is None or abs(math.log(s / step)) < abs(math.log(best[1] / step)):
            best = (m, s)
    if best is None:
        return None
    m, s = best
    drift = (abs(n_dec * unit - period) + uncertainty) * duration / period
    if drift > CYCLE_DRIFT * s:
        return None
    return CycleGrid(period=float(period), step=float(s), window=round(blocks * s, 9),
                     n_phases=int(m), drift=float(drift))


@dataclass(frozen=True, slots=True, kw_only=True)
class CycleReference:
    """The phase-by-phase comparison of an estimate table (module doc).

    Attributes
    ----------
    theta, std, excitation : ndarray, shape (n_rows, n_params)
        The table's, with the compared columns referenced to their phase.
    n_rows : int
        Rows of the baseline (the reference cycle and the stretch after it).
    reference_rows : int
        Rows of the reference cycle (the first ``reference_rows`` rows).
    parameters : dict
        Per compared channel key: ``scatter`` (robust scatter of x' over the baseline
        after the reference), ``plain_scatter`` (that of x) and ``level`` (the
        channel's value at the reference cycle's mean: what x' reads unchanged).
    unseen : ndarray of bool, shape (n_rows, n_params), or None
        With ``seen_only``: True where an estimate after the baseline is at a phase the
        baseline did not compare (not compared; its value dates a change among them).
    """

    theta: FloatArray
    std: FloatArray
    excitation: FloatArray
    n_rows: int
    reference_rows: int
    parameters: dict
    unseen: FloatArray | None = None


def _scatter(x: FloatArray) -> float:
    x = x[np.isfinite(x)]
    if x.size < 3:
        return math.inf
    return 1.4826 * float(np.median(np.abs(x - np.median(x))))


def reference_cycle(t_start: FloatArray, t_first: float, theta: FloatArray, std: FloatArray,
                    excitation: FloatArray, period: float, channels: Sequence[Channel],
                    threshold: float, least: int, n_min: int, n_max: int,
                    cycles: int = 1, gain: float = CYCLE_GAIN,
                    seen_only: bool = False) -> CycleReference | None:
    """The table referenced phase by phase, or None where it does not pay (module doc).

    ``t_start`` (n_rows,) are the windows' first sample times [s], ``t_first`` [s] the
    recording's first, `period` [s] the cycle's. The reference cycle is the windows
    starting within the first period; each later window is compared with the one of
    them nearest in phase (exact on a grid aligned with the cycle, to half a step on
    another: :func:`aligned_grid`), none further than half a step. `least` compared
    estimates per channel are needed after the reference cycle, within `n_max` rows;
    the baseline is at least `n_min` rows and holds `cycles` whole cycles (the
    reference's own errors repeat every cycle: with 2, the monitor's noise model sees
    all of them). A channel is compared so where that cuts its scatter below `gain`.
    `seen_only`: an estimate after the baseline is compared only at a phase that the
    baseline compared after the reference (module doc, "one cycle"); the others are
    marked ``unseen``.
    """
    n = theta.shape[0]
    t0 = np.asarray(t_start, dtype=float) - t_first
    if n < 3 or np.any(np.diff(t0) <= 0) or not period > 0:
        return None
    step = float(np.median(np.diff(t0)))
    in_ref = t0 < period - 0.5 * step
    ref_idx = np.nonzero(in_ref)[0]
    n_ref = int(ref_idx.size)
    if n_ref < 1 or n_ref >= n or np.any(ref_idx != np.arange(n_ref)):
        return None
    # the reference window nearest in phase (circular), by bisection on its start times
    phase_t = np.mod(t0, period)
    ref_t = t0[:n_ref]
    hi = np.clip(np.searchsorted(ref_t, phase_t), 0, n_ref - 1)
    lo = np.clip(hi - 1, 0, n_ref - 1)
    cand = np.stack([lo, hi, np.zeros_like(hi), np.full_like(hi, n_ref - 1)], axis=1)
    dist = np.abs((phase_t[:, None] - ref_t[cand] + 0.5 * period) % period - 0.5 * period)
    best = np.argmin(dist, axis=1)
    r = cand[np.arange(n), best]
    has_ref = dist[np.arange(n), best] <= 0.5 * step + 1e-9
    whole = np.nonzero(t0 >= cycles * period - 0.5 * step)[0]
    if not whole.size:
        return None
    n_cycles = int(whole[0])
    excited = (excitation >= threshold) & np.isfinite(std)
    new_theta = theta.copy()
    new_std = std.copy()
    new_exc = excitation.copy()
    plain = channel_values(channels, theta)
    chosen: dict[str, dict[str, float]] = {}
    n_rows = n_min
    kept: dict[int, FloatArray] = {}
    for c, ch in enumerate(channels):
        cols = list(ch.sources)
        ref_ok = np.all(excited[r][:, cols], axis=1) & has_ref & ~in_ref
        ok = ref_ok & np.all(excited[:, cols], axis=1)
        own = np.all(excited[:n_ref][:, cols], axis=1)
        if not own.any():
            continue
        mean_ref = theta[:n_ref][own][:, cols].mean(axis=0)
        x = theta[:, cols] - theta[r][:, cols] + mean_ref
        trial = theta.copy()
        trial[:, cols] = x
        ref_values = channel_values(channels, trial)[:, c]
        counts = np.cumsum(ok)
        reach = np.nonzero(counts >= least)[0]
        if not reach.size:
            continue
        n_c = max(n_min, int(reach[0]) + 1, n_cycles)
        if n_c > n_max:
            continue
        span = np.arange(n) < n_c
        after = span & ~in_ref
        s_new = _scatter(np.where(ok & after, ref_values, np.nan))
        s_old = _scatter(np.where(after & np.all(excited[:, cols], axis=1), plain[:, c],
                                  np.nan))
        if not (s_new < gain * s_old):
            continue
        at_mean = theta[0].copy()
        at_mean[cols] = mean_ref
        level = float(channel_values(channels, at_mean[None])[0, c])
        chosen[ch.key] = {"scatter": s_new, "plain_scatter": s_old, "level": level}
        n_rows = max(n_rows, n_c)
        kept[c] = ok
        for j, i in enumerate(cols):
            new_theta[:, i] = x[:, j]
            new_std[:, i] = np.sqrt(std[:, i] ** 2 + std[r, i] ** 2)
            new_exc[:, i] = np.where(ok, np.minimum(excitation[:, i], excitation[r, i]), 0.0)
    if not chosen:
        return None
    unseen = None
    if seen_only:
        rows = np.arange(n)
        unseen = np.zeros(theta.shape, dtype=bool)
        for c, ok in kept.items():
            seen = np.zeros(n_ref, dtype=bool)
            seen[r[ok & (rows < n_rows)]] = True
            later_unseen = (rows >= n_rows) & ~seen[r]
            for i in channels[c].sources:
                unseen[:, i] |= later_unseen
    return CycleReference(theta=new_theta, std=new_std, excitation=new_exc, n_rows=n_rows,
                          reference_rows=n_ref, parameters=chosen, unseen=unseen)


def reference_offset(ref: CycleReference, channels: Sequence[Channel],
                     min_change: Callable[[Channel, float], float],
                     ) -> dict[str, dict[str, float]]:
    """Compared channels whose baseline after the reference cycle differs from it.

    The mean of x' - mean(x_ref) over the compared baseline estimates after the
    reference, against its standard error (the robust scatter over the square root of
    the number of phases they hold, each phase's reference error counted once) and
    ``min_change(channel, level)`` [parameter unit]: returned where it is at least
    OFFSET_Z standard errors and OFFSET_FACTOR smallest changes, with ``change``,
    ``z`` and ``min_change``.
    """
    values = channel_values(channels, ref.theta)
    out = {}
    rows = np.arange(values.shape[0])
    for c, ch in enumerate(channels):
        if ch.key not in ref.parameters:
            continue
        cols = list(ch.sources)
        ok = ((rows >= ref.reference_rows) & (rows < ref.n_rows)
              & np.all(ref.excitation[:, cols] > 0, axis=1))
        x = values[ok, c]
        if x.size < 3:
            continue
        ref_level = float(ref.parameters[ch.key]["level"])
        d = float(np.mean(x) - ref_level)
        n_phase = max(1, min(int(x.size), ref.reference_rows))
        se = _scatter(x) / math.sqrt(n_phase)
        smallest = float(min_change(ch, ref_level))
        if abs(d) >= OFFSET_FACTOR * smallest and abs(d) >= OFFSET_Z * se:
            out[ch.key] = {"change": d, "z": abs(d) / se if se > 0 else math.inf,
                           "min_change": smallest}
    return out
