"""Break or wear: likelihood ratio of a step against a ramp over the same window.

Seed section 2.2: a broken part shows as a fast change of a parameter, a wearing part
as a gradual one. The change happens to the *physical* parameter theta(t); the
estimates x_i see it through the adaptation law's low-pass, the same low-pass that
colours their noise. With the baseline's AR model (:mod:`monitor.reference`) as that
low-pass (unit gain at frequency 0), the prewhitened estimates are

    (W x)_i = D_i theta(t_i) + e_i,      D_i = (1 - sum_j phi_{m_i,j}) / sqrt(v_{m_i} w_i),

e_i white with unit variance (W the prewhitening predictor, m_i its order at sample
i, w_i the relative variance). Over a window around a detected change two models of
theta with the same number of free parameters compete:

    step   M_s(tau): theta(t) = a + Delta 1[t >= t_tau]
    ramp   M_r(tau): theta(t) = a + beta max(0, t - t_tau)

Both are fitted by least squares in the whitened domain (generalized least squares),
the change time tau searched over the window (at least 2 samples on each side). With
RSS_m = min_tau |W x - D X_m(tau) b_m|^2,

    Lambda = RSS_r - RSS_s = 2 log( L_s / L_r )     (profile likelihoods)

and the decision, maximum likelihood between equal-dimension models (the Bayes rule
with equal priors), is

    kind = break  if Lambda > 0,   wear  otherwise.

The two are told apart at level alpha when |Lambda| >= chi2_{1, 1-alpha}. How far
apart they are expected to be is the separability, the step's misfit to the ramp:

* a ramp of total rise Delta over a duration T_r followed by a plateau (the issue's
  definition): the best step sits at the ramp's middle and leaves a mean square
  Delta^2 / 12 inside the ramp, S = Delta^2 (T_r / T_s) / (12 sigma_lr^2);
* a sustained ramp still rising at the end of the window (wear, seed section 2.2),
  observed for a duration D with rise Delta = beta D: the best step sits at a third
  of D (it minimizes u^3/3 + (1-u)^3/12) and leaves S = Delta^2 (D / T_s) / (27 sigma_lr^2);

with sigma_lr the long-run std per sample and T_s the sample period
(:func:`separability`). A ramp with S below chi2_{1, 1-alpha} counts as either kind.
The ramp model is the sustained one: a ramp that stopped long before the window's
end is, to this test, a step followed by a plateau, and is classified break.

:func:`classify` adds the two other outcomes: insufficient_excitation when the window's
mean excitation is below the threshold, and none when neither change model beats the
constant model: RSS_0 - min(RSS_s, RSS_r) < chi2_{2} critical value at level
alpha / n_tau (Bonferroni over the n_tau candidate change times).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import NamedTuple

import numpy as np
from scipy.stats import chi2

from . import _validate as v
from ._types import FloatArray
from .reference import Reference, whiten

#: Fewest samples in a window that :func:`fit_change` accepts.
MIN_WINDOW = 6
#: Default excitation threshold (see :mod:`monitor.monitor`).
EXCITATION_THRESHOLD = 0.05
#: A wear ramp fitted as starting at ``earliest`` (the baseline's end) is let start
#: inside the baseline where that cuts the whitened RSS by chi2_1 at this level.
WEAR_INSIDE_BASELINE_LEVEL = 0.99


class FaultKind(StrEnum):
    """What a parameter's estimates show.

    Examples
    --------
    >>> FaultKind("break") is FaultKind.BREAK, str(FaultKind.WEAR)
    (True, 'wear')
    """

    NONE = "none"
    BREAK = "break"
    WEAR = "wear"
    #: a sustained change that step and ramp fit equally well so far (or whose window
    #: was too short to fit): break or wear, not yet told apart
    CHANGE = "change"
    INSUFFICIENT_EXCITATION = "insufficient_excitation"


@dataclass(frozen=True, slots=True, kw_only=True)
class ChangeFit:
    """Step and ramp fits of one window (all floats in parameter units and seconds).

    Attributes
    ----------
    kind : FaultKind
        BREAK if the step fits better (Lambda > 0), else WEAR.
    log_likelihood_ratio : float
        Lambda / 2 = log(L_step / L_ramp).
    distinguishable : bool
        |Lambda| >= s^2 chi2_{1, confidence}, s^2 = max(1, misfit): where neither model
        describes the window to its noise, Lambda grows with the misfit, not with the
        evidence for either.
    change_statistic : float
        RSS_0 - min(RSS_s, RSS_r): evidence for any change.
    onset, onset_low, onset_high : float
        Change time of the chosen model and its likelihood interval
        {tau: RSS(tau) - RSS_min <= chi2_{1, confidence}} [s]; a step between samples
        k-1 and k spans [t_{k-1}, t_k] (the whole of a gap without samples).
    value_before, value_before_std : float
        Level before the change.
    value_after, value_after_std : float
        Level after the step, or of the ramp at the window's last sample.
    slope, slope_std : float
        Ramp slope [parameter unit / s] (of the ramp model, whichever wins).
    step_onset, ramp_onset : float
        Best change time of each model [s].
    step_before, step_after : float
        Levels of the best step, before and after it (whichever model wins).
    ramp_before : float
        Level of the best ramp before its onset (whichever model wins).
    misfit : float
        Whitened RSS per degree of freedom of the better model, RSS / (n - 3): about 1
        where the baseline's noise model describes the window, larger where neither
        model does (the intervals and ``distinguishable`` are scaled by max(1, misfit)).
    n_samples : int
        Window length.
    t_end : float
        Time of the window's last sample [s].
    """

    kind: FaultKind
    log_likelihood_ratio: float
    distinguishable: bool
    change_statistic: float
    onset: float
    onset_low: float
    onset_high: float
    value_before: float
    value_before_std: float
    value_after: float
    value_after_std: float
    slope: float
    slope_std: float
    step_onset: float
    ramp_onset: float
    n_samples: int
    t_end: float
    step_before: float = math.nan
    step_after: float = math.nan
    ramp_before: float = math.nan
    misfit: float = 1.0

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict (kind as its string)."""
        d = asdict(self)
        d["kind"] = str(self.kind)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ChangeFit:
        """Inverse of :meth:`to_dict`."""
        return cls(**{**d, "kind": FaultKind(d["kind"])})


