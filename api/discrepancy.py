"""Explain the mismatch between a model and recordings (``torquewatch explain``).

:func:`explain` identifies the configured model (the machine config's, with the
defaults of ``analyze``), locates where its residual force is concentrated, names the
missing physics from the catalog of :mod:`estimator.candidates`, models it, and shows
the fit improve on held-out data.

The decision rule (block-wise cross-validation)
-----------------------------------------------
The fitted samples of the recordings are split into K contiguous time blocks (K = 8,
fewer for a short record; each at least ``MIN_BLOCK`` seconds and
``MIN_BLOCK_SAMPLES`` samples), with guards of the parallel FIR's half length between
neighbouring blocks. Samples near rests are left out: at rest friction is set-valued,
so no function of the state predicts the force there. For the current model and for
the current model plus a candidate on one axis, every block is predicted with
coefficients fitted on the other blocks; a candidate's nonlinear constants are chosen
inside each fold (on the training blocks only), so the search itself is
cross-validated (a long grid is first screened to ``SCREEN_KEEP`` settings by the
in-sample reduction of the current residual). With S_k the held-out sum of squared
residuals of block k on that axis (current model), S'_k with the candidate and F the
axis's force sum of squares,

    gain = 1 - sum_k S'_k / sum_k S_k,    share = (sum_k S_k - sum_k S'_k) / F,

a candidate is kept when gain > ``GAIN_MIN``, the gain without its best block stays
above GAIN_MIN / 2 (not one lucky block), share > ``SHARE_MIN[name]``, its fitted
coefficients have their physical sign and bounds, and (with ``heldout`` recordings)
it lowers their error too. Residuals are correlated in time and differ between
controllers, so a test on samples (an F-test or BIC with n = samples) gives false
findings; blocks of seconds are close to independent, and the thresholds are
*measured* on clean simulated recordings from every controller (PD, PID with
feed-forward, the adaptive controller; varying-speed circle, point-to-point, multisine
and mixed tasks): SHARE_MIN is twice the largest share a candidate of that name
removed there (``bench/bench_explain.py --calibrate``). The block z-score
mean(d) / (std(d) / sqrt(K)), d_k = (S_k - S'_k) / (sum_k S_k / K), is reported as
evidence (it is low for an effect that lives in a few blocks, e.g. at low speed).

Greedy forward selection: the best passing candidate (largest gain) is added, the
model re-identified, and the search repeated, so that two effects at once (on one
axis or on two) are both found. Mimicking candidates: when a second candidate of
another name on the same axis also passes and the paired block test of the two
(mean over blocks of S'_B - S'_A in units of its standard error) is below
``Z_SEPARATE``, the evidence cannot tell them apart: the finding is reported as
``ambiguous`` with both names and both fits.

The transmission candidates (``compliance``, ``backlash``: ``TRANSMISSION``) are one
family: a play is taken up right after a reversal, mostly in the samples left out near
rests, and the load caught up through the spring afterwards is a transient that the
two-mass candidate also fits. A finding of one member is therefore ambiguous with the
other unless the other explains the axis on its own (gain > GAIN_MIN) and the paired
block test puts it ``Z_SEPARATE`` below; once a member is found the family is not
searched again on that axis, and a later finding on that axis must also pass the rule
against the model *without* the transmission term (its own evidence, not the mimic of
what an imperfect two-mass fit leaves near reversals).

When no named candidate passes and a generic basis (mean residual per signed-velocity
bin, per position bin by direction) still does, the finding is ``unknown``: where and
how big, not a guessed name.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType, SimpleNamespace

import numpy as np
from scipy.optimize import minimize_scalar

from estimator.candidates import (
    CANDIDATES,
    MIMICS,
    UNKNOWN,
    Blocks,
    Candidate,
    Context,
    PreparedRecord,
    axis_summary,
    block_sums,
    make_blocks,
    prepare,
    solve_folds,
)
from estimator.identify import RegressorSpec
from plant.recording import Samples
from plant.sources import find_recordings, read_source

from ._types import FloatArray
from .machine_config import MachineConfig, load_machine_config, model_plan

#: Held-out gain a candidate must exceed (fraction of the axis's held-out SSE).
GAIN_MIN = 0.05
#: Held-out SSE a candidate must remove, as a fraction of the axis's force sum of squares:
#: twice the largest share any candidate of that name removed on clean recordings (with
#: a passing gain), at least SHARE_FLOOR. Measured by ``python bench/bench_explain.py
#: --calibrate --seeds 100,101``: 24 clean recordings, 3 controllers x 4 tasks; the
#: worst cases were all PD without feed-forward on the multi-sine (many reversals, where
#: the true set-valued Coulomb friction and the model's smooth sign differ).
SHARE_FLOOR = 3e-5
SHARE_MIN: Mapping[str, float] = MappingProxyType({
    "backlash": 2.6e-4, "compliance": 1.8e-4, "delay": 7.2e-5, "stribeck": 8.7e-5,
    "unknown": 1.1e-4,
})
#: The transmission family: a finding of one member is ambiguous with the others unless
#: the evidence excludes them (see _family_rivals); later members on the axis are not
#: searched, and later findings on the axis need their own evidence (_own_evidence).
TRANSMISSION = frozenset({"compliance", "backlash"})
#: Paired block test below which two candidates are reported as ambiguous.
Z_SEPARATE = 2.0
#: Shortest held-out block [s] and largest number of blocks.
MIN_BLOCK = 0.5
MIN_BLOCK_SAMPLES = 80
MAX_BLOCKS = 8
MIN_BLOCKS = 4
#: Least fraction of moving samples for an axis to be explained.
MIN_MOVING = 0.25
#: Settings of a long grid kept by the screen for the cross-validated search.
SCREEN_KEEP = 40
#: Candidates whose columns depend on the current model's coefficients.
_MODEL_DEPENDENT = frozenset({"delay", "drift"})
#: Most findings reported (greedy steps).
MAX_FINDINGS = 4
#: A model parameter whose column keeps less than this fraction of its norm once the
#: other columns are projected out cannot be identified.
MIN_UNIQUE = 1e-3


# -- data --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, kw_only=True)
class _Group:
    """Columns of one part of the model on every record (full rate and filtered)."""

    name: str
    labels: tuple[str, ...]
    full: list[FloatArray]  # per record (n, n_dof, k)
    out: FloatArray  # all records (N, n_dof, k)


@dataclass(frozen=True, eq=False, kw_only=True)
class CandidateFit:
    """A candidate searched on one axis: its cross-validated gain and final fit."""

    name: str
    axis: int
    gain: float
    gain_robust: float
    share: float
    z: float
    cv_sse: FloatArray  # (K,) held-out SSE per block with the candidate
    setting: dict[str, float]
    coefficients: FloatArray
    physical: bool
    seconds: float
    sse_in_before: float
    sse_in_after: float
    sse_cv_before: float


@dataclass(frozen=True, eq=False, kw_only=True)
class ExplainResult:
    """What :func:`explain` found: the JSON document and the arrays behind the plots."""

    document: dict[str, object]
    report: str
    traces: dict[str, object] = field(default_factory=dict)
    plots: tuple[Path, ...] = ()


class _Model:
    """The current model on the fitting (and held-out) records: column groups and fits."""

    def __init__(self, spec: RegressorSpec, fit: list[PreparedRecord],
                 held: list[PreparedRecord], blocks: Blocks) -> None:
        self.spec = spec
        self.fit = fit
        self.held = held
        self.blocks = blocks
        self.f_out = np.concatenate([r.f_out for r in fit])
        self.groups: list[_Group] = []
        self.held_groups: list[list[FloatArray]] = []  # per group: held-out filtered
        self.findings: list[dict[str, object]] = []
        self.cache: dict[tuple, dict[int, FloatArray]] = {}
        full = [spec.columns(r.q, r.dq, r.ddq) for r in fit]
        self._add("nominal", spec.param_labels, full, [
            r.filtered(spec.columns(r.q, r.dq, r.ddq)) for r in held])
        t_all = np.concatenate([r.t_out for r in fit])
        self.t_mid = float(0.5 * (t_all.min() + t_all.max()))

    def _add(self, name: str, labels: tuple[str, ...], full: list[FloatArray],
             held_out: list[FloatArray]) -> None:
        out = np.concatenate([r.filtered(x) for r, x in zip(self.fit, full, strict=True)])
        self.groups.append(_Group(name=name, labels=labels, full=full, out=out))
        self.held_groups.append(held_out)
        self._refresh()

    def _refresh(self) -> None:
        x = self.x
        f = self.f_out[..., None]
        self.g = block_sums(x, x, self.blocks)
        self.h = block_sums(x, f, self.blocks)[..., 0]
        self.s = block_sums(f, f, self.blocks)[..., 0, 0]
        lab = self.blocks.label
        self.indicator = (lab[None, :] == np.arange(self.blocks.n_blocks)[:, None]).astype(float)
        self._weighted: dict[int, FloatArray] = {}
        self._full: dict[int, FloatArray] = {}
        fold = solve_folds(self.g[None], self.h[None], self.s)
        self.theta = fold.theta[0]
        self.cv = fold.sse_out[0]  # (K, n_dof)
        self.sse_in = fold.sse_in[0]

    def weighted_x(self, axis: int) -> FloatArray:
        """(K, P, N): the model's columns on `axis`, times each block's weights."""
        if axis not in self._weighted:
            b = self.indicator * self.blocks.weight[:, axis][None, :]
            self._weighted[axis] = np.ascontiguousarray(
                (b[:, :, None] * self.x[None, :, axis, :]).transpose(0, 2, 1))
        return self._weighted[axis]

    @property
    def x(self) -> FloatArray:
        return np.concatenate([g.out for g in self.groups], axis=-1)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(label for g in self.groups for label in g.labels)

    def full(self, r: int) -> FloatArray:
        if r not in self._full:
            self._full[r] = np.concatenate([g.full[r] for g in self.groups], axis=-1)
        return self._full[r]

    def held_x(self, r: int) -> FloatArray:
        return np.concatenate([g[r] for g in self.held_groups], axis=-1)

    def held_full(self, r: int) -> FloatArray:
        """Current model's columns at full rate on held-out record r (for delay/drift)."""
        rec = self.held[r]
        parts = [self.spec.columns(rec.q, rec.dq, rec.ddq)]
        for f in self.findings:
            parts.append(f["held_full"][r])
        return np.concatenate(parts, axis=-1)


