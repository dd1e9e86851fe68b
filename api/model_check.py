"""Does the model explain the recording? The check before any alarm.

A break or wear alarm names a part and its causes from a change of a fitted
coefficient. That reading is only sound when the fitted model explains the
recorded force: where it does not, the coefficients absorb whatever the model
leaves out (gravity and coupling of a serial arm, a missing friction term, a
different mechanism), they move with the motion instead of with the machine, and
an "alarm" says nothing about a part. So every axis is checked first, on its batch
fits (one per run), with three figures:

1. **Relative force error** e_i = ||f_i - Y_i theta|| / ||f_i|| of axis i (the
   published IDIM-LS figure of merit), median over the fits.
2. **Residual structure.** Measurement noise leaves residuals that are close to
   white at the fit's decimated rate; a model error leaves slow, correlated ones.
   With rho_i the lag-1 autocorrelation of the residuals (from the fit's variance
   inflation kappa_i = (1 + rho_i) / (1 - rho_i)), the part of the residual power
   that is structured is about rho_i (white noise has rho = 0, a slow systematic
   residual rho -> 1), so the **structured force error** s_i = e_i sqrt(rho_i) is the
   share of the force the model misses systematically, beyond the noise.
3. **Physically admissible estimates**: Coulomb, sqrt and viscous friction >= 0 and
   inertia > 0, each up to its uncertainty: an estimate is inadmissible when it is
   below zero by more than :data:`Z_ADMISSIBLE` standard deviations (median of
   theta / std over the fits).

The model does not fit an axis when e_i > :data:`RELATIVE_ERROR_MAX`, or
s_i > :data:`STRUCTURED_ERROR_MAX`, or an estimate is inadmissible. Thresholds, and
how they were measured, all on healthy simulated recordings (60 s or more):

* bench/bench_analyze.py ``--model-check``: the XY-table (0.5 N force noise, 1 um
  encoder; the default model leaves out its sqrt friction and periodic disturbance)
  under a PID with nominal feed-forward, a PD with feed-forward, a plain PD and the
  adaptive controller, each on the circle, the circle at varying speed,
  point-to-point moves with dwell and a multi-sine (16 recordings, seed 11, zero
  alarms): largest e = 0.141, s = 0.138 (plain PD, point-to-point, axis x), least
  theta / std = +14.7;
* the realistic XY-table (plant.model.xy_table_realistic: Stribeck and saturating
  friction, belt compliance) under PD and the adaptive controller on point-to-point,
  varying circle and multi-sine: largest e = 0.165, s = 0.162 (PD, point-to-point);
* the healthy recordings of the issue-7 test set (api.testset, held-out part, seed
  5, 24 recordings): largest e = 0.233, s = 0.226 (adaptive, point-to-point, no
  q_ref).

EMPS (real, a prismatic drive that the model fits: published IDIM-LS relative error
7 %) gives e = 0.076, s = 0.066. The thresholds sit above the largest healthy figure
(0.233, 0.226) with a margin of 1.5 and 1.3: RELATIVE_ERROR_MAX = 0.35,
STRUCTURED_ERROR_MAX = 0.3. A model that misses a third of the force, or 30 %
systematically, is not one whose coefficients name a worn part. (The real serial
arms, read as independent axes, reach e = 0.94 on KUKA A3 and 0.88 on Schunk joint
6; KUKA A1 and A6 and Schunk joints 3-4 would pass these two figures, and it is
their format that marks them not modelled.)

The advice for an axis that fails: configure the mechanism (``[model] mechanism``),
add terms (``[model] parameters`` / ``terms``), or run ``torquewatch explain`` to
find what the model leaves out. Used by ``torquewatch analyze`` and by the service.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ._types import FloatArray

#: Largest relative force error of an axis whose model fits (see the module doc).
RELATIVE_ERROR_MAX = 0.35
#: Largest structured (systematic) relative force error e sqrt(rho) of a fitting model.
STRUCTURED_ERROR_MAX = 0.3
#: An estimate this many standard deviations below zero is physically inadmissible.
Z_ADMISSIBLE = 3.0

#: Parameters that must be >= 0 (friction) or > 0 (inertia), by base name.
_NON_NEGATIVE = ("coulomb", "sqrt", "viscous", "inertia")

ADVICE = ("the model does not explain this axis's force: configure the mechanism "
          "([model] mechanism), add terms ([model] parameters or terms), or run "
          "`torquewatch explain` on the recording to find what it leaves out; no break "
          "or wear alarm is given for this axis")


@dataclass(frozen=True, slots=True, kw_only=True)
class ModelCheck:
    """The model check of one axis (see the module doc).

    Attributes
    ----------
    axis : str
    fits : bool
        The model explains the axis's recorded force.
    relative_error : float
        Median relative force error of the batch fits [-].
    relative_error_max : float
        Largest relative force error of a batch fit [-].
    residual_autocorrelation : float
        Median lag-1 autocorrelation rho of the residuals [-].
    structured_error : float
        Median e sqrt(rho) [-].
    inadmissible : mapping
        {label: {"value", "std", "z"}} of the estimates below zero by more than
        Z_ADMISSIBLE standard deviations (medians over the fits).
    reasons : tuple of str
        Why the model does not fit (empty when it fits).
    n_fits : int

    Examples
    --------
    >>> c = check_model(["inertia_x", "coulomb_x", "viscous_x"], ["x"],
    ...                 theta=[[4.0, -2.0, 20.0]], std=[[0.1, 0.1, 0.5]],
    ...                 relative_error_axis=[[0.05]], inflation=[[1.2]])["x"]
    >>> c.fits, list(c.inadmissible), round(c.structured_error, 3)
    (False, ['coulomb_x'], 0.015)
    """

    axis: str
    fits: bool
    relative_error: float
    relative_error_max: float
    residual_autocorrelation: float
    structured_error: float
    inadmissible: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    reasons: tuple[str, ...] = ()
    n_fits: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "inadmissible", MappingProxyType(
            {k: MappingProxyType(dict(v)) for k, v in self.inadmissible.items()}))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict (with the thresholds and, when it does not fit, the advice)."""
        out: dict[str, object] = {
            "fits": self.fits,
            "relative_error": _finite(self.relative_error),
            "relative_error_max": _finite(self.relative_error_max),
            "residual_autocorrelation": _finite(self.residual_autocorrelation),
            "structured_error": _finite(self.structured_error),
            "inadmissible": {k: {kk: _finite(vv) for kk, vv in v.items()}
                             for k, v in self.inadmissible.items()},
            "n_fits": self.n_fits,
            "thresholds": {"relative_error": RELATIVE_ERROR_MAX,
                           "structured_error": STRUCTURED_ERROR_MAX,
                           "z_admissible": Z_ADMISSIBLE},
            "reasons": list(self.reasons),
        }
        if not self.fits:
            out["advice"] = ADVICE
        return out


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _base(label: str, axis: str) -> str:
    name = label.removesuffix("_" + axis)
    return name.removesuffix("_pos").removesuffix("_neg")