def told_apart(lam: float, misfit: float, confidence: float) -> bool:
    """Whether step and ramp are told apart: |Lambda| >= s^2 chi2_{1, confidence}, with
    Lambda = RSS_ramp - RSS_step and s^2 = max(1, misfit) (:class:`ChangeFit`): where
    neither model describes the window to its noise, Lambda grows with the misfit, not
    with the evidence for either.

    Examples
    --------
    >>> told_apart(5.0, 1.0, 0.95), told_apart(5.0, 2.0, 0.95)
    (True, False)
    """
    return abs(lam) >= float(chi2.ppf(confidence, 1)) * max(1.0, misfit)


def _regress(a00: float, b0: float, yy: float, a01: FloatArray, a11: FloatArray,
             b1: FloatArray) -> tuple[FloatArray, ...]:
    """Two-column least squares [c, x_k] for every candidate k from the normal sums.

    Returns RSS_k (inf where the columns are collinear) and the coefficients.
    """
    det = a00 * a11 - a01 * a01
    ok = det > 1e-12 * a00 * np.maximum(a11, 1e-300)
    det = np.where(ok, det, 1.0)
    beta0 = (a11 * b0 - a01 * b1) / det
    beta1 = (a00 * b1 - a01 * b0) / det
    rss = np.where(ok, yy - (beta0 * b0 + beta1 * b1), np.inf)
    return rss, beta0, beta1


#: A stretch between two samples longer than this many median spacings is a gap in
#: which a ramp may start anywhere (:func:`fit_change`).
GAP_SPACINGS = 2.0
#: At most this many ramp starts are tried inside one gap (evenly spaced: a day
#: between two runs of a history is not searched second by second).
GAP_STARTS = 64