def _embed(phi: FloatArray, axis: int, n_dof: int) -> FloatArray:
    out = np.zeros((phi.shape[0], n_dof, phi.shape[1]))
    out[:, axis, :] = phi
    return out


# -- candidate search --------------------------------------------------------------------
def _contexts(model: _Model, axis: int, *, held: bool = False) -> list[Context]:
    recs = model.held if held else model.fit
    out = []
    for r, rec in enumerate(recs):
        full = model.held_full(r) if held else model.full(r)
        out.append(Context(rec=rec, axis=axis, spec=model.spec, model_full=full,
                           model_labels=model.labels, theta=model.theta,
                           v_eps=model.spec.structure.v_eps, t_mid=model.t_mid))
    return out


def _candidate_columns(cand: Candidate, ctxs: list[Context], setting: Mapping[str, float],
                       n_dof: int) -> tuple[list[FloatArray], FloatArray]:
    full = [_embed(cand.columns(c, setting), c.axis, n_dof) for c in ctxs]
    out = np.concatenate([c.rec.filtered(x) for c, x in zip(ctxs, full, strict=True)])
    return full, out


def _axis_columns(cand: Candidate, ctxs: list[Context],
                  settings: Sequence[Mapping[str, float]]) -> FloatArray:
    """Filtered columns of every setting on the context's axis, (S, N, k)."""
    return np.stack([
        np.concatenate([c.rec.filtered(cand.columns(c, s)) for c in ctxs]) for s in settings
    ])


def _batched_sums(model: _Model, cols: FloatArray, axis: int) -> tuple[FloatArray, FloatArray]:
    """Block sums of [model | candidate] for S settings of columns (S, N, k) on `axis`:
    g (S, K, n_dof, P+k, P+k), h (S, K, n_dof, P+k)."""
    b = model.indicator * model.blocks.weight[:, axis][None, :]  # (K, N)
    n_s, _, k = cols.shape
    kk, n_dof, p = model.g.shape[0], model.g.shape[1], model.g.shape[2]
    xbt = model.weighted_x(axis)  # (K, P, N): block-weighted model columns, transposed
    gxc = np.matmul(xbt[None], cols[:, None])  # (S, K, P, k)
    cb = b[None, :, :, None] * cols[:, None]  # (S, K, N, k)
    gcc = np.matmul(np.swapaxes(cb, -1, -2), cols[:, None])  # (S, K, k, k)
    hc = np.matmul(b[None] * model.f_out[:, axis][None, None, :], cols)  # (S, K, k)
    g = np.zeros((n_s, kk, n_dof, p + k, p + k))
    g[:, :, :, :p, :p] = model.g[None]
    g[:, :, axis, :p, p:] = gxc
    g[:, :, axis, p:, :p] = np.swapaxes(gxc, -1, -2)
    g[:, :, axis, p:, p:] = gcc
    h = np.zeros((n_s, kk, n_dof, p + k))
    h[:, :, :, :p] = model.h[None]
    h[:, :, axis, p:] = hc
    return g, h