def check_model(
    labels: Sequence[str],
    axis_names: Sequence[str],
    *,
    theta: FloatArray | Sequence[Sequence[float]],
    std: FloatArray | Sequence[Sequence[float]],
    relative_error_axis: FloatArray | Sequence[Sequence[float]],
    inflation: FloatArray | Sequence[Sequence[float]],
) -> dict[str, ModelCheck]:
    """Check the model of every axis from its batch fits (see the module doc).

    Parameters
    ----------
    labels : sequence of str
        Parameter labels (``coulomb_x``), in theta order.
    axis_names : sequence of str
    theta, std : array_like, shape (n_fits, n_params)
        Batch estimates and their standard deviations, one row per fit (run).
    relative_error_axis : array_like, shape (n_fits, n_axes)
        ||f_i - Y_i theta|| / ||f_i|| per axis and fit.
    inflation : array_like, shape (n_fits, n_axes)
        Residual variance inflation (1 + rho) / (1 - rho) per axis and fit.

    Returns
    -------
    dict of str to ModelCheck
        By axis name.

    Raises
    ------
    ValueError
        Shapes that do not match the labels and axes.
    """
    labels, axes = tuple(labels), tuple(axis_names)
    theta = np.atleast_2d(np.asarray(theta, dtype=np.float64))
    std = np.atleast_2d(np.asarray(std, dtype=np.float64))
    rel = np.atleast_2d(np.asarray(relative_error_axis, dtype=np.float64))
    infl = np.atleast_2d(np.asarray(inflation, dtype=np.float64))
    n = theta.shape[0]
    for name, arr, width in (("theta", theta, len(labels)), ("std", std, len(labels)),
                             ("relative_error_axis", rel, len(axes)),
                             ("inflation", infl, len(axes))):
        if arr.shape != (n, width):
            msg = f"{name} must have shape ({n}, {width}), got {arr.shape}"
            raise ValueError(msg)
    if n == 0:
        msg = "check_model needs at least one fit"
        raise ValueError(msg)
    rho = np.clip((infl - 1.0) / (infl + 1.0), 0.0, 1.0)
    structured = rel * np.sqrt(rho)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(std > 0, theta / std, np.sign(theta) * np.inf)
    out: dict[str, ModelCheck] = {}
    for i, axis in enumerate(axes):
        e = float(np.median(rel[:, i]))
        s = float(np.median(structured[:, i]))
        reasons = []
        if e > RELATIVE_ERROR_MAX:
            reasons.append(f"relative force error {e:.3f} > {RELATIVE_ERROR_MAX:g}")
        if s > STRUCTURED_ERROR_MAX:
            reasons.append(f"structured force error {s:.3f} > {STRUCTURED_ERROR_MAX:g} "
                           f"(residual lag-1 autocorrelation {float(np.median(rho[:, i])):.2f})")
        bad: dict[str, dict[str, float]] = {}
        for j, label in enumerate(labels):
            if not label.endswith("_" + axis) or _base(label, axis) not in _NON_NEGATIVE:
                continue
            zj = float(np.median(z[:, j]))
            if zj < -Z_ADMISSIBLE:
                bad[label] = {"value": float(np.median(theta[:, j])),
                              "std": float(np.median(std[:, j])), "z": zj}
        if bad:
            reasons.append("physically inadmissible estimates: " + ", ".join(
                f"{k} = {v['value']:.3g} ({v['z']:.1f} std below 0)" for k, v in bad.items()))
        out[axis] = ModelCheck(
            axis=axis, fits=not reasons, relative_error=e,
            relative_error_max=float(np.max(rel[:, i])),
            residual_autocorrelation=float(np.median(rho[:, i])), structured_error=s,
            inadmissible=bad, reasons=tuple(reasons), n_fits=n)
    return out


def check_runs(runs: Sequence[object]) -> dict[str, ModelCheck]:
    """:func:`check_model` on the batch fits of :class:`api.runs.RunEstimates`.

    Examples
    --------
    See :func:`check_model`.
    """
    first = runs[0]
    return check_model(
        first.labels, first.axis_names,
        theta=np.stack([r.theta for r in runs]), std=np.stack([r.std for r in runs]),
        relative_error_axis=np.stack([r.relative_error_axis for r in runs]),
        inflation=np.stack([r.inflation for r in runs]),
    )


__all__ = [
    "ADVICE",
    "RELATIVE_ERROR_MAX",
    "STRUCTURED_ERROR_MAX",
    "Z_ADMISSIBLE",
    "ModelCheck",
    "check_model",
    "check_runs",
]