def _ramp_starts(t: FloatArray, ks: np.ndarray) -> tuple[np.ndarray, FloatArray]:
    """Candidate ramp starts of :func:`fit_change`, in time order: (position in `ks`
    of the first sample k the ramp reaches, start time tau [s]). Each candidate sample
    k starts one at t_k; where t_k - t_(k-1) exceeds GAP_SPACINGS median spacings, starts
    every spacing inside the gap are added (k the first sample after it), at most
    GAP_STARTS evenly spaced ones."""
    dt = np.diff(t)
    spacing = float(np.median(dt)) if dt.size else 0.0
    pos = np.arange(ks.size)
    if spacing <= 0:
        return pos, t[ks]
    gaps = pos[(t[ks] - t[ks - 1]) > GAP_SPACINGS * spacing]
    if not gaps.size:
        return pos, t[ks]
    k = ks[gaps]
    length = t[k] - t[k - 1]
    counts = np.minimum(np.ceil(length / spacing).astype(int) - 1, GAP_STARTS)
    step = np.maximum(spacing, length / (counts + 1))
    p_in = np.repeat(gaps, counts)
    j = np.arange(p_in.size) - np.repeat(np.cumsum(counts) - counts, counts) + 1
    tau_in = t[ks[p_in] - 1] + j * np.repeat(step, counts)
    keep = tau_in < t[ks[p_in]]
    pos_all = np.concatenate([pos, p_in[keep]])
    tau_all = np.concatenate([t[ks], tau_in[keep]])
    order = np.argsort(tau_all, kind="stable")
    return pos_all[order], tau_all[order]


def _suffix(x: FloatArray) -> FloatArray:
    """s_k = sum_{i >= k} x_i."""
    return np.cumsum(x[::-1])[::-1]


def _whitened(
    reference: Reference, x: FloatArray, weights: FloatArray | None, starts: FloatArray | None
) -> tuple[FloatArray, FloatArray]:
    """Whitened data W x and the whitened level column D = W(1), both (n,).

    D_i is the change of (W x)_i per unit change of the level of theta over the whole
    window: with relative variances w, D_i = (1/sqrt(w_i) - sum_j phi_{m_i,j} /
    sqrt(w_{i-j})) / sqrt(v_{m_i}), m_i the predictor order at i. (Not (1 - sum phi) /
    sqrt(v w_i), equal to it where the weights are: a sample far more precise than its
    predecessors carries a level change several times more strongly. With that form, a
    last, precise estimate of a 90-s wear left a residual that only a ramp of the
    last two samples explained, and the wear from 27 s was dated at 70.5 s.)
    """
    w = None if weights is None else v.as_array(weights, "weights", ndim=1)
    yw = whiten(reference, x, weights=w, starts=starts)
    cw = whiten(reference, np.ones_like(x), weights=w, starts=starts, center=False)
    return yw, cw