def _augmented_sums(model: _Model, cols: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Block sums of [model | candidate]: g (K, n_dof, P+k, P+k), h (K, n_dof, P+k)."""
    x = model.x
    b = model.blocks
    f = model.f_out[..., None]
    gxc = block_sums(x, cols, b)
    gcc = block_sums(cols, cols, b)
    hc = block_sums(cols, f, b)[..., 0]
    top = np.concatenate((model.g, gxc), axis=-1)
    bottom = np.concatenate((np.swapaxes(gxc, -1, -2), gcc), axis=-1)
    return np.concatenate((top, bottom), axis=-2), np.concatenate((model.h, hc), axis=-1)


def _search(model: _Model, cand: Candidate, axis: int,
            settings: list[dict[str, float]]) -> CandidateFit | None:
    """Cross-validated search of `cand` on `axis` over `settings` (see module doc)."""
    import time

    started = time.perf_counter()
    if not settings:
        return None
    ctxs = _contexts(model, axis)
    full_settings = settings
    index = list(range(len(settings)))
    if len(settings) > SCREEN_KEEP:
        # screen a long grid by the in-sample reduction of the current residual that each
        # setting's columns give alone, evaluated on the fitted samples' states (no FIR:
        # the grids keep the columns inside the fitted band); the kept settings are then
        # searched inside the folds (the calibration ran the same procedure)
        coarse = [_decimated_context(c) for c in ctxs]
        rough = np.stack([np.concatenate([cand.columns(c, st) for c in coarse])
                          for st in settings])
        index = _screen(model, rough, axis).tolist()
        settings = [settings[i] for i in index]
    # filtered columns of settings that do not depend on the current model are kept
    # for the later greedy steps
    store = model.cache.setdefault((cand.name, axis), {}) if (
        cand.name not in _MODEL_DEPENDENT) else {}
    todo = [i for i in index if i not in store]
    if todo:
        fresh = _axis_columns(cand, ctxs, [full_settings[i] for i in todo])
        for i, cols in zip(todo, fresh, strict=True):
            store[i] = cols
    all_cols = np.stack([store[i] for i in index])
    folds = []
    for lo in range(0, len(settings), 64):
        g, h = _batched_sums(model, all_cols[lo : lo + 64], axis)
        folds.append(solve_folds(g, h, model.s))
    sse_out = np.concatenate([f.sse_out for f in folds])
    sse_train = np.concatenate([f.sse_train for f in folds])
    sse_in = np.concatenate([f.sse_in for f in folds])
    thetas = np.concatenate([f.theta for f in folds])
    cur = model.cv[:, axis]  # (K,)
    # choose the setting inside each fold on its training blocks only
    pick = np.argmin(sse_train[:, :, axis], axis=0)  # (K,)
    cv = sse_out[pick, np.arange(pick.size), axis]
    total = float(cur.sum())
    if not total > 0:
        return None
    gain = 1.0 - float(cv.sum()) / total
    d = (cur - cv) / (total / cur.size)
    sd = float(np.std(d, ddof=1))
    z = float(np.mean(d) / (sd / math.sqrt(d.size))) if sd > 0 else (
        math.inf if np.mean(d) > 0 else 0.0)
    f2 = float(np.sum(model.blocks.weight[:, axis] * (model.blocks.label >= 0)
                      * model.f_out[:, axis] ** 2))
    share = (total - float(cv.sum())) / f2 if f2 > 0 else 0.0
    top = int(np.argmax(cur - cv))
    rest = float(total - cur[top])
    gain_robust = 1.0 - float(cv.sum() - cv[top]) / rest if rest > 0 else -math.inf
    best = int(np.argmin(sse_in[:, axis]))
    setting = dict(settings[best])
    theta = thetas[best]
    sse_after = float(sse_in[best, axis])
    setting, theta, sse_after = _refine(model, cand, axis, full_settings, best, setting,
                                        theta, sse_after)
    coef = theta[model.x.shape[-1]:]
    physical = all(
        c.sign == 0 or np.sign(v) == c.sign
        for c, v in zip(cand.coefficients, coef, strict=False)
    ) and _within_bounds(model, cand.name, axis, coef)
    return CandidateFit(
        name=cand.name, axis=axis, gain=gain, gain_robust=gain_robust, share=share, z=z,
        cv_sse=cv, setting=setting,
        coefficients=coef, physical=bool(physical),
        seconds=time.perf_counter() - started, sse_in_before=float(model.sse_in[axis]),
        sse_in_after=sse_after, sse_cv_before=total,
    )  # fmt: skip


def _within_bounds(model: _Model, name: str, axis: int, coef: FloatArray) -> bool:
    """Physical bounds relative to the axis's own nominal parameters: a backlash cannot
    remove more friction than the axis has, a load behind a spring cannot outweigh the
    axis, a Stribeck level above 3 times Coulomb is not friction."""
    labels = model.labels
    axis_name = model.spec.axis_names[axis]

    def nominal(base: str) -> float | None:
        key = f"{base}_{axis_name}"
        return float(abs(model.theta[labels.index(key)])) if key in labels else None

    coulomb, inertia = nominal("coulomb"), nominal("inertia")
    if name == "backlash" and coulomb is not None:
        return abs(float(coef[0])) <= 1.5 * coulomb
    if name == "stribeck" and coulomb is not None:
        return abs(float(coef[0])) <= 3.0 * coulomb
    if name == "compliance" and inertia is not None:
        return abs(float(coef[0])) <= 1.2 * inertia and (
            coulomb is None or abs(float(coef[1])) <= 1.5 * coulomb)
    return True


def _decimated_context(ctx: Context) -> Context:
    """The context on the fitted samples' states (q, dq, ddq at the outputs)."""
    rec = ctx.rec
    view = SimpleNamespace(q=rec.q_out, dq=rec.dq_out, ddq=rec.ddq_out, t=rec.t_out,
                           dt=rec.dt * rec.decimation)
    return replace(ctx, rec=view, model_full=ctx.model_full[rec.index])


def _screen(model: _Model, cols: FloatArray, axis: int) -> np.ndarray:
    """Indices of the SCREEN_KEEP settings whose columns (S, N, k) best reduce the current
    residual of `axis` alone (in-sample, weights of the used samples), in grid order."""
    w = model.indicator.sum(axis=0) * model.blocks.weight[:, axis]
    r = (model.f_out[:, axis] - (model.x @ model.theta)[:, axis]) * w
    a = np.einsum("snk,snl->skl", cols * w[None, :, None], cols)
    b = np.einsum("snk,n->sk", cols, r)
    # a setting whose columns vanish on the used samples scores 0 (regularized solve)
    a = a + (1e-12 * np.einsum("skk->s", a) + 1e-200)[:, None, None] * np.eye(a.shape[-1])
    score = np.einsum("sk,sk->s", b, np.linalg.solve(a, b[..., None])[..., 0])
    return np.sort(np.argsort(-score)[:SCREEN_KEEP])


def _fit_setting(model: _Model, cand: Candidate, axis: int,
                 setting: Mapping[str, float]) -> tuple[FloatArray, float]:
    cols = _axis_columns(cand, _contexts(model, axis), [setting])
    g, h = _batched_sums(model, cols, axis)
    fold = solve_folds(g, h, model.s)
    return fold.theta[0], float(fold.sse_in[0, axis])


def _refine(model: _Model, cand: Candidate, axis: int, settings: list[dict[str, float]],
            best: int, setting: dict[str, float], theta: FloatArray,
            sse: float) -> tuple[dict[str, float], FloatArray, float]:
    """Bounded 1-D refinement of the one continuous constant between its grid neighbours."""
    cont = [c.name for c in cand.constants if c.continuous]
    if len(cont) != 1 or len(settings) < 3:
        return setting, theta, sse
    name = cont[0]
    same = [s for s in settings if all(s[k] == setting[k] for k in s if k != name)]
    values = sorted(s[name] for s in same)
    i = values.index(setting[name])
    lo, hi = values[max(0, i - 1)], values[min(len(values) - 1, i + 1)]
    if not hi > lo:
        return setting, theta, sse

    def cost(x: float) -> float:
        return _fit_setting(model, cand, axis, {**setting, name: float(x)})[1]

    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-3 * (hi - lo), "maxiter": 25})
    if res.fun < sse:
        new = {**setting, name: float(res.x)}
        th, s = _fit_setting(model, cand, axis, new)
        return new, th, s
    return setting, theta, sse


def _settings(cand: Candidate, model: _Model, axis: int) -> list[dict[str, float]]:
    summary = axis_summary(model.fit, model.spec, axis, model.spec.structure.v_eps)
    if cand.name == "drift":
        # the model's parameters acting on this axis (by index into the model columns)
        name = model.spec.axis_names[axis]
        labels = model.labels
        return [{"parameter": float(k)} for k, lab in enumerate(labels)
                if lab.endswith("_" + name) and not lab.startswith("offset")
                and k < model.spec.n_params]
    return cand.grid(summary)


def _unknown_settings(model: _Model, axis: int) -> list[dict[str, object]]:
    used = (model.blocks.label >= 0) & (model.blocks.weight[:, axis] > 0)
    v = np.concatenate([r.dq_out[:, axis] for r in model.fit])[used]
    q = np.concatenate([r.q_out[:, axis] for r in model.fit])[used]
    ve = np.quantile(v, np.linspace(0, 1, 11))
    qe = np.quantile(q, np.linspace(0, 1, 9))
    ve[0], ve[-1] = -np.inf, np.inf
    qe[0], qe[-1] = -np.inf, np.inf
    return [{"basis": 0.0, "edges": tuple(ve)}, {"basis": 1.0, "edges": tuple(qe)}]