def fit_change(
    t: FloatArray,
    x: FloatArray,
    reference: Reference,
    *,
    weights: FloatArray | None = None,
    starts: FloatArray | None = None,
    confidence: float = 0.95,
    earliest: float | None = None,
    model: FaultKind | None = None,
) -> ChangeFit:
    """GLS fits of the step and ramp models with the change time searched.

    Parameters
    ----------
    t : ndarray, shape (n_samples,)
        Times [s], non-decreasing, n_samples >= 6.
    x : ndarray, shape (n_samples,)
        Estimates [parameter unit], finite.
    reference : Reference
        Baseline noise model (prewhitening and low-pass gain D; its mean only centers
        the data).
    weights : ndarray, shape (n_samples,), optional
        Relative variance of each sample.
    starts : ndarray of bool, shape (n_samples,), optional
        Predictor restarts (gaps), as in :func:`monitor.reference.whiten`.
    confidence : float
        Level of the intervals and of ``distinguishable``.
    earliest : float, optional
        No change before this time [s] (the end of a healthy baseline: a change found
        by its detector after the baseline did not start inside it). The change time is
        searched from the first sample at or after it (from the window's start when
        none is). One exception: a wear whose ramp then starts at that first sample
        may have begun inside the baseline (a slow rise does not trip the baseline's
        step test); its start is searched over the whole window where that fits
        better by chi2_1 at :data:`WEAR_INSIDE_BASELINE_LEVEL`.
    model : FaultKind, optional
        BREAK or WEAR: report that model's onset and values whichever fits the window
        better (evidence from outside the window decided; the likelihood ratio stays
        the window's own).

    Examples
    --------
    >>> import numpy as np
    >>> ref = Reference(mean=1.0, coefficients=((),), innovation_var=(0.01,),
    ...                 n_samples=1000, phi_sum_se=0.0)
    >>> t = np.arange(100) * 0.1
    >>> noise = np.random.default_rng(0).normal(0.0, 0.1, 100)
    >>> fit = fit_change(t, 1.0 + 0.5 * (t >= 6.0) + noise, ref)
    >>> str(fit.kind), round(fit.onset, 2), round(fit.value_after - fit.value_before, 1)
    ('break', 5.95, 0.5)
    >>> fit = fit_change(t, 1.0 + 0.2 * np.maximum(t - 4.0, 0.0) + noise, ref)
    >>> str(fit.kind), round(fit.slope, 1)
    ('wear', 0.2)
    """
    t = v.as_array(t, "t", ndim=1)
    x = v.as_array(x, "x", ndim=1)
    n = t.size
    if x.shape != t.shape or n < MIN_WINDOW:
        msg = f"x must have the shape of t with >= {MIN_WINDOW} samples, got {x.shape}, {t.shape}"
        raise ValueError(msg)
    confidence = v.open_unit(confidence, "confidence")
    ks = np.arange(2, n - 1)
    yw, cw = _whitened(reference, x, weights, starts)
    # Normal sums of every candidate from suffix sums (O(n), not O(n^2)): with
    # step column D_i 1[i >= k] and ramp column D_i (t_i - t_k)^+, and times taken
    # from the window's end so that the ramp sums stay well conditioned,
    #   step: a01 = a11 = S0_k, b1 = Y0_k
    #   ramp: a01 = S1_k - t_k S0_k, a11 = S2_k - 2 t_k S1_k + t_k^2 S0_k, b1 = Y1_k - t_k Y0_k
    # with S_j = sum_{i >= k} t_i^j D_i^2 and Y_j = sum_{i >= k} t_i^j D_i (W x)_i.
    tt = t - t[-1]
    d2 = cw * cw
    dy = cw * yw
    s0, s1, s2 = _suffix(d2)[ks], _suffix(tt * d2)[ks], _suffix(tt * tt * d2)[ks]
    y0, y1 = _suffix(dy)[ks], _suffix(tt * dy)[ks]
    a00 = float(np.sum(d2))
    b0 = float(np.sum(dy))
    yy = float(yw @ yw)
    a01_s, a11_s = s0, s0
    rss_s, b0_s, b1_s = _regress(a00, b0, yy, a01_s, a11_s, y0)
    # ramp starts: at each candidate sample, and across a gap between samples (a stretch
    # without compared samples, longer than GAP_SPACINGS spacings) every spacing inside
    # it too: a wear may have begun anywhere there, and a start inside fits the samples
    # after the gap with a level and a slope of its own (same suffix sums, t_k -> tau)
    r_idx, r_tau = _ramp_starts(t, ks)
    tk = r_tau - t[-1]
    s0r, s1r, s2r, y0r, y1r = (a[r_idx] for a in (s0, s1, s2, y0, y1))
    a01_r = s1r - tk * s0r
    a11_r = np.maximum(s2r - 2.0 * tk * s1r + tk * tk * s0r, 0.0)
    rss_r, b0_r, b1_r = _regress(a00, b0, yy, a01_r, a11_r, y1r - tk * y0r)
    rss0 = yy - b0 * b0 / a00
    rss_r_all = rss_r
    early = None
    if earliest is not None and np.any(t[ks] >= earliest):
        # only change times after `earliest` (the step sits between samples k-1 and k)
        early = r_tau < earliest
        rss_s = np.where(t[ks] < earliest, np.inf, rss_s)
        rss_r = np.where(early, np.inf, rss_r)
    js = int(np.argmin(rss_s))
    jr = int(np.argmin(rss_r))
    lam = float(rss_r[jr] - rss_s[js])
    kind = FaultKind.BREAK if lam > 0.0 else FaultKind.WEAR
    if model is not None:
        kind = FaultKind(model)
    crit1 = float(chi2.ppf(confidence, 1))
    if (early is not None and early.any() and kind is FaultKind.WEAR
            and jr == int(np.argmax(~early))):
        # a wear whose ramp starts at the earliest time allowed may have begun inside
        # the baseline (a slow rise, unlike a step, does not trip the baseline's own
        # step test): the ramp's start is then searched there too, where that fits
        # better at WEAR_INSIDE_BASELINE_LEVEL
        ju = int(np.argmin(rss_r_all))
        if early[ju] and rss_r_all[ju] < rss_r[jr] - float(
                chi2.ppf(WEAR_INSIDE_BASELINE_LEVEL, 1)):
            jr, rss_r = ju, rss_r_all

    def cov(j: int, a01: FloatArray, a11: FloatArray, rss: float) -> tuple[float, float, float]:
        # sigma^2 (X'X)^-1 with sigma^2 = max(1, RSS / (n - 3)): the baseline noise, or
        # larger when the window misfits both models.
        s2 = max(1.0, rss / max(n - 3, 1))
        det = a00 * a11[j] - a01[j] ** 2
        return s2 * a11[j] / det, -s2 * a01[j] / det, s2 * a00 / det

    mean = reference.mean
    misfit = float(min(rss_s[js], rss_r[jr])) / max(n - 3, 1)
    c00, c01, c11 = cov(jr, a01_r, a11_r, float(rss_r[jr]))
    slope = float(b1_r[jr])
    slope_std = math.sqrt(max(c11, 0.0))
    step_onset = float(0.5 * (t[ks[js] - 1] + t[ks[js]]))
    ramp_onset = float(r_tau[jr])
    if kind is FaultKind.BREAK:
        s00, s01, s11 = cov(js, a01_s, a11_s, float(rss_s[js]))
        before = mean + float(b0_s[js])
        after = before + float(b1_s[js])
        before_var, after_var = s00, s00 + 2.0 * s01 + s11
        within = rss_s <= rss_s[js] + crit1
        # a step between samples k-1 and k happened anywhere between their times: across
        # a stretch without samples (a gap in the excitation) the interval spans it
        times_low, times_high = t[ks - 1], t[ks]
        onset = step_onset
    else:
        span = float(t[-1] - ramp_onset)
        before = mean + float(b0_r[jr])
        after = before + slope * span
        before_var, after_var = c00, c00 + 2.0 * span * c01 + span * span * c11
        within = rss_r <= rss_r[jr] + crit1
        # the best start lies between the neighbouring candidates of those that fit
        # (those searched: not before `earliest`)
        searched = np.isfinite(rss_r)
        prev = np.concatenate([[False], searched[:-1]])
        times_low = np.where(prev, np.concatenate([r_tau[:1], r_tau[:-1]]), r_tau)
        times_high = np.concatenate([r_tau[1:], r_tau[-1:]])
        onset = ramp_onset
    return ChangeFit(
        kind=kind,
        log_likelihood_ratio=0.5 * lam,
        distinguishable=told_apart(lam, misfit, confidence),
        change_statistic=rss0 - float(min(rss_s[js], rss_r[jr])),
        onset=onset,
        onset_low=float(times_low[within].min()),
        onset_high=float(times_high[within].max()),
        value_before=before,
        value_before_std=math.sqrt(max(before_var, 0.0)),
        value_after=after,
        value_after_std=math.sqrt(max(after_var, 0.0)),
        slope=slope,
        slope_std=slope_std,
        step_onset=step_onset,
        ramp_onset=ramp_onset,
        n_samples=n,
        t_end=float(t[-1]),
        step_before=mean + float(b0_s[js]),
        step_after=mean + float(b0_s[js] + b1_s[js]),
        ramp_before=mean + float(b0_r[jr]),
        misfit=misfit,
    )


class GapDating(NamedTuple):
    """A step dated inside a stretch of set-aside samples (:func:`date_step_in_gap`)."""

    onset: float        # [s]
    onset_low: float    # [s]
    onset_high: float   # [s]
    rss: float          # penalized weighted RSS of the set-aside samples at the best date
    #: the span reaches both ends of the stretch: the samples there do not date it
    whole: bool = False


def _span_of(rss: FloatArray, n_fit: int, confidence: float) -> tuple[int, np.ndarray]:
    """The best of a stretch's candidate dates (their RSS, shape (k,)) and the mask of
    those within s^2 chi2_{1, confidence} of it, s^2 = max(1, RSS_best / (n_fit - 2))
    (:func:`date_step_in_gap`)."""
    best = int(np.argmin(rss))
    scale = max(1.0, float(rss[best]) / max(n_fit - 2, 1))
    return best, rss <= rss[best] + scale * float(chi2.ppf(confidence, 1))


def _aside_in(t_before: float, t_after: float, aside_t: FloatArray, aside_x: FloatArray,
              aside_var: FloatArray, unbiased: FloatArray | None
              ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The samples strictly inside the stretch: times, values, the weights of those
    sharing the common bias and of the unbiased ones (each zero for the other kind)."""
    keep = (aside_t > t_before) & (aside_t < t_after) & np.isfinite(aside_x) & (
        aside_var > 0)
    w = 1.0 / aside_var[keep]
    fixed = (np.zeros(w.size, dtype=bool) if unbiased is None
             else np.asarray(unbiased, dtype=bool)[keep])
    return aside_t[keep], aside_x[keep], np.where(fixed, 0.0, w), np.where(fixed, w, 0.0)


def _bias_prior(delta: float) -> float:
    """Precision of the prior on the set-aside samples' common bias: std |Delta| / 2."""
    return 4.0 / (delta * delta)


def date_step_in_gap(
    t_before: float,
    t_after: float,
    aside_t: FloatArray,
    aside_x: FloatArray,
    aside_var: FloatArray,
    value_before: float,
    value_after: float,
    *,
    confidence: float = 0.99,
    unbiased: FloatArray | None = None,
) -> GapDating | None:
    """Date a step that the compared samples place in a stretch without them.

    A step fitted between compared samples at t_before and t_after happened anywhere
    in between. Estimates set aside there (their motion one the baseline never held,
    so not compared, shape (m,) each, oldest first, variances `aside_var`) still show
    on which side of the step they lie. Their motion biases them, by an amount the
    baseline cannot tell; over the stretch that bias is taken as one unknown offset c:

        x_i = c + a + Delta 1[i >= j] + e_i,    e_i ~ N(0, v_i),   c ~ N(0, (Delta / 2)^2),

    with the step's size Delta = value_after - value_before known from the compared
    samples, and j (the first set-aside sample after the step, 0..m) and c fitted by
    penalized weighted least squares. The prior on c says that the motion's bias is
    more likely smaller than half the step (a bias of half the step would leave no
    side to tell); without it, samples that all sit on one side fit both ends of the
    stretch equally well. Returns the middle of the best boundary, the span of the
    boundaries whose RSS is within s^2 chi2_{1, confidence} of the best, and that RSS;
    None without set-aside samples in the gap (or without a step). s^2 = max(1, RSS /
    (n - 2)) over the n samples fitted (as in :func:`fit_line`): set-aside estimates
    scatter beyond their own variances where their motion's model error varies from
    window to window (a 60-s mix's periodic estimates in its multi-sine stretch: RSS
    167 over 29 samples), and a span from the variances alone would then claim a
    date the samples do not hold ([33.7, 34.7] s for a break at 40.6 s; with s^2 the
    whole stretch, [22.7, 40.7] s). ``whole`` says that the span reaches both ends of
    the stretch: the set-aside samples do not date the step at all.

    `unbiased` (bool, shape (m,)) marks samples inside the stretch that are compared
    (the hand-over windows next to it, :func:`monitor._book._dating_span`): they share
    no bias, x_i = a + Delta 1[i >= j] + e_i, and also bound where the step can be.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(11.0, 30.0)                      # 19 set-aside samples
    >>> x = 0.3 + np.where(t >= 24.0, 2.0, 1.0) + 0.05 * np.cos(t)   # biased by 0.3
    >>> d = date_step_in_gap(10.0, 30.0, t, x, np.full(t.size, 0.01), 1.0, 2.0)
    >>> d.onset, d.onset_low, d.onset_high
    (23.5, 23.0, 24.0)
    >>> date_step_in_gap(10.0, 30.0, t[:4], x[:4], np.full(4, 0.01), 1.0, 2.0).onset
    22.0
    """
    ts, xs, w, wf = _aside_in(t_before, t_after, aside_t, aside_x, aside_var, unbiased)
    delta = value_after - value_before
    if not np.any(w > 0) or delta == 0.0:
        return None
    u = xs - value_before
    # suffix sums over the samples after boundary j = 0..m
    sw = np.append(np.cumsum(w[::-1])[::-1], 0.0)
    swu = np.append(np.cumsum((w * u)[::-1])[::-1], 0.0)
    wr = swu[0] - delta * sw                       # sum w r_j
    wr2 = float(np.sum(w * u * u)) - 2.0 * delta * swu + delta * delta * sw
    rss = wr2 - wr * wr / (sw[0] + _bias_prior(delta))
    # the unbiased samples: at the old level before the boundary, the new one after
    rss += np.concatenate(([0.0], np.cumsum(wf * u * u)))
    rss += np.append(np.cumsum((wf * (u - delta) ** 2)[::-1])[::-1], 0.0)
    left = np.concatenate(([t_before], ts))
    right = np.append(ts, t_after)
    best, within = _span_of(rss, int(np.count_nonzero(w > 0) + np.count_nonzero(wf > 0)),
                            confidence)
    return GapDating(float(0.5 * (left[best] + right[best])), float(left[within].min()),
                     float(right[within].max()), float(rss[best]),
                     bool(within[0] and within[-1]))


def date_ramp_in_gap(
    t_before: float,
    t_after: float,
    aside_t: FloatArray,
    aside_x: FloatArray,
    aside_var: FloatArray,
    fit: ChangeFit,
    *,
    confidence: float = 0.99,
) -> GapDating | None:
    """The ramp's counterpart of :func:`date_step_in_gap`, for the same stretch.

    The ramp of `fit` (level ramp_before, rising by slope from ramp_onset) sets the
    levels at the stretch's ends: a = ramp_before before it and L, the ramp's level at
    t_after, after it. Inside, the rise may have begun at any set-aside sample's time
    tau (or at t_before), with the same freedom as the step's boundary:

        x_i = c + a + (L - a) (t_i - tau)^+ / (t_after - tau) + e_i,

    with the common bias c and its prior of :func:`date_step_in_gap` (scaled by the
    step's size, so that both models are penalized alike). Returns the best tau, the
    span of the taus whose RSS is within s^2 chi2_{1, confidence} of the best (s^2 as
    in :func:`date_step_in_gap`), and that RSS; None where :func:`date_step_in_gap`
    dates nothing.
    """
    ts, xs, w, _ = _aside_in(t_before, t_after, aside_t, aside_x, aside_var, None)
    delta = fit.step_after - fit.step_before
    if ts.size == 0 or not delta:
        return None
    a = fit.ramp_before
    rise = fit.slope * max(t_after - fit.ramp_onset, 0.0)
    tau = np.concatenate(([t_before], ts))                      # (m + 1,)
    frac = np.maximum(ts[None, :] - tau[:, None], 0.0) / (t_after - tau)[:, None]
    r = xs[None, :] - a - rise * frac                          # (m + 1, m)
    wr = r @ w
    rss = (r * r) @ w - wr * wr / (float(np.sum(w)) + _bias_prior(delta))
    best, within = _span_of(rss, int(np.count_nonzero(w > 0)), confidence)
    return GapDating(float(tau[best]), float(tau[within].min()), float(tau[within].max()),
                     float(rss[best]), bool(within[0] and within[-1]))


def fit_line(
    t: FloatArray,
    x: FloatArray,
    reference: Reference,
    *,
    weights: FloatArray | None = None,
    starts: FloatArray | None = None,
) -> tuple[float, float, float, float]:
    """GLS straight line theta(t) = a + beta (t - t_end) through a window.

    The same whitened model as :func:`fit_change`, for a ramp whose onset is older
    than the window. Returns (level at the last sample, its std, slope [unit/s], its
    std), the stds with sigma^2 = max(1, RSS / (n - 2)).

    Examples
    --------
    >>> import numpy as np
    >>> ref = Reference(mean=1.0, coefficients=((),), innovation_var=(0.01,),
    ...                 n_samples=1000, phi_sum_se=0.0)
    >>> t = np.arange(50) * 0.1
    >>> level, _, slope, _ = fit_line(t, 2.0 + 0.3 * t, ref)
    >>> round(level, 6), round(slope, 6)
    (3.47, 0.3)
    """
    t = v.as_array(t, "t", ndim=1)
    x = v.as_array(x, "x", ndim=1)
    n = t.size
    if x.shape != t.shape or n < 3:
        msg = f"x must have the shape of t with >= 3 samples, got {x.shape}, {t.shape}"
        raise ValueError(msg)
    yw, cw = _whitened(reference, x, weights, starts)
    tt = t - t[-1]
    xw = np.stack([cw, cw * tt], axis=1)
    coef, *_ = np.linalg.lstsq(xw, yw, rcond=None)
    rss = float(np.sum((yw - xw @ coef) ** 2))
    cov = max(1.0, rss / max(n - 2, 1)) * np.linalg.solve(xw.T @ xw, np.eye(2))
    return (reference.mean + float(coef[0]), math.sqrt(max(cov[0, 0], 0.0)), float(coef[1]),
            math.sqrt(max(cov[1, 1], 0.0)))


def classify(
    t: FloatArray,
    x: FloatArray,
    reference: Reference,
    *,
    weights: FloatArray | None = None,
    excitation: FloatArray | None = None,
    excitation_threshold: float = EXCITATION_THRESHOLD,
    level: float = 0.05,
) -> FaultKind:
    """Classify a window of estimates as none, break, wear or insufficient_excitation.

    Parameters
    ----------
    t, x : ndarray, shape (n_samples,)
        Times [s] and estimates [parameter unit] of the window.
    reference : Reference
        Healthy-baseline noise model.
    weights : ndarray, shape (n_samples,), optional
        Relative variances.
    excitation : ndarray, shape (n_samples,), optional
        Excitation in [0, 1]; a window mean below `excitation_threshold` gives
        insufficient_excitation.
    level : float
        Significance level of the change test (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> ref = Reference(mean=1.0, coefficients=((),), innovation_var=(0.01,),
    ...                 n_samples=1000, phi_sum_se=0.0)
    >>> t = np.arange(100) * 0.1
    >>> noise = np.random.default_rng(0).normal(0.0, 0.1, 100)
    >>> str(classify(t, 1.0 + noise, ref)), str(classify(t, 1.5 + noise - 0.5 * (t < 5), ref))
    ('none', 'break')
    >>> str(classify(t, 1.0 + noise, ref, excitation=np.full(100, 0.01)))
    'insufficient_excitation'
    """
    level = v.open_unit(level, "level")
    if excitation is not None:
        exc = v.as_array(excitation, "excitation", ndim=1)
        if float(np.mean(exc)) < excitation_threshold:
            return FaultKind.INSUFFICIENT_EXCITATION
    fit = fit_change(t, x, reference, weights=weights, confidence=1.0 - level)
    n_tau = max(np.asarray(t).size - 3, 1)
    if fit.change_statistic < float(chi2.isf(level / n_tau, 2)):
        return FaultKind.NONE
    return fit.kind


def separability(delta: float, duration: float, *, long_run_std: float,
                 sample_period: float, sustained: bool = False) -> float:
    """Expected step-vs-ramp statistic of a ramp (module docstring).

    S = Delta^2 (T_r / T_s) / (12 sigma^2) for a finished ramp of duration T_r, or
    Delta^2 (D / T_s) / (27 sigma^2) for a sustained ramp observed for D.

    Parameters
    ----------
    delta : float
        Rise of the ramp [parameter unit] (over T_r, or up to the assessment).
    duration : float
        T_r, or D for a sustained ramp (its age at the assessment) [s].
    long_run_std : float
        sigma_lr of the estimates per sample [parameter unit].
    sample_period : float
        T_s [s].
    sustained : bool
        The ramp is still running at the end of the window.

    Examples
    --------
    >>> round(separability(1.0, 1.2, long_run_std=0.1, sample_period=0.1), 9)
    100.0
    >>> round(separability(1.0, 2.7, long_run_std=0.1, sample_period=0.1, sustained=True), 9)
    100.0
    """
    v.as_float(delta, "delta")
    v.non_negative(duration, "duration", "[s]")
    sigma = v.positive(long_run_std, "long_run_std", "[parameter unit]")
    period = v.positive(sample_period, "sample_period", "[s]")
    return float(delta * delta * (duration / period) / ((27.0 if sustained else 12.0)
                                                        * sigma * sigma))


def ramp_separable(delta: float, duration: float, *, long_run_std: float,
                   sample_period: float, level: float = 0.05, sustained: bool = False) -> bool:
    """Whether a ramp can be told from a step: separability >= chi2_{1, 1 - level}.

    Examples
    --------
    >>> ramp_separable(1.0, 1.2, long_run_std=0.1, sample_period=0.1)
    True
    >>> ramp_separable(0.1, 0.3, long_run_std=0.1, sample_period=0.1)
    False
    """
    level = v.open_unit(level, "level")
    s = separability(delta, duration, long_run_std=long_run_std, sample_period=sample_period,
                     sustained=sustained)
    return s >= float(chi2.ppf(1.0 - level, 1))