# -- identifiability ---------------------------------------------------------------------
def _check_identifiable(model: _Model, where: str) -> None:
    """Refuse a record on which some nominal parameter cannot be identified."""
    x = model.x
    labels = model.labels
    n = x.shape[0]
    p = x.shape[-1]
    if n <= 4 * p:
        msg = (f"{where}: too short to identify the model: {n} fitted samples for "
               f"{p} parameters {list(labels)} (need more than {4 * p}); record longer")
        raise ValueError(msg)
    g = np.einsum("nia,nib->ab", x, x)
    norm = np.sqrt(np.diag(g))
    bad: list[str] = []
    for k, label in enumerate(labels):
        if norm[k] == 0:
            bad.append(f"{label} (its column is zero on this recording: not excited)")
            continue
        gn = g / np.outer(np.where(norm > 0, norm, 1), np.where(norm > 0, norm, 1))
        others = [j for j in range(p) if j != k and norm[j] > 0]
        if not others:
            continue
        a = gn[np.ix_(others, others)] + 1e-12 * np.eye(len(others))
        b = gn[others, k]
        explained = float(b @ np.linalg.solve(a, b))
        unique = 1.0 - explained
        if unique < MIN_UNIQUE:
            coef = np.linalg.solve(a, b)
            partner = labels[others[int(np.argmax(np.abs(coef)))]]
            bad.append(f"{label} (only {max(unique, 0):.1e} of its column is not explained "
                       f"by the others, mostly {partner}: the motion does not excite it)")
    if bad:
        msg = (f"{where}: the nominal model cannot be identified on this recording: "
               + "; ".join(bad)
               + ". Use a recording with more varied motion (speeds, reversals, "
               "accelerations) or fit fewer parameters ([model] parameters)")
        raise ValueError(msg)


# -- locating the residual -------------------------------------------------------------------
def locate(records: Sequence[PreparedRecord], residual: FloatArray, axis: int,
           prediction: FloatArray, used: np.ndarray | None = None) -> dict[str, object]:
    """Where the residual of `axis` is concentrated (see the issue's step 2).

    Parameters
    ----------
    records : prepared fitting records; residual, prediction : (N, n_dof) on their
    fitted samples (concatenated) [N].

    Returns a dict of the residual's RMS overall and against velocity (low speed and
    reversals), direction, position (intervals and the spatial spectrum), time
    (drift), frequency, the other axes' motion and lag.
    """
    used = np.ones(residual.shape[0], bool) if used is None else used
    r = residual[used, axis]
    v = np.concatenate([x.dq_out[:, axis] for x in records])[used]
    q = np.concatenate([x.q_out[:, axis] for x in records])[used]
    t = np.concatenate([x.t_out for x in records])[used]
    rms = float(np.sqrt(np.mean(r**2)))
    out: dict[str, object] = {"rms": rms}
    speed = np.abs(v)
    v_low = float(np.quantile(speed, 0.1))
    low = speed <= v_low
    out["velocity"] = {
        "low_speed_below": v_low,
        "rms_low_speed": float(np.sqrt(np.mean(r[low] ** 2))) if low.any() else None,
        "rms_elsewhere": float(np.sqrt(np.mean(r[~low] ** 2))) if (~low).any() else None,
        "ratio": float(np.sqrt(np.mean(r[low] ** 2)) / max(np.sqrt(np.mean(r[~low] ** 2)),
                                                           1e-300)) if low.any() else None,
    }
    pos = v > 0
    out["direction"] = {
        "mean_positive": float(r[pos].mean()) if pos.any() else None,
        "mean_negative": float(r[~pos].mean()) if (~pos).any() else None,
    }
    edges = np.quantile(q, np.linspace(0, 1, 9))
    k = np.clip(np.searchsorted(edges, q, side="right") - 1, 0, 7)
    # per eighth of the travel: the mean residual (a force that does not depend on the
    # direction) and the mean of residual x sgn(v) (friction-like); the interval is the
    # one that departs most from the other intervals in either
    sgn = np.sign(v)
    even = np.array([r[k == j].mean() if np.any(k == j) else 0.0 for j in range(8)])
    odd = np.array([(r * sgn)[k == j].mean() if np.any(k == j) else 0.0 for j in range(8)])
    dev = np.maximum(np.abs(even - np.median(even)), np.abs(odd - np.median(odd)))
    j = int(np.argmax(dev))
    out["position"] = {"interval": [float(edges[j]), float(edges[j + 1])],
                       "departure_there": float(dev[j]),
                       "bin_means": [float(m) for m in even],
                       "bin_means_times_direction": [float(m) for m in odd]}
    span = max(float(np.quantile(q, 0.99) - np.quantile(q, 0.01)), 1e-9)
    band = 0.4 / ((records[0].t[1] - records[0].t[0]) * records[0].decimation)
    w_max = 2 * math.pi * band / max(float(np.quantile(speed, 0.9)), 1e-9)
    w = np.linspace(2 * math.pi / span, max(w_max, 2 * math.pi * 2 / span), 300)
    c, s = np.cos(np.outer(q, w)), np.sin(np.outer(q, w))
    amp = 2.0 * np.hypot(r @ c, r @ s) / r.size
    jw = int(np.argmax(amp))
    out["spatial_spectrum"] = {"peak_spatial_frequency": float(w[jw]),
                               "peak_amplitude": float(amp[jw]),
                               "median_amplitude": float(np.median(amp))}
    tc = t - t.mean()
    slope = float(tc @ r / max(tc @ tc, 1e-300))
    out["time"] = {"slope": slope, "change_over_recording": slope * float(t.max() - t.min())}
    dt_out = float(records[0].t_out[1] - records[0].t_out[0])
    if r.size >= 16:
        spec = np.abs(np.fft.rfft(r - r.mean())) ** 2
        freq = np.fft.rfftfreq(r.size, dt_out)
        jf = int(np.argmax(spec[1:])) + 1
        out["frequency"] = {"peak_frequency": float(freq[jf]),
                            "peak_to_median_power": float(spec[jf] / max(np.median(spec[1:]),
                                                                           1e-300))}
    others = {}
    for jx in range(residual.shape[1]):
        if jx == axis:
            continue
        vo = np.concatenate([x.dq_out[:, jx] for x in records])[used]
        ao = np.concatenate([x.ddq_out[:, jx] for x in records])[used]
        others[records[0].axis_names[jx]] = {
            "correlation_velocity": float(np.corrcoef(r, vo)[0, 1]) if vo.std() > 0 else 0.0,
            "correlation_acceleration": float(np.corrcoef(r, ao)[0, 1]) if ao.std() > 0 else 0.0,
        }
    out["other_axes"] = others
    p = prediction[:, axis]
    dp = np.gradient(p, dt_out)[used]
    out["lag"] = {"correlation_with_force_rate": float(np.corrcoef(r, dp)[0, 1])
                  if dp.std() > 0 and r.std() > 0 else 0.0}
    return out


# -- describing findings -------------------------------------------------------------------
def _describe(fit: CandidateFit, model: _Model) -> tuple[dict[str, object], dict[str, object]]:
    """(parameters, where) of a candidate fit in physical units."""
    cand = CANDIDATES.get(fit.name, UNKNOWN)
    axis = fit.axis
    s = fit.setting
    c = fit.coefficients
    names = model.spec.axis_names
    params: dict[str, object] = {}
    where: dict[str, object] = {}
    if fit.name == "stribeck":
        params = {"stribeck_level": float(c[0]), "stribeck_velocity": s["stribeck_velocity"]}
        where = {"speed_below": 3.0 * s["stribeck_velocity"]}
    elif fit.name == "offset":
        params = {"offset": float(c[0])}
        where = {"everywhere": True}
    elif fit.name == "periodic":
        w = s["spatial_frequency"]
        params = {"spatial_frequency": w, "pitch": 2 * math.pi / w,
                  "amplitude": float(np.hypot(c[0], c[1])),
                  "amplitude_sin": float(c[0]), "amplitude_cos": float(c[1])}
        where = {"period_along_travel": 2 * math.pi / w}
    elif fit.name == "position_friction":
        params = {"start": s["start"], "end": s["end"], "friction_change": float(c[0])}
        where = {"interval": [s["start"], s["end"]]}
    elif fit.name == "compliance":
        params = {"resonance_frequency": s["resonance_frequency"],
                  "damping_ratio": s["damping_ratio"], "load_mass": float(c[0]),
                  "load_coulomb": float(c[1])}
        where = {"frequency": s["resonance_frequency"]}
    elif fit.name == "backlash":
        params = {"width": s["width"], "friction_missing": float(c[0])}
        where = {"after_reversals_within": s["width"]}
    elif fit.name == "delay":
        params = {"time_constant": float(c[0])}
        where = {"where_force_changes_fast": True}
    elif fit.name == "coupling":
        j = int(s["source_axis"])
        params = {"source_axis": names[j], "velocity_coefficient": float(c[0]),
                  "acceleration_coefficient": float(c[1])}
        where = {"driven_by_axis": names[j]}
    elif fit.name == "drift":
        k = int(s["parameter"])
        label = model.labels[k]
        base = label[: -len(names[axis]) - 1]
        value = float(model.theta[k])
        params = {"parameter": base, "rate": float(c[0]),
                  "relative_rate": float(c[0]) / value if value else None,
                  "value_at_middle": value}
        where = {"time": "whole recording", "t_middle": model.t_mid}
    elif fit.name == "asymmetry":
        params = {"coulomb_difference": 2 * float(c[0]), "viscous_difference": 2 * float(c[1])}
        where = {"direction": "positive" if c[0] > 0 else "negative"}
    elif fit.name == "unknown":
        # where: the bin whose mean residual of the current model is largest in size
        edges = np.asarray(s["edges"])
        kind = "velocity" if s["basis"] == 0.0 else "position"
        used = (model.blocks.label >= 0) & (model.blocks.weight[:, axis] > 0)
        r = (model.f_out[:, axis] - (model.x @ model.theta)[:, axis])[used]
        v = np.concatenate([x.dq_out[:, axis] for x in model.fit])[used]
        qq = np.concatenate([x.q_out[:, axis] for x in model.fit])[used]
        value = v if kind == "velocity" else qq
        k = np.clip(np.searchsorted(edges, value, side="right") - 1, 0, len(edges) - 2)
        groups = [k == j for j in range(len(edges) - 1)]
        if kind == "position":
            groups = [g & (v > 0) for g in groups] + [g & (v <= 0) for g in groups]
        means = np.array([r[g].mean() if g.any() else 0.0 for g in groups])
        jmax = int(np.argmax(np.abs(means)))
        nb = len(edges) - 1
        lo, hi = edges[jmax % nb], edges[jmax % nb + 1]
        where = {kind: [float(lo), float(hi)], "mean_residual": float(means[jmax]),
                 "rms_residual": float(np.sqrt(np.mean(r**2)))}
        if kind == "position":
            where["direction"] = "positive" if jmax < nb else "negative"
        params = {"basis": kind, "largest_bin_mean_residual": float(means[jmax])}
    del cand
    return params, where


# -- explain ---------------------------------------------------------------------------------
def _samples_of(paths: Sequence[str | os.PathLike[str] | Samples]) -> list[Samples]:
    out: list[Samples] = []
    names: list[str | os.PathLike[str]] = []
    for p in paths:
        if isinstance(p, Samples):
            out.append(p)
        else:
            names.append(p)
    if names:
        out.extend(read_source(s) for s in find_recordings(names))
    return out


def explain(
    recordings: Sequence[str | os.PathLike[str] | Samples],
    *,
    heldout: Sequence[str | os.PathLike[str] | Samples] = (),
    machine_config: MachineConfig | str | os.PathLike[str] | None = None,
    axes: Sequence[str] | None = None,
    candidates: Sequence[str] | None = None,
) -> ExplainResult:
    """Explain where and why the model misses the recordings (see the module doc).

    Parameters
    ----------
    recordings : paths (any kind ``analyze`` reads) or Samples
        The fitting data (one machine).
    heldout : paths or Samples
        Other recordings of the same machine to test the fits on (default: the
        held-out time blocks of the fitting data).
    machine_config : MachineConfig, path or None
        The model (``[model]``), data preparation (``[filters]``) and the
        controller for the simulation check (``[controller]``); None: defaults.
    axes : sequence of str, optional
        Explain only these axes (the model still fits all of the config's axes).
    candidates : sequence of str, optional
        Search only these catalog names (default: all).

    Returns
    -------
    ExplainResult
        ``document`` is the ``--json`` document: findings, nominal, final,
        heldout, simulation, location.

    Raises
    ------
    ValueError
        No recording, axes that differ between recordings, or a recording too short
        or too unexciting to identify the nominal model (the message names the
        parameters and why).
    """
    import time

    started = time.perf_counter()
    if isinstance(machine_config, MachineConfig):
        config = machine_config
    elif machine_config is None:
        config = MachineConfig()
    else:
        config = load_machine_config(machine_config)
    fit_samples = _samples_of(recordings)
    if not fit_samples:
        msg = "explain: no recordings given"
        raise ValueError(msg)
    held_samples = _samples_of(heldout)
    first = fit_samples[0]
    where = first.source or "recording"
    units = first.axis_units or ("m",) * first.n_dof
    plan = model_plan(config, first.axis_names, units, where=where)
    spec = plan.spec()
    names = spec.axis_names
    if config.controller is not None:  # refuse a bad [controller] before the search
        controller_from_config(config.controller, spec.n_dof, config.source)

    filters = replace(config.filters, zero_order_hold=True)

    def prep(s: Samples) -> PreparedRecord:
        missing = [a for a in names if a not in s.axis_names]
        if missing:
            msg = f"{s.source}: axes {missing} of the model are not in this recording"
            raise ValueError(msg)
        idx = [s.axis_names.index(a) for a in names]
        return prepare(s.t, s.q[:, idx], s.f[:, idx], axis_names=names, filters=filters,
                       source=s.source)

    fit = [prep(s) for s in fit_samples]
    held = [prep(s) for s in held_samples]
    total_time = sum(float(r.t_out[-1] - r.t_out[0]) for r in fit)
    n_total = sum(r.n_out for r in fit)
    # a block must be long in time (residuals correlate over fractions of a second) and
    # in fitted samples (the guards of 2 x 10 samples at each boundary must be small)
    k = int(min(MAX_BLOCKS, total_time // MIN_BLOCK, n_total // MIN_BLOCK_SAMPLES))
    if k < MIN_BLOCKS:
        msg = (f"{where}: too short to explain: {total_time:.3g} s ({n_total} fitted "
               f"samples) give {k} held-out blocks of at least {MIN_BLOCK:g} s and "
               f"{MIN_BLOCK_SAMPLES} samples; need at least {MIN_BLOCKS} (record longer, "
               "give several recordings, or lower [filters] decimation)")
        raise ValueError(msg)
    v_rest = filters.rest_speed_for(spec.structure.v_eps)  # the identification's rule
    blocks = make_blocks(fit, k, [r.moving(v_rest) for r in fit])
    share = (blocks.weight * (blocks.label >= 0)[:, None]).mean(axis=0)
    slow = [names[i] for i in np.flatnonzero(share < MIN_MOVING)]
    if len(slow) == len(names):
        msg = (f"{where}: too little motion to explain on axes {slow}: fewer than "
               f"{MIN_MOVING:.0%} of the fitted samples move faster than {v_rest:.3g} m/s "
               "(friction at rest is set-valued, so samples near rests are not used)")
        raise ValueError(msg)
    model = _Model(spec, fit, held, blocks)
    _check_identifiable(model, where)
    if axes is not None:
        unknown_axes = [a for a in axes if a not in names]
        if unknown_axes:
            msg = f"axes {unknown_axes} are not in the model; it has {list(names)}"
            raise ValueError(msg)
    axes_idx = [i for i, a in enumerate(names)
                if (axes is None or a in axes) and a not in slow]
    wanted = list(CANDIDATES) if candidates is None else list(candidates)
    nominal_theta = dict(zip(model.labels, model.theta.tolist(), strict=True))
    nominal_x = model.x
    nominal_pred = np.einsum("nip,p->ni", nominal_x, model.theta)
    residual = model.f_out - nominal_pred
    used = model.blocks.label >= 0
    location = {names[i]: locate(fit, residual, i, nominal_pred,
                                 used & (model.blocks.weight[:, i] > 0)) for i in axes_idx}
    wts = model.blocks.weight * used[:, None]
    rel_nominal = _relative(model.f_out, nominal_pred, wts)
    held_before = _held_relative(model) if held else _cv_relative(model)
    timing: dict[str, float] = {}
    findings: list[dict[str, object]] = []
    searched: list[dict[str, object]] = []
    # per axis holding a transmission finding: the fits of the step that found it
    # (against the model without it), for the own-evidence test of later findings
    before_transmission: dict[int, dict[str, CandidateFit]] = {}
    for _step in range(MAX_FINDINGS):
        fits: list[CandidateFit] = []
        for name in wanted:
            cand = CANDIDATES[name]
            for i in axes_idx:
                if not cand.applies(spec, i):
                    continue
                if any(f["_key"] == (name, i) for f in findings):
                    continue
                if name in TRANSMISSION and i in before_transmission:
                    continue  # the family is one finding; its members were compared
                res = _search(model, cand, i, _settings(cand, model, i))
                if res is not None:
                    fits.append(res)
                    timing[name] = timing.get(name, 0.0) + res.seconds
        passing = [f for f in fits if _passes(f) and f.physical
                   and _own_evidence(f, before_transmission)]
        if held:
            passing = [f for f in passing if _held_improves(model, f)]
        searched.append({f"{f.name}_{names[f.axis]}": {
            "gain": f.gain, "gain_robust": f.gain_robust, "share": f.share, "z": f.z,
            "physical": f.physical}
            for f in fits})
        if not passing:
            break
        best = max(passing, key=lambda f: f.gain)
        rivals = []
        # a rival need not clear its own share threshold: if the evidence cannot tell it
        # from the best one, naming the best one alone would be a guess
        contenders = [f for f in fits if f.physical and f.gain > GAIN_MIN
                      and f.gain_robust > 0.5 * GAIN_MIN]
        for other in contenders:
            if other is best or other.axis != best.axis or other.name == best.name:
                continue
            e = other.cv_sse - best.cv_sse
            e = e / (best.sse_cv_before / e.size)
            sd = float(np.std(e, ddof=1))
            z_ab = float(np.mean(e) / (sd / math.sqrt(e.size))) if sd > 0 else math.inf
            if z_ab < Z_SEPARATE:
                rivals.append((other, z_ab))
        if best.name in TRANSMISSION:
            rivals += _family_rivals(best, fits, rivals)
            before_transmission.setdefault(best.axis, {f.name: f for f in fits
                                                       if f.axis == best.axis})
        findings.append(_finding(model, best, rivals))
    unknown = []
    for i in axes_idx:
        for setting in _unknown_settings(model, i):
            res = _search(model, UNKNOWN, i, [setting])
            if res is None:
                continue
            timing["unknown"] = timing.get("unknown", 0.0) + res.seconds
            searched[-1][f"unknown{int(setting['basis'])}_{names[i]}"] = {
                "gain": res.gain, "gain_robust": res.gain_robust, "share": res.share,
                "z": res.z, "physical": True}
            if _passes(res) and not any(
                    u["axis"] == names[i] for u in unknown):
                params, loc = _describe(res, model)
                unknown.append({
                    "axis": names[i], "physics": "unknown", "where": loc,
                    "parameters": params,
                    "evidence": {"heldout_gain": res.gain, "block_z": res.z,
                                 "note": "structured residual that no catalog candidate "
                                         "explains"},
                    "fit": {"rms_before": _rms(res.sse_in_before, model, i),
                            "rms_after": _rms(res.sse_in_after, model, i),
                            "heldout_rms_before": _rms(res.sse_cv_before, model, i),
                            "heldout_rms_after": _rms(float(res.cv_sse.sum()), model, i)},
                })
    simulation = _simulation(model, config, fit_samples[0], where)
    final_pred = np.einsum("nip,p->ni", model.x, model.theta)
    rel_final = _relative(model.f_out, final_pred, wts)
    held_after = _held_relative(model) if held else _cv_relative(model)
    doc: dict[str, object] = {
        "findings": [{k: v for k, v in f.items() if not k.startswith("_")
                      and k != "held_full"} for f in findings] + unknown,
        "nominal": {"theta": nominal_theta, "relative_error": rel_nominal},
        "final": {"theta": dict(zip(model.labels, model.theta.tolist(), strict=True)),
                  "relative_error": rel_final},
        "heldout": {"relative_error_before": held_before, "relative_error_after": held_after,
                    "kind": "recordings" if held else "time_blocks",
                    "n_blocks": blocks.n_blocks},
        "simulation": simulation,
        "location": location,
        "criterion": {"gain_min": GAIN_MIN, "share_min": dict(SHARE_MIN),
                      "share_floor": SHARE_FLOOR, "z_separate": Z_SEPARATE,
                      "rule": "block-wise cross-validation"},
        "recordings": [r.source for r in fit],
        "not_explained": {a: f"fewer than {MIN_MOVING:.0%} of its samples move faster than "
                             f"{v_rest:.3g} [m/s or rad/s]" for a in slow},
        "heldout_recordings": [r.source for r in held],
        "timing": {"total": time.perf_counter() - started, "per_candidate": timing},
        "searched": searched,
    }
    traces = {"model": model, "nominal_pred": nominal_pred, "final_pred": final_pred,
              "findings": findings}
    return ExplainResult(document=doc, report=format_report(doc), traces=traces)


def _passes(fit: CandidateFit) -> bool:
    """The decision rule of the module doc: held-out gain, also without its best block."""
    return (fit.gain > GAIN_MIN and fit.gain_robust > 0.5 * GAIN_MIN
            and fit.share > SHARE_MIN.get(fit.name, SHARE_FLOOR))


def _own_evidence(fit: CandidateFit,
                  before_transmission: Mapping[int, Mapping[str, CandidateFit]]) -> bool:
    """After a transmission finding on the axis, a candidate must also pass without it.

    A two-mass or play model fitted with a few searched constants leaves part of the
    transmission's force in the residual (near reversals, at the resonance), and
    friction-like candidates fit that part. A second finding on the axis is kept only
    when it passed the decision rule against the model without the transmission term
    too (its own gain, not the mimic of an imperfect first fit).
    """
    before = before_transmission.get(fit.axis)
    if before is None:
        return True
    own = before.get(fit.name)
    return own is not None and own.physical and _passes(own)


def _family_rivals(best: CandidateFit, fits: Sequence[CandidateFit],
                   rivals: Sequence[tuple[CandidateFit, float]],
                   ) -> list[tuple[CandidateFit, float]]:
    """The other transmission candidates on the axis that the evidence does not exclude.

    A play is taken up right after a reversal, mostly in samples left out near rests,
    so the backlash candidate sees only part of it, and what follows (the load caught
    up through the spring) is a transient that the two-mass candidate fits. Another
    member of the family is excluded only when it explains the axis on its own
    (held-out gain above GAIN_MIN) and the paired block test puts it Z_SEPARATE below
    the best; otherwise the finding is reported ambiguous with both names.
    """
    out = []
    taken = {r.name for r, _ in rivals}
    for name in TRANSMISSION - {best.name} - taken:
        other = next((f for f in fits if f.name == name and f.axis == best.axis), None)
        if other is None:
            continue
        e = (other.cv_sse - best.cv_sse) / (best.sse_cv_before / other.cv_sse.size)
        sd = float(np.std(e, ddof=1))
        z_ab = float(np.mean(e) / (sd / math.sqrt(e.size))) if sd > 0 else math.inf
        if not (other.physical and other.gain > GAIN_MIN and z_ab >= Z_SEPARATE):
            out.append((other, z_ab))
    return out


def _rms(sse: float, model: _Model, axis: int) -> float:
    n = float(np.sum(model.blocks.weight[:, axis] * (model.blocks.label >= 0)))
    return float(math.sqrt(max(sse, 0.0) / max(n, 1)))


def _relative(f: FloatArray, pred: FloatArray, w: FloatArray | None = None) -> float:
    w = np.ones_like(f) if w is None else w
    return float(math.sqrt(np.sum(w * (f - pred) ** 2) / np.sum(w * f**2)))


def _cv_relative(model: _Model) -> float:
    w = model.blocks.weight * (model.blocks.label >= 0)[:, None]
    return float(math.sqrt(model.cv.sum() / np.sum(w * model.f_out**2)))


def _held_relative(model: _Model) -> float:
    num = den = 0.0
    for r, rec in enumerate(model.held):
        pred = np.einsum("nip,p->ni", model.held_x(r), model.theta)
        num += float(np.sum((rec.f_out - pred) ** 2))
        den += float(np.sum(rec.f_out**2))
    return math.sqrt(num / den)


def _held_columns(model: _Model, fit: CandidateFit) -> tuple[list[FloatArray], list[FloatArray]]:
    cand = CANDIDATES[fit.name]
    ctxs = _contexts(model, fit.axis, held=True)
    full = [_embed(cand.columns(c, fit.setting), c.axis, model.spec.n_dof) for c in ctxs]
    return full, [c.rec.filtered(x) for c, x in zip(ctxs, full, strict=True)]


def _held_improves(model: _Model, fit: CandidateFit) -> bool:
    """True when the candidate (fitted on the fitting data) lowers the held-out error."""
    _, held_out = _held_columns(model, fit)
    cand = CANDIDATES[fit.name]
    _, cols = _candidate_columns(cand, _contexts(model, fit.axis), fit.setting, model.spec.n_dof)
    g, h = _augmented_sums(model, cols)
    theta = solve_folds(g[None], h[None], model.s).theta[0]
    before = after = 0.0
    for r, rec in enumerate(model.held):
        x = model.held_x(r)
        before += float(np.sum((rec.f_out[:, fit.axis] - (x @ model.theta)[:, fit.axis]) ** 2))
        xa = np.concatenate((x, held_out[r]), axis=-1)
        after += float(np.sum((rec.f_out[:, fit.axis] - (xa @ theta)[:, fit.axis]) ** 2))
    return after < before


def _finding(model: _Model, best: CandidateFit,
             rivals: list[tuple[CandidateFit, float]]) -> dict[str, object]:
    """Add `best` to the model and return its finding dict."""
    names = model.spec.axis_names
    axis = best.axis
    params, loc = _describe(best, model)
    held_rms_before = _held_axis_rms(model, axis) if model.held else _rms(
        best.sse_cv_before, model, axis)
    cand = CANDIDATES[best.name]
    ctxs = _contexts(model, axis)
    full = [_embed(cand.columns(c, best.setting), axis, model.spec.n_dof) for c in ctxs]
    held_full, held_out = _held_columns(model, best) if model.held else ([], [])
    labels = tuple(f"{best.name}_{c.name}_{names[axis]}" for c in cand.coefficients)
    model._add(best.name, labels, full, held_out)
    held_rms_after = _held_axis_rms(model, axis) if model.held else _rms(
        float(best.cv_sse.sum()), model, axis)
    pairs = {frozenset(p) for p in MIMICS}
    evidence: dict[str, object] = {
        "heldout_gain": best.gain, "block_z": best.z,
        "confidence": "clear" if not rivals else "ambiguous",
    }
    physics: str = best.name
    out: dict[str, object] = {"axis": names[axis]}
    if rivals:
        physics = "ambiguous"
        alts = [best.name] + [r.name for r, _ in rivals]
        out["candidates"] = alts
        alt_detail = {}
        for r, z_ab in rivals:
            p_r, w_r = _describe(r, model)
            alt_detail[r.name] = {"parameters": p_r, "where": w_r, "heldout_gain": r.gain,
                                  "separation_z": z_ab,
                                  "known_mimic": frozenset((best.name, r.name)) in pairs
                                  or {best.name, r.name} <= TRANSMISSION}
            if {best.name, r.name} <= TRANSMISSION:
                alt_detail[r.name]["note"] = (
                    "transmission family: not excluded by the evidence (a play is taken "
                    "up near reversals, in samples left out near rests)")
        evidence["alternatives"] = alt_detail
    out.update({"physics": physics, "where": loc, "parameters": params, "evidence": evidence,
                "fit": {"rms_before": _rms(best.sse_in_before, model, axis),
                        "rms_after": _rms(best.sse_in_after, model, axis),
                        "heldout_rms_before": held_rms_before,
                        "heldout_rms_after": held_rms_after}})
    if rivals:
        out["best_candidate"] = best.name
    out["_key"] = (best.name, axis)
    out["_setting"] = dict(best.setting)
    out["held_full"] = held_full
    model.findings.append(out)
    return out


def _held_axis_rms(model: _Model, axis: int) -> float:
    num, n = 0.0, 0
    for r, rec in enumerate(model.held):
        pred = model.held_x(r) @ model.theta
        num += float(np.sum((rec.f_out[:, axis] - pred[:, axis]) ** 2))
        n += rec.n_out
    return math.sqrt(num / max(n, 1))


# -- simulation check ------------------------------------------------------------------------
#: Controller kinds of the machine config's ``[controller]`` table and their keys.
CONTROLLER_KEYS: dict[str, dict[str, str]] = {
    "cascade_pp": {
        "kp": "position-loop gain [1/s]",
        "kv": "velocity-loop gain [drive unit per m/s]",
        "force_gain": "force per drive unit [N per unit], default 1",
        "saturation": "limit of the drive signal [drive unit], default none",
    },
    "pid": {
        "kp": "[N/m]", "ki": "[N/(m s)], default 0", "kd": "[N s/m], default 0",
        "force_limit": "[N], default none",
    },
}
_SIMULATED = frozenset({"stribeck", "offset", "periodic", "position_friction", "asymmetry",
                        "coupling", "drift", "delay"})


@dataclass(frozen=True, kw_only=True)
class ControllerSpec:
    """The machine's own controller for the simulation check (validated ``[controller]``).

    ``cascade_pp`` (EMPS, SOURCE.md): u = kp kv (q_ref - q) - kv dq, dq the backward
    difference of q, u clipped to +-saturation, f = force_gain u. ``pid``: f = kp e +
    ki int e + kd (dq_ref - dq), e = q_ref - q, clipped to +-force_limit. Gains are one
    value or one per axis.

    Examples
    --------
    >>> c = controller_from_config({"kind": "cascade_pp", "kp": 160.18, "kv": 243.45,
    ...                             "force_gain": 35.15, "saturation": 10.0}, 1)
    >>> c.kind, float(c.gains["kp"][0])
    ('cascade_pp', 160.18)
    >>> controller_from_config({"kind": "pi"}, 1)
    Traceback (most recent call last):
    ...
    ValueError: [controller] kind must be one of ['cascade_pp', 'pid'], got 'pi'
    """

    kind: str
    gains: dict[str, FloatArray]

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"kind": self.kind, **{k: v.tolist() for k, v in self.gains.items()}}


def controller_from_config(table: Mapping[str, object], n_dof: int,
                           where: str = "machine config") -> ControllerSpec:
    """Validate the ``[controller]`` table (see :data:`CONTROLLER_KEYS`)."""
    kind = table.get("kind")
    if kind not in CONTROLLER_KEYS:
        msg = f"[controller] kind must be one of {sorted(CONTROLLER_KEYS)}, got {kind!r}"
        raise ValueError(msg)
    known = CONTROLLER_KEYS[str(kind)]
    unknown = sorted(set(table) - set(known) - {"kind"})
    if unknown:
        msg = f"{where}: [controller] unknown key(s) {unknown} for kind {kind!r}; known: " + (
            ", ".join(f"{k} {u}" for k, u in known.items()))
        raise ValueError(msg)
    defaults = {"force_gain": 1.0, "saturation": math.inf, "ki": 0.0, "kd": 0.0,
                "force_limit": math.inf}
    gains = {}
    for key in known:
        if key not in table and key not in defaults:
            msg = f"{where}: [controller] kind {kind!r} needs {key} {known[key]}"
            raise ValueError(msg)
        raw = table.get(key, defaults.get(key))
        try:
            arr = np.broadcast_to(np.asarray(raw, dtype=np.float64), (n_dof,)).copy()
        except (TypeError, ValueError):
            msg = (f"{where}: [controller] {key} must be a number or {n_dof} numbers "
                   f"{known[key]}, got {raw!r}")
            raise ValueError(msg) from None
        if np.any(np.isnan(arr)) or np.any(arr < 0):
            msg = f"{where}: [controller] {key} must be >= 0 {known[key]}, got {raw!r}"
            raise ValueError(msg)
        gains[key] = arr
    return ControllerSpec(kind=str(kind), gains=gains)


def simulate_check(model: _Model, samples: Samples, controller: ControllerSpec,
                   n_groups: int) -> dict[str, object]:
    """Simulate the identified model driven like `samples` (its q_ref) under `controller`.

    The model (its first `n_groups` column groups: 1 = nominal) is integrated with
    semi-implicit Euler at the recording's dt: ddq = (f_act - rest(q, dq, t)) / M,
    with M the inertia estimate and rest the other columns at the state; a ``delay``
    finding makes f_act the first-order lag of the controller's f. The loop over
    samples is sequential by nature (closed loop). Returns the position error and
    force error of the simulation against the recording.
    """
    spec = model.spec
    names = spec.axis_names
    idx = [samples.axis_names.index(a) for a in names]
    q_ref = samples.q_ref[:, idx]
    q_rec, f_rec = samples.q[:, idx], samples.f[:, idx]
    n, n_dof = q_rec.shape
    dt = samples.dt
    theta = model.theta
    labels = model.labels
    inertia = np.array([theta[labels.index(f"inertia_{a}")] for a in names])
    p_nom = spec.n_params
    groups = model.findings[: n_groups - 1]
    lags = np.zeros(n_dof)
    statics = []
    col = p_nom
    for f in groups:
        cand = CANDIDATES[f["_key"][0]]
        k = cand.n_columns
        if cand.name == "delay":
            lags[f["_key"][1]] = max(float(theta[col]), 0.0)
        else:
            statics.append((cand, f["_key"][1], f["_setting"], theta[col : col + k]))
        col += k
    dq_ref = np.gradient(q_ref, dt, axis=0)
    q = q_rec[0].copy()
    v = np.zeros(n_dof)
    q_prev = q.copy()
    f_act = f_rec[0].copy()
    integral = np.zeros(n_dof)
    q_sim = np.empty((n, n_dof))
    f_sim = np.empty((n, n_dof))
    g = controller.gains
    alpha = np.where(lags > 0, -np.expm1(-dt / np.where(lags > 0, lags, 1.0)), 1.0)
    zero = np.zeros((1, n_dof))
    base = theta[:p_nom].copy()
    base[[labels.index(f"inertia_{a}") for a in names]] = 0.0
    ddq = np.zeros(n_dof)
    for k in range(n):  # closed loop: each step needs the previous one
        dq_meas = (q - q_prev) / dt if k else np.zeros(n_dof)
        e = q_ref[k] - q
        if controller.kind == "cascade_pp":
            u = g["kp"] * g["kv"] * e - g["kv"] * dq_meas
            f = g["force_gain"] * np.clip(u, -g["saturation"], g["saturation"])
        else:
            integral += dt * e
            f = g["kp"] * e + g["ki"] * integral + g["kd"] * (dq_ref[k] - dq_meas)
            f = np.clip(f, -g["force_limit"], g["force_limit"])
        f_act = f_act + alpha * (f - f_act)
        rest = spec.columns(q[None], v[None], zero)[0] @ base
        for cand, axis, setting, coef in statics:
            ctx = SimpleNamespace(rec=SimpleNamespace(q=q[None], dq=v[None], ddq=ddq[None],
                                                      t=np.array([samples.t[k]]), dt=dt),
                                  axis=axis, v_eps=spec.structure.v_eps, t_mid=model.t_mid,
                                  model_full=None, theta=theta)
            if cand.name == "drift":
                kk = int(setting["parameter"])
                y = spec.columns(q[None], v[None], ddq[None])[0, axis, kk]
                rest[axis] += coef[0] * (samples.t[k] - model.t_mid) * y
                continue
            rest[axis] += float(cand.columns(ctx, setting)[0] @ coef)
        q_sim[k], f_sim[k] = q, f
        ddq = (f_act - rest) / inertia
        q_prev = q
        v = v + dt * ddq
        q = q + dt * v
    err = q_sim - q_rec
    return {
        "position_rms": float(np.sqrt(np.mean(err**2))),
        "position_max": float(np.abs(err).max()),
        "position_relative_error": float(np.linalg.norm(err) / np.linalg.norm(q_rec)),
        "force_relative_error": float(np.linalg.norm(f_sim - f_rec) / np.linalg.norm(f_rec)),
    }


def _simulation(model: _Model, config: MachineConfig, samples: Samples,
                where: str) -> dict[str, object] | None:
    if config.controller is None:
        return None
    spec = model.spec
    if samples.q_ref is None:
        return {"skipped": "the recording has no reference position q_ref to drive it"}
    if spec.structure.mechanism != "cartesian" or any(
            f"inertia_{a}" not in model.labels for a in spec.axis_names):
        return {"skipped": "the simulation check needs a cartesian model with inertia"}
    ctl = controller_from_config(config.controller, spec.n_dof, where)
    skipped = [f["_key"][0] for f in model.findings if f["_key"][0] not in _SIMULATED]
    before = simulate_check(model, samples, ctl, 1)
    after = simulate_check(model, samples, ctl, 1 + len(model.findings))
    out: dict[str, object] = {"controller": ctl.to_dict(), "recording": samples.source,
                              "before": before, "after": after}
    if skipped:
        out["not_simulated"] = skipped
    return out


# -- report ----------------------------------------------------------------------------------
def format_report(doc: Mapping[str, object]) -> str:
    """The text report of an explain document."""
    lines = []
    nom, fin, held = doc["nominal"], doc["final"], doc["heldout"]
    lines.append("Nominal model: relative force error "
                 f"{nom['relative_error']:.2%} on the fitting data")
    kind = "held-out recordings" if held["kind"] == "recordings" else (
        f"held-out time blocks ({held['n_blocks']})")
    lines.append(f"Held-out ({kind}): {held['relative_error_before']:.2%} nominal -> "
                 f"{held['relative_error_after']:.2%} with the findings")
    findings = doc["findings"]
    if not findings:
        lines.append("No finding: the nominal model explains the recording "
                     f"(criterion: held-out gain > {GAIN_MIN:.0%} and share of the force "
                     "above the calibrated threshold).")
    for f in findings:
        name = f["physics"]
        if name == "ambiguous":
            name = "ambiguous: " + " or ".join(f["candidates"])
        ev = f["evidence"]
        params = ", ".join(f"{k} = {_fmt(v)}" for k, v in f["parameters"].items())
        fit = f["fit"]
        lines.append(f"- axis {f['axis']}: {name}  ({params})")
        lines.append(f"    where: {', '.join(f'{k} = {_fmt(v)}' for k, v in f['where'].items())}")
        lines.append(f"    held-out gain {ev['heldout_gain']:.1%} (block z {ev['block_z']:.1f}); "
                     f"RMS {fit['rms_before']:.4g} -> {fit['rms_after']:.4g}, held-out "
                     f"{fit['heldout_rms_before']:.4g} -> {fit['heldout_rms_after']:.4g}")
    sim = doc.get("simulation")
    if sim:
        lines.append("Simulation check (the identified model under the configured controller):")
        for key in ("before", "after"):
            s = sim[key]
            lines.append(f"    {key:6s}: position error RMS {s['position_rms']:.4g} "
                         f"(relative {s['position_relative_error']:.3%}), force relative "
                         f"error {s['force_relative_error']:.2%}")
    lines.append(f"Final model: relative force error {fin['relative_error']:.2%}")
    return "\n".join(lines)


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


__all__ = [
    "CONTROLLER_KEYS",
    "GAIN_MIN",
    "SHARE_FLOOR",
    "SHARE_MIN",
    "Z_SEPARATE",
    "ControllerSpec",
    "ExplainResult",
    "controller_from_config",
    "explain",
    "format_report",
    "locate",
    "simulate_check",
]
