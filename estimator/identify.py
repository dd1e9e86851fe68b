"""Offline identification of recordings: f = Y(q, dq, ddq) theta by least squares.

Whatever controller made a recording (PD, the adaptive controller, a vendor's
cascade), the inverse dynamics of the model hold sample by sample,

    f_k = Y(q_k, dq_k, ddq_k) theta + e_k,

so theta follows from the recorded positions and forces by least squares on the
inverse-dynamics model (IDIM-LS, Gautier; Janot, Gautier, Brunot 2019 for EMPS). Y is
the regressor of a :class:`RegressorSpec`: by default every column of a
:class:`~estimator.regressor.ModelStructure` (same labels as the adaptive estimator,
``inertia_x``, ``coulomb_y``, ...), or a subset of them, plus extra columns from
:mod:`estimator.terms` (``offset_x``, ...).

Data preparation (:class:`FilterSettings`), the IDIM-LS recipe:

1. Position filter: q_f = zero-phase 4th-order Butterworth low-pass of q (forward and
   backward, ``sosfiltfilt``). Default cutoff f_c = 1 / (10 dt): 100 Hz at 1 kHz,
   the EMPS reference choice; it must be well above the closed-loop bandwidth of
   the motion (Gautier's rule: 5 to 10 times) and at most 1 / (10 dt), since central
   differences lose 6.5 % of gain at that frequency (finer requests are refused).
2. dq and ddq by central differences of q_f: dq_k = (q_{k+1} - q_{k-1}) / (2 dt),
   and the same again for ddq. Only the filtered position is differentiated.
3. Y_k = Y(q_f, dq, ddq) at the full rate.
4. Parallel filter and decimation: f and every column of Y go through the same
   linear-phase FIR low-pass (Hamming window, 20 D + 1 taps, cutoff 0.8 of the
   decimated Nyquist rate 1 / (2 D dt)), evaluated at every D-th sample only
   (default D = 10). Filtering both sides of f = Y theta alike keeps the equation
   exact while removing the noise above the motion's band, so no noisy double
   differentiation reaches the fit; decimation then keeps the fit's samples close to
   independent.
5. The first and last c + 2 + m_edge samples are not used (c = 10 D, the FIR half
   length; m_edge = samples for the Butterworth's slowest pole to fall by 10^3),
   where the filters have no data to average over.
6. Rests: a fitted sample whose FIR window is more than REST_FRACTION slower than
   ``rest_speed`` (default 3 v_eps) is left out of its axis's fit (its rows of Y and
   f are zero, and the axis counts only its moving samples, n_i): friction at rest is
   set-valued, so the force a controller holds in a dwell is no function of the state.

Estimates (all three from the same prepared samples, in one pass):

* batch least squares over the whole run (:class:`IdentificationResult`):
  theta = (sum Y^T Y)^-1 sum Y^T f, with covariance
  Cov = R^-1 (sum_i kappa_i sigma_i^2 R_i) R^-1, where R = sum Y^T Y, R_i its part
  from axis i's rows, sigma_i^2 = RSS_i / (n_i - p_i) the residual variance of axis i
  (p_i parameters act on it) and kappa_i = (1 + rho_i) / (1 - rho_i) an inflation
  for the lag-1 autocorrelation rho_i of axis i's residuals (clipped to [0, 0.99]):
  model error leaves slow, correlated residuals that carry fewer independent
  samples than n, and this AR(1) correction is the standard effective-sample-size
  factor. For one axis with white residuals it is sigma^2 (Y^T Y)^-1. The relative
  force error is ||f - Y theta|| / ||f|| on the filtered, decimated samples (the
  published IDIM-LS figure of merit);
* windowed estimates (:class:`WindowedResult`): the same per window of ``window``
  seconds, for the monitor;
* recursive least squares with exponential forgetting (:class:`TrajectoryResult`):
  R_k = a R_{k-1} + Y_k^T Y_k, r_k = a r_{k-1} + Y_k^T f_k, a = exp(-D dt / tau),
  theta_hat_k = R_k^-1 r_k. R and r are first-order linear filters over the sample
  axis (``scipy.signal.lfilter``, no loop over samples) whose state is carried from
  chunk to chunk; the solve runs only at the output times (every
  ``output_period``). The covariance is the batch one with exponentially weighted
  sums, times sum a^2j / sum a^j (1 / (1 + a) once the window is full), with the
  effective sample count n_eff = (sum a^j)^2 / sum a^2j in the degrees of freedom.

The excitation of each parameter (:mod:`estimator.excitation`) is reported with
every estimate; its reference mean square is ``excitation_reference`` when given
(pass a healthy baseline run's ``column_mean_square`` to compare runs of a history),
else the column mean square of the record up to that time.

Long recordings: :class:`IdentificationStream` takes the record in chunks of any size
and keeps only a tail of raw samples (the filters' overlap), partial window sums and
the recursion state, so memory does not grow with the record; the result equals the
one-piece computation to round-off (the FIR has finite support and the Butterworth's
overlap is sized for its slowest pole to decay below 1e-16).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import cast

import numpy as np
import numpy.typing as npt
from scipy.signal import lfilter

from . import _filters
from ._types import FloatArray
from ._validate import as_array
from .excitation import excitation_from_information
from .regressor import ModelStructure
from .terms import Term, revolute_unit

# Units of the merged model's parameters on a prismatic axis (revolute: revolute_unit).
_AXIS_PARAM_UNITS = {
    "inertia": "kg",
    "coulomb": "N",
    "sqrt": "N (s/m)^0.5",
    "viscous": "N s/m",
    "periodic_sin": "N",
    "periodic_cos": "N",
}
_MECHANISM_PARAM_UNITS = {
    "link_inertia_1": "kg m^2",
    "link_inertia_2": "kg m^2",
    "link_coupling": "kg m^2",
    "link_gravity_1": "N m",
    "link_gravity_2": "N m",
    "rotor_inertia_2": "kg m^2",
}
AXIS_UNITS: tuple[str, ...] = ("m", "rad")

# Relative ridge on the normalized normal equations (unit diagonal): negligible for
# any usable fit, it keeps a rank-deficient window from a singular solve.
_RIDGE = 1e-12
# Largest lag-1 residual autocorrelation used in the variance inflation.
_RHO_MAX = 0.99
# Decay of the Butterworth's slowest mode over the record-edge margin and over the
# chunk overlap.
_EDGE_TOLERANCE = 1e-3
_OVERLAP_TOLERANCE = 1e-16
# Relative tolerance on the sampling period of t.
_RTOL_DT = 0.01
_DEFAULT_CHUNK = 2**17


# -- settings ------------------------------------------------------------------------
#: Default rest speed, in the model's smooth-sign widths v_eps (FilterSettings.rest_speed).
REST_SPEED_FACTOR = 3.0
#: A fitted sample is at rest when more than this share of its FIR window is slower
#: (50 ms of the 0.2-s window at 1 kHz: a reversal passes the slow band in a few ms and
#: stays; 5 % left out 38 % of a multi-sine's samples around slow reversals, measured).
REST_FRACTION = 0.25


@dataclass(frozen=True, slots=True, kw_only=True)
class FilterSettings:
    """How velocity and acceleration are derived and how f and Y are filtered.

    Parameters
    ----------
    cutoff : float or None
        Cutoff of the zero-phase Butterworth position filter [Hz]; None: 1 / (10 dt)
        (100 Hz at 1 kHz). At most 1 / (10 dt).
    order : int
        Order of the Butterworth filter (applied forward and backward), default 4.
    decimation : int
        D: the fit uses every D-th sample after the parallel filter, default 10.
    parallel_cutoff : float
        Cutoff of the parallel FIR as a fraction of the decimated Nyquist rate
        1 / (2 D dt), in (0, 1]; default 0.8 (scipy.signal.decimate's IIR choice).
    zero_order_hold : bool
        The recorded force is a command held constant over the following sample
        (a digital drive's zero-order hold), so it acts half a sample later than
        it is logged; True aligns it with the motion by using (f_{k-1} + f_k) / 2.
        Default False (the published IDIM-LS recipe). Without it, a viscous
        estimate is biased by about -M (dt / 2) w^2 at motion frequency w.
    rest_speed : float or None
        An axis's fitted sample is left out of that axis's fit when more than
        REST_FRACTION (25 %) of its FIR window moves slower than this [m/s or rad/s]:
        at rest friction is set-valued (any force up to the breakaway level holds
        the axis), so no function of the state predicts the force there, and the
        dwells of point-to-point motion would dominate the residual. None (default):
        REST_SPEED_FACTOR (3) times the model's smooth-sign width v_eps, where its sign
        has reached 0.995; 0: every sample is fitted. ``explain`` uses the same rest
        speed, with a stricter share (5 %).

    Examples
    --------
    >>> s = FilterSettings()
    >>> s.position_cutoff(0.001), s.output_period(0.001)
    (100.0, 0.01)
    >>> round(s.edge_margin(0.001), 3)    # [s] left out at each end of a record
    0.134
    """

    cutoff: float | None = None
    order: int = 4
    decimation: int = 10
    parallel_cutoff: float = 0.8
    zero_order_hold: bool = False
    rest_speed: float | None = None

    def __post_init__(self) -> None:
        if self.cutoff is not None and not (math.isfinite(self.cutoff) and self.cutoff > 0):
            msg = f"cutoff must be > 0 [Hz] or None, got {self.cutoff!r}"
            raise ValueError(msg)
        if (
            isinstance(self.order, bool)
            or not isinstance(self.order, int)
            or not (1 <= self.order <= 8)
        ):
            msg = f"order must be an integer in 1..8, got {self.order!r}"
            raise ValueError(msg)
        if (
            isinstance(self.decimation, bool)
            or not isinstance(self.decimation, int)
            or (self.decimation < 1)
        ):
            msg = f"decimation must be an integer >= 1, got {self.decimation!r}"
            raise ValueError(msg)
        if not (0.0 < self.parallel_cutoff <= 1.0):
            msg = (
                "parallel_cutoff must be in (0, 1] (fraction of the decimated Nyquist "
                f"rate), got {self.parallel_cutoff!r}"
            )
            raise ValueError(msg)
        if not isinstance(self.zero_order_hold, bool):
            msg = f"zero_order_hold must be a bool, got {self.zero_order_hold!r}"
            raise TypeError(msg)
        r = self.rest_speed
        if r is not None and (isinstance(r, bool) or not isinstance(r, int | float)
                              or not (math.isfinite(r) and r >= 0)):
            msg = f"rest_speed must be >= 0 [m/s or rad/s] or None, got {r!r}"
            raise ValueError(msg)

    def rest_speed_for(self, v_eps: float) -> float:
        """The rest speed [m/s or rad/s] for a model of smooth-sign width `v_eps`.

        >>> FilterSettings().rest_speed_for(1e-3), FilterSettings(rest_speed=0).rest_speed_for(1e-3)
        (0.003, 0.0)
        """
        return float(REST_SPEED_FACTOR * v_eps if self.rest_speed is None else self.rest_speed)

    def position_cutoff(self, dt: float) -> float:
        """The Butterworth cutoff [Hz] used at sampling period `dt` [s]; refuses a
        sampling period too coarse for it."""
        _check_dt(dt)
        cutoff = 1.0 / (_filters.SAMPLES_PER_PERIOD * dt) if self.cutoff is None else self.cutoff
        _filters.require_sampling(dt, cutoff, name="t")
        return float(cutoff)

    def output_period(self, dt: float) -> float:
        """Sampling period of the fitted samples, D dt [s]."""
        return float(self.decimation * dt)

    def edge_samples(self, dt: float) -> int:
        """Raw samples left out at each end of a record."""
        sos = _filters.position_sos(self.position_cutoff(dt), self.order, dt)
        return (
            _filters.fir_half_length(self.decimation)
            + 2
            + _filters.settle_length(sos, _EDGE_TOLERANCE)
        )

    def edge_margin(self, dt: float) -> float:
        """Time left out at each end of a record [s]."""
        return float(self.edge_samples(dt) * dt)


def _check_dt(dt: float) -> None:
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        msg = f"dt must be > 0 [s], got {dt!r}"
        raise ValueError(msg)


def _param_unit(name: str, axis_unit: str) -> str:
    base = name.removesuffix("_pos").removesuffix("_neg")
    unit = _AXIS_PARAM_UNITS[base]
    return unit if axis_unit == "m" else revolute_unit(unit)


@dataclass(frozen=True, eq=False, kw_only=True)
class RegressorSpec:
    """Which regressor columns the identification fits.

    Parameters
    ----------
    structure : ModelStructure
        The merged model (axes, spatial frequency, v_eps, direction dependence).
    labels : tuple of str, optional
        Subset of ``structure.param_labels`` to fit, in any order (kept in the
        structure's order); None: all of them.
    terms : tuple of Term
        Extra columns from :mod:`estimator.terms`, appended after the structure's.
    axis_units : tuple of str, optional
        ``"m"`` or ``"rad"`` per axis (sets the parameter units); None: ``"m"`` for a
        cartesian mechanism, ``"rad"`` for the two-link arm.

    Examples
    --------
    >>> from estimator.terms import OFFSET
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
    >>> spec = RegressorSpec(structure=s, labels=("inertia_x", "viscous_x", "coulomb_x"),
    ...                      terms=(OFFSET,))
    >>> spec.param_labels
    ('inertia_x', 'coulomb_x', 'viscous_x', 'offset_x')
    >>> spec.param_units
    ('kg', 'N', 'N s/m', 'N')
    """

    structure: ModelStructure
    labels: tuple[str, ...] | None = None
    terms: tuple[Term, ...] = ()
    axis_units: tuple[str, ...] | None = None
    param_labels: tuple[str, ...] = field(init=False)
    param_units: tuple[str, ...] = field(init=False)
    axis_columns: tuple[FloatArray, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s = self.structure
        if not isinstance(s, ModelStructure):
            msg = f"structure must be a ModelStructure, got {type(s).__name__}"
            raise TypeError(msg)
        if self.labels is None:
            index = np.arange(s.n_params)
        else:
            labels = (self.labels,) if isinstance(self.labels, str) else tuple(self.labels)
            unknown = [x for x in labels if x not in s.param_labels]
            if unknown:
                msg = f"labels {unknown} are not in the model; it has {s.param_labels}"
                raise ValueError(msg)
            if len(set(labels)) != len(labels):
                msg = f"labels must be unique, got {labels}"
                raise ValueError(msg)
            if not labels and not self.terms:
                msg = "labels selects no column and no terms are given: nothing to fit"
                raise ValueError(msg)
            index = np.array(sorted(s.param_labels.index(x) for x in labels), dtype=np.intp)
        terms = tuple(self.terms)
        for term in terms:
            if not isinstance(term, Term):
                msg = f"terms must be Term objects (estimator.terms), got {type(term).__name__}"
                raise TypeError(msg)
        if self.axis_units is None:
            units = ("rad",) * s.n_dof if s.mechanism == "two_link_arm" else ("m",) * s.n_dof
        else:
            units = tuple(self.axis_units)
        if len(units) != s.n_dof or any(u not in AXIS_UNITS for u in units):
            msg = (
                f"axis_units must be one of {AXIS_UNITS} per axis ({s.n_dof}), "
                f"got {self.axis_units!r}"
            )
            raise ValueError(msg)
        unit_of = dict(zip(s.axis_names, units, strict=True))
        labels_out = [s.param_labels[i] for i in index]
        units_out = [
            _MECHANISM_PARAM_UNITS[s.param_names[i]]
            if s.param_axes[i] is None
            else _param_unit(s.param_names[i], unit_of[s.param_axes[i]])
            for i in index
        ]
        for term in terms:
            labels_out += term.labels(s.axis_names)
            units_out += term.units(s.axis_names, units)
        if len(set(labels_out)) != len(labels_out):
            dup = sorted({x for x in labels_out if labels_out.count(x) > 1})
            msg = (
                f"parameter labels must be unique; {dup} appear twice "
                "(a term named like a model parameter?)"
            )
            raise ValueError(msg)
        object.__setattr__(
            self, "labels", None if self.labels is None else tuple(labels_out[: len(index)])
        )
        object.__setattr__(self, "terms", terms)
        object.__setattr__(self, "axis_units", units)
        object.__setattr__(self, "param_labels", tuple(labels_out))
        object.__setattr__(self, "param_units", tuple(units_out))
        object.__setattr__(self, "_index", index)
        # Which columns can be nonzero on which axis: probe random states (seeded,
        # deterministic); the filters then skip the structural zeros.
        rng = np.random.default_rng(0)
        shape = (16, s.n_dof)
        probe = self.columns(
            rng.uniform(-1.0, 1.0, shape), rng.uniform(-0.5, 0.5, shape), rng.normal(size=shape)
        )
        active = np.any(probe != 0.0, axis=0)
        cols = []
        for i in range(s.n_dof):
            c = np.flatnonzero(active[i])
            c.setflags(write=False)
            cols.append(c)
        object.__setattr__(self, "axis_columns", tuple(cols))

    @property
    def axis_names(self) -> tuple[str, ...]:
        """Axis names of the structure."""
        return self.structure.axis_names

    @property
    def n_dof(self) -> int:
        """Number of axes."""
        return self.structure.n_dof

    @property
    def n_params(self) -> int:
        """Number of fitted parameters."""
        return len(self.param_labels)

    def columns(self, q: FloatArray, dq: FloatArray, ddq: FloatArray) -> FloatArray:
        """Regressor Y, shape (..., n_dof, n_params), for q, dq, ddq (..., n_dof).

        Y @ theta is the inverse-dynamics force [N or N m] of the fitted model.
        """
        y = self.structure.regressor(q, dq, dq, ddq)[..., self._index]
        if not self.terms:
            return y
        extra = [t.columns(q, dq, ddq, self.structure.axis_names) for t in self.terms]
        return np.concatenate([y, *extra], axis=-1)

    def theta_to_dict(self, theta: FloatArray) -> dict[str, float]:
        """theta (n_params,) as {label: value}."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self.n_params,):
            msg = f"theta must have shape ({self.n_params},), got {theta.shape}"
            raise ValueError(msg)
        return {k: float(v) for k, v in zip(self.param_labels, theta, strict=True)}


def _as_spec(spec: RegressorSpec | ModelStructure) -> RegressorSpec:
    if isinstance(spec, RegressorSpec):
        return spec
    if isinstance(spec, ModelStructure):
        return RegressorSpec(structure=spec)
    msg = f"spec must be a RegressorSpec or a ModelStructure, got {type(spec).__name__}"
    raise TypeError(msg)


# -- results -------------------------------------------------------------------------
def _own(obj: object, name: str, shape: tuple[int, ...], dtype: type = np.float64) -> None:
    arr = np.array(getattr(obj, name), dtype=dtype)
    if arr.shape != shape:
        msg = f"{name} must have shape {shape}, got {arr.shape}"
        raise ValueError(msg)
    arr.setflags(write=False)
    object.__setattr__(obj, name, arr)


def _check_labels(labels: tuple[str, ...], units: tuple[str, ...]) -> int:
    if len(units) != len(labels):
        msg = f"units must have one entry per label ({len(labels)}), got {len(units)}"
        raise ValueError(msg)
    return len(labels)


@dataclass(frozen=True, eq=False, kw_only=True)
class IdentificationResult:
    """Batch least-squares estimate of one run (or one stretch of it).

    Attributes
    ----------
    labels, units : tuple of str
        Parameter labels (``inertia_x``, ``offset_y``, ...) and units, in theta order.
    axis_names : tuple of str
    theta : ndarray, shape (n_params,)
        Estimate, in ``units``.
    covariance : ndarray, shape (n_params, n_params)
        Parameter covariance (inflated for residual autocorrelation); rows and
        columns of a parameter with an all-zero column hold inf on the diagonal.
    residual_rms : ndarray, shape (n_dof,)
        RMS of f - Y theta per axis [N or N m] on the filtered, decimated samples.
    relative_error : float
        ||f - Y theta|| / ||f|| over all axes.
    relative_error_axis : ndarray, shape (n_dof,)
    excitation : ndarray, shape (n_params,)
        Excitation of each parameter in [0, 1] (estimator.excitation).
    column_mean_square : ndarray, shape (n_params,)
        Mean square of each regressor column (a reference for later excitations).
    inflation : ndarray, shape (n_dof,)
        Variance inflation (1 + rho) / (1 - rho) applied per axis.
    n_samples : int
        Decimated samples used.
    t_start, t_end : float
        Time of the first and last sample used [s], in the recording's time base.
    dt : float
        Sampling period of the recording [s].
    filters : FilterSettings
        Settings used, with the resolved cutoff [Hz].

    Examples
    --------
    >>> import numpy as np
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
    >>> t = np.arange(0.0, 10.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    >>> dq = np.gradient(q, t, axis=0)
    >>> f = s.regressor(q, dq, dq, np.gradient(dq, t, axis=0)) @ np.array([4.0, 5.0, 0.0, 20.0])
    >>> f = f + np.random.default_rng(0).normal(0.0, 0.2, f.shape)
    >>> res = identify(t, q, f, s)
    >>> res.labels, res.units[-1], res.std.shape
    (('inertia_x', 'coulomb_x', 'sqrt_x', 'viscous_x'), 'N s/m', (4,))
    >>> round(res.to_dict()["viscous_x"]), res.filters.cutoff
    (20, 100.0)
    """

    labels: tuple[str, ...]
    units: tuple[str, ...]
    axis_names: tuple[str, ...]
    theta: FloatArray
    covariance: FloatArray
    residual_rms: FloatArray
    relative_error: float
    relative_error_axis: FloatArray
    excitation: FloatArray
    column_mean_square: FloatArray
    inflation: FloatArray
    n_samples: int
    t_start: float
    t_end: float
    dt: float
    filters: FilterSettings

    def __post_init__(self) -> None:
        p = _check_labels(self.labels, self.units)
        n_dof = len(self.axis_names)
        for name in ("theta", "excitation", "column_mean_square"):
            _own(self, name, (p,))
        _own(self, "covariance", (p, p))
        for name in ("residual_rms", "relative_error_axis", "inflation"):
            _own(self, name, (n_dof,))

    @property
    def std(self) -> FloatArray:
        """Standard deviation of each parameter, shape (n_params,)."""
        return np.sqrt(np.diagonal(self.covariance))

    def to_dict(self) -> dict[str, float]:
        """theta as {label: value}."""
        return {k: float(v) for k, v in zip(self.labels, self.theta, strict=True)}


@dataclass(frozen=True, eq=False, kw_only=True)
class WindowedResult:
    """One batch estimate per window of a long run.

    Attributes
    ----------
    t_start, t_end : ndarray, shape (n_windows,)
        Time of the first and last sample of each window [s].
    theta : ndarray, shape (n_windows, n_params)
    covariance : ndarray, shape (n_windows, n_params, n_params)
    residual_rms : ndarray, shape (n_windows, n_dof)
    relative_error : ndarray, shape (n_windows,)
    excitation : ndarray, shape (n_windows, n_params)
    n_samples : ndarray of int, shape (n_windows,)
    window : float
        Nominal window length T [s] (see :func:`identify_windows` for an example):
        window j holds the samples with
        t0 + j T <= t < t0 + (j + 1) T (t0 the record's first time); a window with
        less than half of its samples (the first and last, after the filters' edge
        margins) is dropped.
    """

    labels: tuple[str, ...]
    units: tuple[str, ...]
    axis_names: tuple[str, ...]
    t_start: FloatArray
    t_end: FloatArray
    theta: FloatArray
    covariance: FloatArray
    residual_rms: FloatArray
    relative_error: FloatArray
    excitation: FloatArray
    n_samples: npt.NDArray[np.int64]
    window: float
    filters: FilterSettings

    def __post_init__(self) -> None:
        p = _check_labels(self.labels, self.units)
        n = np.shape(self.t_start)[0] if np.ndim(self.t_start) == 1 else -1
        if n < 0:
            msg = f"t_start must have shape (n_windows,), got {np.shape(self.t_start)}"
            raise ValueError(msg)
        _own(self, "t_start", (n,))
        _own(self, "t_end", (n,))
        _own(self, "theta", (n, p))
        _own(self, "covariance", (n, p, p))
        _own(self, "residual_rms", (n, len(self.axis_names)))
        _own(self, "relative_error", (n,))
        _own(self, "excitation", (n, p))
        _own(self, "n_samples", (n,), np.int64)

    @property
    def n_windows(self) -> int:
        """Number of windows."""
        return int(self.t_start.shape[0])

    @property
    def t(self) -> FloatArray:
        """Centre time of each window [s], shape (n_windows,)."""
        return 0.5 * (self.t_start + self.t_end)

    @property
    def std(self) -> FloatArray:
        """Standard deviations, shape (n_windows, n_params)."""
        return np.sqrt(np.diagonal(self.covariance, axis1=-2, axis2=-1))


@dataclass(frozen=True, eq=False, kw_only=True)
class TrajectoryResult:
    """Recursive least-squares parameter trajectory theta_hat(t).

    Attributes
    ----------
    t : ndarray, shape (n_out,)
        Output times [s].
    theta_hat : ndarray, shape (n_out, n_params)
    variance : ndarray, shape (n_out, n_params)
        Diagonal of the covariance (inf while fewer samples than parameters count).
    excitation : ndarray, shape (n_out, n_params)
    relative_error : ndarray, shape (n_out,)
        Exponentially weighted ||f - Y theta_hat|| / ||f||.
    forgetting_time : float
        tau of the exponential forgetting [s].
    output_period : float
        Spacing of the output times [s].

    See :func:`track` for an example.
    """

    labels: tuple[str, ...]
    units: tuple[str, ...]
    axis_names: tuple[str, ...]
    t: FloatArray
    theta_hat: FloatArray
    variance: FloatArray
    excitation: FloatArray
    relative_error: FloatArray
    forgetting_time: float
    output_period: float
    filters: FilterSettings

    def __post_init__(self) -> None:
        p = _check_labels(self.labels, self.units)
        if np.ndim(self.t) != 1:
            msg = f"t must have shape (n_out,), got {np.shape(self.t)}"
            raise ValueError(msg)
        n = np.shape(self.t)[0]
        _own(self, "t", (n,))
        _own(self, "theta_hat", (n, p))
        _own(self, "variance", (n, p))
        _own(self, "excitation", (n, p))
        _own(self, "relative_error", (n,))


@dataclass(frozen=True, slots=True, kw_only=True)
class RunIdentification:
    """Everything identified from one run: batch, windows (optional), trajectory
    (optional); see :func:`identify_run` for an example."""

    batch: IdentificationResult
    windows: WindowedResult | None
    trajectory: TrajectoryResult | None


@dataclass(frozen=True, eq=False, kw_only=True)
class RegressionData:
    """The prepared (filtered, decimated) samples a fit uses.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times [s].
    y : ndarray, shape (n, n_dof, n_params)
        Filtered regressor.
    f : ndarray, shape (n, n_dof)
        Filtered force [N or N m].
    moving : ndarray of bool, shape (n, n_dof)
        Where the axis moves (:attr:`FilterSettings.rest_speed`); elsewhere its rows
        of y and f are zero, left out of its fit.

    See :func:`regression_data` for an example.
    """

    labels: tuple[str, ...]
    t: FloatArray
    y: FloatArray
    f: FloatArray
    moving: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.y)[0]
        _own(self, "t", (n,))
        _own(self, "y", (n, *np.shape(self.y)[1:]))
        _own(self, "f", (n, np.shape(self.y)[1]))
        _own(self, "moving", (n, np.shape(self.y)[1]), dtype=bool)


# -- sufficient statistics -----------------------------------------------------------
class _Layout:
    """Packed layout of the per-sample statistics (structural zeros left out).

    Per axis i with active columns A_i (p_i of them) a row of Z holds
    [R_i = x x^T (p_i^2) | r_i = x f (p_i) | F_i = f^2 | Q_i = x x_prev^T (p_i^2) |
    H_i = x f_prev + x_prev f (p_i) | G_i = f f_prev | m_i], x = Y_k[i, A_i], f = f_k[i],
    m_i = 1 where axis i moves (FilterSettings.rest_speed), else 0 with x = f = 0: the
    axis's own count of fitted samples.
    """

    def __init__(self, spec: RegressorSpec) -> None:
        self.p = spec.n_params
        self.cols = spec.axis_columns
        self.x_slices = []
        self.blocks = []
        xo = zo = 0
        for c in self.cols:
            k = len(c)
            self.x_slices.append(slice(xo, xo + k))
            xo += k
            sizes = (k * k, k, 1, k * k, k, 1, 1)
            offs = np.cumsum((zo, *sizes))
            self.blocks.append(
                tuple(slice(int(a), int(b)) for a, b in zip(offs[:-1], offs[1:], strict=True))
            )
            zo = int(offs[-1])
        self.n_x = xo
        self.width = zo

    def rows(
        self, x: FloatArray, x_prev: FloatArray, lag_valid: FloatArray, moving: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Z (n, width) and the per-sample column squares (n, p) from packed samples.

        x, x_prev : (n, n_x + n_dof) packed [Y columns per axis | f per axis], zero on
        an axis at rest; lag_valid : (n,) 1 where x_prev is a real previous sample,
        else 0; moving : (n, n_dof) 1 where the axis moves, else 0.
        """
        n = x.shape[0]
        z = np.empty((n, self.width))
        diag = np.zeros((n, self.p))
        for i, (c, xs, blk) in enumerate(zip(self.cols, self.x_slices, self.blocks, strict=True)):
            k = len(c)
            xi, fi = x[:, xs], x[:, self.n_x + i]
            xp, fp = x_prev[:, xs] * lag_valid[:, None], x_prev[:, self.n_x + i] * lag_valid
            z[:, blk[0]] = (xi[:, :, None] * xi[:, None, :]).reshape(n, k * k)
            z[:, blk[1]] = xi * fi[:, None]
            z[:, blk[2]] = (fi * fi)[:, None]
            z[:, blk[3]] = (xi[:, :, None] * xp[:, None, :]).reshape(n, k * k)
            z[:, blk[4]] = xi * fp[:, None] + xp * fi[:, None]
            z[:, blk[5]] = (fi * fp)[:, None]
            z[:, blk[6]] = moving[:, i : i + 1]
            diag[:, c] += xi * xi
        return z, diag

    def information(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """R (..., p, p) and r (..., p) from statistics s (..., width)."""
        lead = s.shape[:-1]
        r_mat = np.zeros((*lead, self.p, self.p))
        r_vec = np.zeros((*lead, self.p))
        for c, blk in zip(self.cols, self.blocks, strict=True):
            k = len(c)
            r_mat[..., c[:, None], c[None, :]] += s[..., blk[0]].reshape(*lead, k, k)
            r_vec[..., c] += s[..., blk[1]]
        return r_mat, r_vec

    def estimate(
        self, s: FloatArray, w: FloatArray, w2: FloatArray, *, full: bool
    ) -> dict[str, FloatArray]:
        """Estimates from statistics s (..., width) with weight sums W, sum a^2j (...).

        An axis's own weight is its m_i sum (its samples at rest left out); its sum of
        squared weights is taken as W2 in the same proportion.

        Returns theta (..., p), cov (..., p, p) or var (..., p), rms, rel_axis
        (..., n_dof), rel (...), inflation (..., n_dof), r_mat (..., p, p).
        """
        r_mat, r_vec = self.information(s)
        theta, r_inv, present = _normal_solve(r_mat, r_vec)
        n_eff = w * w / w2
        b = np.zeros_like(r_mat)
        rss_all = np.zeros(s.shape[:-1])
        f2_all = np.zeros(s.shape[:-1])
        rms, rel_axis, infl = [], [], []
        bad = np.zeros((*s.shape[:-1], self.p), dtype=bool)
        for c, blk in zip(self.cols, self.blocks, strict=True):
            k = len(c)
            lead = s.shape[:-1]
            ri = s[..., blk[0]].reshape(*lead, k, k)
            qi = s[..., blk[3]].reshape(*lead, k, k)
            th = theta[..., c]
            f2 = s[..., blk[2]][..., 0]
            rss = f2 - 2.0 * np.einsum("...j,...j->...", th, s[..., blk[1]])
            rss = np.maximum(rss + np.einsum("...j,...jk,...k->...", th, ri, th), 0.0)
            lag = s[..., blk[5]][..., 0] - np.einsum("...j,...j->...", th, s[..., blk[4]])
            lag = lag + np.einsum("...j,...jk,...k->...", th, qi, th)
            rho = np.clip(lag / np.where(rss > 0, rss, 1.0), 0.0, _RHO_MAX)
            kappa = (1.0 + rho) / (1.0 - rho)
            w_i = s[..., blk[6]][..., 0]
            n_eff_i = n_eff * w_i / w
            enough = n_eff_i > k
            dof = np.where(enough, w_i * (1.0 - k / np.where(enough, n_eff_i, 2.0 * k)), 1.0)
            sigma2 = rss / dof
            b[..., c[:, None], c[None, :]] += (kappa * sigma2)[..., None, None] * ri
            bad[..., c] |= ~enough[..., None]
            rss_all = rss_all + rss
            f2_all = f2_all + f2
            rms.append(np.sqrt(rss / np.where(w_i > 0, w_i, 1.0)))
            rel_axis.append(np.sqrt(rss / np.where(f2 > 0, f2, 1.0)) * (f2 > 0))
            infl.append(kappa)
        scale = (w2 / w)[..., None, None]
        r_inv_b = r_inv @ b
        bad |= ~present
        out = {
            "theta": theta,
            "rms": np.stack(rms, axis=-1),
            "rel_axis": np.stack(rel_axis, axis=-1),
            "rel": np.sqrt(rss_all / np.where(f2_all > 0, f2_all, 1.0)) * (f2_all > 0),
            "inflation": np.stack(infl, axis=-1),
            "r_mat": r_mat,
        }
        if full:
            cov = scale * (r_inv_b @ np.swapaxes(r_inv, -1, -2))
            cov = np.where(bad[..., :, None] | bad[..., None, :], 0.0, cov)
            idx = np.arange(self.p)
            cov[..., idx, idx] = np.where(bad, np.inf, cov[..., idx, idx])
            out["cov"] = cov
        else:
            # only the diagonal of R^-1 B R^-T
            var = scale[..., 0] * np.sum(r_inv_b * r_inv, axis=-1)
            out["var"] = np.where(bad, np.inf, var)
        return out


#: A column whose diag(R) is below this fraction of the largest is numerically absent.
_ABSENT_RELATIVE = 1e-24
#: ... or below this absolute value [unit^2 of the column].
_ABSENT_FLOOR = 1e-150


def _normal_solve(
    r_mat: FloatArray, r_vec: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """theta = R^-1 r, R^-1 and the mask of present columns, on the unit-diagonal scale.

    C = D R D with D = diag(R)^-1/2 (plus a 1e-12 ridge); a column that is all zero
    gets theta = 0, and so does a column numerically absent: its diag below 1e-24 of the
    largest one (a motion fading out before a stop leaves columns of 1e-12 of their
    size, whose 1 / sqrt(diag) scaling would overflow R^-1) or below 1e-150 (then D^2
    times the ridge's 1e12 stays far from overflow).
    """
    diag = np.diagonal(r_mat, axis1=-2, axis2=-1)
    floor = np.maximum(_ABSENT_RELATIVE * diag.max(axis=-1, keepdims=True), _ABSENT_FLOOR)
    present = diag > floor
    scale = np.where(present, 1.0 / np.sqrt(np.where(present, diag, 1.0)), 0.0)
    p = r_mat.shape[-1]
    eye = np.eye(p)
    c = r_mat * scale[..., :, None] * scale[..., None, :]
    c = c + _RIDGE * eye + np.where(present, 0.0, 1.0)[..., None, :] * eye
    c_inv = np.linalg.solve(c, np.broadcast_to(eye, c.shape))
    r_inv = c_inv * scale[..., :, None] * scale[..., None, :]
    theta = np.einsum("...ij,...j->...i", r_inv, r_vec)
    return theta, r_inv, present


# -- the stream ----------------------------------------------------------------------
class IdentificationStream:
    """Identify a recording given in time-contiguous chunks, with flat memory.

    Parameters
    ----------
    spec : RegressorSpec or ModelStructure
        Regressor columns to fit (a ModelStructure means all of its columns).
    dt : float
        Sampling period of the recording [s].
    filters : FilterSettings
        Data preparation; default: 100 Hz at 1 kHz, decimation 10.
    window : float or None
        Length of the windowed estimates [s]; None: no windows. Default 5 s.
    window_step : float or None
        Spacing of the windowed estimates [s]; None (default): `window`, windows that do
        not overlap. A shorter step gives overlapping windows, one every `window_step`
        seconds, each over the last ``round(window / window_step)`` steps (`window`
        must be a whole number of steps): the windows' sums are added step by step, so
        an overlapping window costs no more than a short one. A last step cut short by
        the record's end is left out (every overlapping window is whole). For motion whose
        information comes in bursts (moves between dwells), where a window must span
        several moves but the monitor needs many estimates.
    forgetting_time : float or None
        tau of the recursive estimate [s] (``math.inf``: growing memory); None: no
        trajectory. Default 5 s.
    output_period : float
        Spacing of the trajectory's output times [s], rounded to a multiple of the
        decimated period; default 0.1 s.
    excitation_reference : ndarray, shape (n_params,), optional
        Reference column mean square for the excitation; default: the record's own
        mean square up to each time.

    Examples
    --------
    >>> import numpy as np
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
    >>> t = np.arange(0.0, 10.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    >>> dq, ddq = np.gradient(q, t, axis=0), np.gradient(np.gradient(q, t, axis=0), t, axis=0)
    >>> f = s.regressor(q, dq, dq, ddq) @ np.array([4.0, 5.0, 0.0, 20.0])
    >>> stream = IdentificationStream(s, dt=0.001, window=None, forgetting_time=None)
    >>> for k in range(0, len(t), 3000):          # chunks of 3 s
    ...     stream.update(t[k:k + 3000], q[k:k + 3000], f[k:k + 3000])
    >>> np.round(stream.finish().batch.theta, 2)
    array([ 4.,  5.,  0., 20.])
    """

    #: Steps per window, and the last steps of the previous take_windows() call (class
    #: defaults: a stream pickled before window_step existed reads as non-overlapping).
    _blocks: int = 1
    _win_carry: tuple = ()

    def __init__(
        self,
        spec: RegressorSpec | ModelStructure,
        *,
        dt: float,
        filters: FilterSettings | None = None,
        window: float | None = 5.0,
        forgetting_time: float | None = 5.0,
        output_period: float = 0.1,
        excitation_reference: FloatArray | None = None,
        window_step: float | None = None,
    ) -> None:
        self.spec = _as_spec(spec)
        filters = FilterSettings() if filters is None else filters
        if not isinstance(filters, FilterSettings):
            msg = f"filters must be a FilterSettings, got {type(filters).__name__}"
            raise TypeError(msg)
        _check_dt(dt)
        cutoff = filters.position_cutoff(dt)
        self.dt = float(dt)
        self.filters = replace(filters, cutoff=cutoff)
        self.window = window
        self.window_step = window if window_step is None else window_step
        self.forgetting_time = forgetting_time
        self.output_period = output_period
        d = filters.decimation
        self._dt_out = d * self.dt
        if window is not None:
            if not (math.isfinite(window) and window > 0):
                msg = f"window must be > 0 [s] or None, got {window!r}"
                raise ValueError(msg)
            # steps [t0 + j T, t0 + (j + 1) T) of the record's own time base, in raw
            # samples so that the assignment is exact; a window is the last _blocks steps
            step = window if window_step is None else window_step
            if not (math.isfinite(step) and step > 0):
                msg = f"window_step must be > 0 [s] or None, got {window_step!r}"
                raise ValueError(msg)
            blocks = round(window / step)
            if blocks < 1 or abs(blocks * step - window) > 1e-6 * window:
                msg = (f"window must be a whole number of window_step, got window = "
                       f"{window!r} s and window_step = {window_step!r} s")
                raise ValueError(msg)
            self._blocks = int(blocks)
            self._win_raw = max(d, round(step / self.dt))
        if forgetting_time is not None:
            if not (forgetting_time > 0):
                msg = (
                    "forgetting_time must be > 0 [s] (math.inf allowed) or None, "
                    f"got {forgetting_time!r}"
                )
                raise ValueError(msg)
            if not (math.isfinite(output_period) and output_period > 0):
                msg = f"output_period must be > 0 [s], got {output_period!r}"
                raise ValueError(msg)
            self._stride = max(1, round(output_period / self._dt_out))
            self._log_a = -self._dt_out / forgetting_time
        p = self.spec.n_params
        if excitation_reference is None:
            self._reference = None
        else:
            ref = as_array(excitation_reference, "excitation_reference", ndim=1)
            if ref.shape != (p,):
                msg = f"excitation_reference must have shape ({p},), got {ref.shape}"
                raise ValueError(msg)
            self._reference = ref
        sos = _filters.position_sos(cutoff, filters.order, self.dt)
        self._sos = sos
        self._taps = _filters.parallel_taps(d, filters.parallel_cutoff)
        self._c = _filters.fir_half_length(d)
        self._edge = self._c + 2 + _filters.settle_length(sos, _EDGE_TOLERANCE)
        self._overlap = self._c + 2 + _filters.settle_length(sos, _OVERLAP_TOLERANCE)
        self._layout = _Layout(self.spec)
        self._v_rest = self.filters.rest_speed_for(self.spec.structure.v_eps)
        self._keep_data = False
        # raw buffer
        n_dof = self.spec.n_dof
        self._buf_t = np.empty(0)
        self._buf_q = np.empty((0, n_dof))
        self._buf_f = np.empty((0, n_dof))
        self._buf_start = 0
        self._n_seen = 0
        self._t_last: float | None = None
        self._next_out = self._edge
        self._finished = False
        # decimated-sample state
        self._k = 0
        self._prev_x: FloatArray | None = None
        self._sum = np.zeros(self._layout.width)
        self._cum_diag = np.zeros(p)
        self._t_first_out: float | None = None
        self._t_last_out: float | None = None
        self._win_partial: tuple[int, FloatArray, int, float, float, FloatArray] | None = None
        self._win_rows: list[tuple[FloatArray, int, float, float, FloatArray]] = []
        self._traj_zi = np.zeros((1, self._layout.width))
        self._traj_parts: list[dict[str, FloatArray]] = []
        self._data_parts: list[tuple[FloatArray, FloatArray, np.ndarray]] = []

    # -- input -----------------------------------------------------------------------
    def update(self, t: FloatArray, q: FloatArray, f: FloatArray) -> None:
        """Consume the next chunk: t (n,) [s], q (n, n_dof) [m or rad], f (n, n_dof)
        [N or N m]; t continues the previous chunk at step dt."""
        if self._finished:
            msg = "update after finish(): start a new IdentificationStream"
            raise RuntimeError(msg)
        n_dof = self.spec.n_dof
        t = as_array(t, "t", ndim=1, finite=False)
        n = t.shape[0]
        q = as_array(q, "q", ndim=2, finite=False)
        f = as_array(f, "f", ndim=2, finite=False)
        for name, arr in (("q", q), ("f", f)):
            if arr.shape != (n, n_dof):
                msg = f"{name} must have shape (n_samples, n_dof) = ({n}, {n_dof}), got {arr.shape}"
                raise ValueError(msg)
        for name, arr in (("t", t), ("q", q), ("f", f)):
            bad = ~np.isfinite(arr)
            if bad.any():
                k = np.argwhere(bad)[0]
                axis = f", axis {self.spec.axis_names[k[1]]!r}" if arr.ndim == 2 else ""
                msg = (
                    f"{name} must be finite, got {float(arr[tuple(k)])!r} at sample "
                    f"{self._n_seen + int(k[0])} (0-based){axis}"
                )
                raise ValueError(msg)
        if n == 0:
            return
        self._check_steps(t)
        self._buf_t = np.concatenate((self._buf_t, t))
        self._buf_q = np.concatenate((self._buf_q, q))
        self._buf_f = np.concatenate((self._buf_f, f))
        self._n_seen += n
        self._t_last = float(t[-1])
        self._emit(self._n_seen - 1 - self._overlap, at_end=False)

    def _check_steps(self, t: FloatArray) -> None:
        steps = np.diff(t) if self._t_last is None else np.diff(t, prepend=self._t_last)
        offset = self._n_seen - (0 if self._t_last is None else 1)
        tol = _RTOL_DT * self.dt
        bad = np.flatnonzero(~(np.abs(steps - self.dt) <= tol))
        if bad.size:
            k = int(bad[0])
            msg = (
                f"t must increase in regular steps of dt = {self.dt:.6g} s (within "
                f"{_RTOL_DT:.0%}), got a step of {steps[k]:.6g} s between samples "
                f"{offset + k} and {offset + k + 1} (0-based)"
            )
            raise ValueError(msg)

    def finish(self) -> RunIdentification:
        """Process the end of the record and return the estimates."""
        if self._finished:
            msg = "finish() was already called"
            raise RuntimeError(msg)
        self._finished = True
        self._emit(self._n_seen - 1 - self._edge, at_end=True)
        p = self.spec.n_params
        if self._k <= p:
            msg = (
                f"t: recording too short for identification: {self._n_seen} samples give "
                f"{self._k} decimated samples after leaving out {self._edge} samples at each "
                f"end; need more than n_params = {p} (lower decimation or record longer)"
            )
            raise ValueError(msg)
        batch = self._batch_result()
        windows = self._window_result() if self.window is not None else None
        trajectory = self._trajectory_result() if self.forgetting_time is not None else None
        return RunIdentification(batch=batch, windows=windows, trajectory=trajectory)

    # -- processing ------------------------------------------------------------------
    def _emit(self, last: int, *, at_end: bool) -> None:
        """Prepare and consume the outputs at raw indices next_out, +D, ... <= last."""
        d = self.filters.decimation
        n_first = self._next_out
        if last < n_first:
            return
        n_out = (last - n_first) // d + 1
        n_last = n_first + (n_out - 1) * d
        lo = max(0, n_first - self._overlap)
        hi = self._n_seen if at_end else n_last + self._overlap + 1
        bs = self._buf_start
        q_f, dq, ddq = _filters.derivatives(self._buf_q[lo - bs : hi - bs], self._sos, self.dt)
        a, b = n_first - self._c - lo, n_last + self._c + 1 - lo
        y = self.spec.columns(q_f[a:b], dq[a:b], ddq[a:b])
        packed = [y[:, i, c] for i, c in enumerate(self.spec.axis_columns)]
        f = self._buf_f[n_first - self._c - bs : n_last + self._c + 1 - bs]
        if self.filters.zero_order_hold:
            # f held over [t_k, t_k + dt] acts at t_k + dt/2: the mean of f_{k-1}, f_k
            # is the force over [t_k - dt/2, t_k + dt/2].
            f = 0.5 * (f + self._buf_f[n_first - self._c - 1 - bs : n_last + self._c - bs])
        packed.append(f)
        x = _filters.fir_at_outputs(np.concatenate(packed, axis=1), self._taps, d, n_out)
        moving = _filters.moving_outputs(dq[a:b], self._v_rest, d, n_out, REST_FRACTION)
        if self._v_rest > 0:
            lay = self._layout
            for i, xs in enumerate(lay.x_slices):  # an axis at rest: out of its own fit
                x[:, xs] *= moving[:, i : i + 1]
                x[:, lay.n_x + i] *= moving[:, i]
        t_out = self._buf_t[n_first - bs : n_last + 1 - bs : d]
        self._consume(t_out, x, moving.astype(np.float64))
        self._next_out = n_last + d
        keep = max(0, self._next_out - self._overlap)
        if keep > bs:
            cut = keep - bs
            self._buf_t = self._buf_t[cut:].copy()
            self._buf_q = self._buf_q[cut:].copy()
            self._buf_f = self._buf_f[cut:].copy()
            self._buf_start = keep

    def _consume(self, t_out: FloatArray, x: FloatArray, moving: FloatArray) -> None:
        """Add the prepared samples x (n, n_x + n_dof) at times t_out to every estimate
        (moving (n, n_dof): 1 where the axis moves, its x and f are zero elsewhere)."""
        n = t_out.shape[0]
        lay = self._layout
        g = self._k + np.arange(n)
        x_prev = np.empty_like(x)
        x_prev[1:] = x[:-1]
        lag_valid = np.ones(n)
        if self._prev_x is None:
            x_prev[0] = 0.0
            lag_valid[0] = 0.0
        else:
            x_prev[0] = self._prev_x
        z, diag = lay.rows(x, x_prev, lag_valid, moving)
        cum_diag = self._cum_diag + np.cumsum(diag, axis=0)
        self._sum += z.sum(axis=0)
        if self._t_first_out is None:
            self._t_first_out = float(t_out[0])
        self._t_last_out = float(t_out[-1])
        if self.window is not None:
            self._add_windows(g, t_out, z, cum_diag)
        if self.forgetting_time is not None:
            self._add_trajectory(g, t_out, z, cum_diag)
        if self._keep_data:
            self._data_parts.append((t_out.copy(), x.copy(), moving > 0))
        self._cum_diag = cum_diag[-1]
        self._prev_x = x[-1].copy()
        self._k += n

    def _add_windows(
        self, g: FloatArray, t_out: FloatArray, z: FloatArray, cum: FloatArray
    ) -> None:
        wid = (self._edge + g * self.filters.decimation) // self._win_raw
        starts = np.flatnonzero(np.diff(wid, prepend=wid[0] - 1))
        sums = np.add.reduceat(z, starts, axis=0)
        ends = np.append(starts[1:], len(g)) - 1
        for j, (s0, s1) in enumerate(zip(starts, ends, strict=True)):  # loop over windows
            w = int(wid[s0])
            part = self._win_partial
            if part is not None and part[0] == w:
                row = (part[1] + sums[j], part[2] + int(s1 - s0 + 1), part[3], float(t_out[s1]))
            else:
                if part is not None and self._window_full_enough(part[2]):
                    self._win_rows.append(part[1:])
                row = (sums[j], int(s1 - s0 + 1), float(t_out[s0]), float(t_out[s1]))
            # cumulative diag at the window's last sample (count = g + 1)
            self._win_partial = (w, *row, cum[s1] / (g[s1] + 1))

    def _window_full_enough(self, count: int) -> bool:
        """A window is reported when it holds at least half its nominal samples."""
        return 2 * count * self.filters.decimation >= self._win_raw

    def _weights(self, g: FloatArray) -> tuple[FloatArray, FloatArray]:
        """W = sum_{j<=k} a^j and W2 = sum a^2j at global decimated indices g."""
        m = g + 1.0
        if self._log_a == 0.0:
            return m, m
        la = self._log_a
        w = np.expm1(m * la) / np.expm1(la)
        w2 = np.expm1(2.0 * m * la) / np.expm1(2.0 * la)
        return w, w2

    def _add_trajectory(
        self, g: FloatArray, t_out: FloatArray, z: FloatArray, cum: FloatArray
    ) -> None:
        a = math.exp(self._log_a)
        # R_k = a R_{k-1} + z_k, column by column; the state carries over chunks.
        zf, self._traj_zi = lfilter([1.0], [1.0, -a], z, axis=0, zi=self._traj_zi)
        sel = np.flatnonzero(g % self._stride == 0)
        if sel.size == 0:
            return
        gs = g[sel].astype(np.float64)
        w, w2 = self._weights(gs)
        est = self._layout.estimate(zf[sel], w, w2, full=False)
        ref = cum[sel] / (gs + 1.0)[:, None] if self._reference is None else self._reference
        exc = excitation_from_information(est["r_mat"], w, ref)
        self._traj_parts.append(
            {
                "t": t_out[sel].copy(),
                "theta": est["theta"],
                "var": est["var"],
                "exc": exc,
                "rel": est["rel"],
            }
        )

    # -- results ---------------------------------------------------------------------
    def _common(self) -> dict[str, object]:
        return {
            "labels": self.spec.param_labels,
            "units": self.spec.param_units,
            "axis_names": self.spec.axis_names,
        }

    def _batch_result(self) -> IdentificationResult:
        n = float(self._k)
        est = self._layout.estimate(self._sum, np.float64(n), np.float64(n), full=True)
        cms = self._cum_diag / n
        ref = cms if self._reference is None else self._reference
        exc = excitation_from_information(est["r_mat"], np.float64(n), ref)
        return IdentificationResult(
            **self._common(),
            theta=est["theta"],
            covariance=est["cov"],
            residual_rms=est["rms"],
            relative_error=float(est["rel"]),
            relative_error_axis=est["rel_axis"],
            excitation=exc,
            column_mean_square=cms,
            inflation=est["inflation"],
            n_samples=int(self._k),
            t_start=float(self._t_first_out),
            t_end=float(self._t_last_out),
            dt=self.dt,
            filters=self.filters,
        )

    def set_excitation_reference(self, reference: FloatArray) -> None:
        """Measure the excitation of the windows taken from now on against `reference`.

        A stream cannot read ahead for its reference motion (``analyze`` uses the first
        run's first 300 s); the service fixes it once its baseline is complete, from the
        batch fit of the baseline's samples (u_i / n per parameter, as
        ``excitation * column_mean_square``). Windows are evaluated when taken, so every
        window taken after this call uses it.

        Parameters
        ----------
        reference : ndarray, shape (n_params,)
            Unique information per sample of each parameter, > 0.

        Examples
        --------
        >>> from estimator.regressor import ModelStructure
        >>> structure = ModelStructure(axis_names=("x",), spatial_frequency=(50.0,))
        >>> stream = IdentificationStream(structure, dt=1e-3)
        >>> stream.set_excitation_reference(np.ones(stream.spec.n_params))
        >>> stream.set_excitation_reference(np.ones(2))
        Traceback (most recent call last):
        ...
        ValueError: excitation_reference must have shape (6,), got (2,)
        """
        ref = as_array(reference, "excitation_reference", ndim=1)
        p = self.spec.n_params
        if ref.shape != (p,):
            msg = f"excitation_reference must have shape ({p},), got {ref.shape}"
            raise ValueError(msg)
        self._reference = ref.copy()

    def take_windows(self) -> WindowedResult:
        """The windows completed since the previous call, handed over and dropped.

        A window is complete when a prepared sample of a later window has arrived (the
        open window is kept). For a service that monitors the windows as they come and
        saves the stream between chunks; :meth:`finish` then reports only the windows
        not yet taken. The estimates are those :meth:`finish` would give (the same
        arithmetic, row by row).

        Examples
        --------
        >>> import numpy as np
        >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
        >>> t = np.arange(0.0, 12.0, 0.001)
        >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t))[:, None]
        >>> dq, ddq = np.gradient(q, t, axis=0), np.gradient(np.gradient(q, t, axis=0), t, axis=0)
        >>> f = s.regressor(q, dq, dq, ddq) @ np.array([4.0, 5.0, 0.0, 20.0])
        >>> stream = IdentificationStream(s, dt=0.001, window=5.0, forgetting_time=None)
        >>> stream.update(t, q, f)
        >>> w = stream.take_windows()
        >>> w.t_start.size, stream.take_windows().t_start.size
        (2, 0)
        """
        if self.window is None:
            msg = "take_windows() needs a window (this stream was made with window=None)"
            raise RuntimeError(msg)
        rows, self._win_rows = self._win_rows, []
        steps = [*self._win_carry, *rows]
        if self._blocks > 1:
            self._win_carry = tuple(steps[-(self._blocks - 1):])
        return self._windows_from_rows(self._slide(steps))

    def _slide(self, steps: list) -> list:
        """Rows of the windows over consecutive steps: each the sums of the last
        ``_blocks`` steps (time bounds of the first and last, the last's reference)."""
        m = self._blocks
        if m == 1 or len(steps) < m:
            return list(steps) if m == 1 else []
        sums = np.cumsum(np.stack([r[0] for r in steps]), axis=0)
        counts = np.cumsum([r[1] for r in steps])
        out = []
        for j in range(m - 1, len(steps)):  # loop over windows (a few per second)
            lo = j - m
            s = sums[j] - (sums[lo] if lo >= 0 else 0.0)
            c = int(counts[j] - (counts[lo] if lo >= 0 else 0))
            out.append((s, c, steps[j - m + 1][2], steps[j][3], steps[j][4]))
        return out

    def _window_result(self) -> WindowedResult:
        rows = [*self._win_carry, *self._win_rows]
        part = self._win_partial
        # a step cut short by the record's end: kept for non-overlapping windows (at
        # least half full), not for overlapping ones, whose windows would then hold
        # less of the motion than the others (a whole cycle, for example)
        if part is not None and self._window_full_enough(part[2]) and self._blocks == 1:
            rows.append(part[1:])
        return self._windows_from_rows(self._slide(rows))

    def _windows_from_rows(self, rows: list) -> WindowedResult:
        p, n_dof = self.spec.n_params, self.spec.n_dof
        if rows:
            s = np.stack([r[0] for r in rows])
            cnt = np.array([r[1] for r in rows], dtype=np.float64)
            est = self._layout.estimate(s, cnt, cnt, full=True)
            ref = np.stack([r[4] for r in rows]) if self._reference is None else self._reference
            exc = excitation_from_information(est["r_mat"], cnt, ref)
            theta, cov, rms, rel = est["theta"], est["cov"], est["rms"], est["rel"]
        else:
            cnt = np.zeros(0)
            theta, cov, exc = np.zeros((0, p)), np.zeros((0, p, p)), np.zeros((0, p))
            rms, rel = np.zeros((0, n_dof)), np.zeros(0)
        return WindowedResult(
            **self._common(),
            t_start=np.array([r[2] for r in rows]),
            t_end=np.array([r[3] for r in rows]),
            theta=theta,
            covariance=cov,
            residual_rms=rms,
            relative_error=rel,
            excitation=exc,
            n_samples=cnt.astype(np.int64),
            window=float(self.window),
            filters=self.filters,
        )

    def _trajectory_result(self) -> TrajectoryResult:
        parts = self._traj_parts
        p = self.spec.n_params

        def cat(key: str, width: int | None) -> FloatArray:
            if parts:
                return np.concatenate([d[key] for d in parts])
            return np.zeros((0,) if width is None else (0, width))

        return TrajectoryResult(
            **self._common(),
            t=cat("t", None),
            theta_hat=cat("theta", p),
            variance=cat("var", p),
            excitation=cat("exc", p),
            relative_error=cat("rel", None),
            forgetting_time=float(self.forgetting_time),
            output_period=float(self._stride * self._dt_out),
            filters=self.filters,
        )

    def _relative_error(self, theta: FloatArray) -> float:
        """||f - Y theta|| / ||f|| over the consumed samples, for a given theta."""
        r_mat, r_vec = self._layout.information(self._sum)
        f2 = sum(float(self._sum[blk[2]][0]) for blk in self._layout.blocks)
        rss = f2 - 2.0 * float(theta @ r_vec) + float(theta @ r_mat @ theta)
        return math.sqrt(max(rss, 0.0) / f2) if f2 > 0 else 0.0

    def _regression_data(self) -> RegressionData:
        t = np.concatenate([d[0] for d in self._data_parts])
        x = np.concatenate([d[1] for d in self._data_parts])
        lay = self._layout
        y = np.zeros((t.shape[0], self.spec.n_dof, self.spec.n_params))
        for i, (c, xs) in enumerate(zip(lay.cols, lay.x_slices, strict=True)):
            y[:, i, c] = x[:, xs]
        moving = np.concatenate([d[2] for d in self._data_parts])
        return RegressionData(labels=self.spec.param_labels, t=t, y=y, f=x[:, lay.n_x :],
                              moving=moving)


# -- one-call functions --------------------------------------------------------------
def _run(
    t: FloatArray,
    q: FloatArray,
    f: FloatArray,
    spec: RegressorSpec | ModelStructure,
    *,
    filters: FilterSettings | None,
    window: float | None,
    forgetting_time: float | None,
    output_period: float,
    excitation_reference: FloatArray | None,
    chunk_size: int,
    keep_data: bool = False,
) -> IdentificationStream:
    t = as_array(t, "t", ndim=1)
    if t.shape[0] < 2:
        msg = f"t must hold at least 2 samples, got {t.shape[0]}"
        raise ValueError(msg)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        msg = f"chunk_size must be an integer >= 1 [samples], got {chunk_size!r}"
        raise ValueError(msg)
    dt = float((t[-1] - t[0]) / (t.shape[0] - 1))
    if not dt > 0:
        msg = f"t must increase, got t[0] = {t[0]!r} and t[-1] = {t[-1]!r}"
        raise ValueError(msg)
    stream = IdentificationStream(
        spec,
        dt=dt,
        filters=filters,
        window=window,
        forgetting_time=forgetting_time,
        output_period=output_period,
        excitation_reference=excitation_reference,
    )
    stream._keep_data = keep_data
    for k in range(0, t.shape[0], chunk_size):  # loop over chunks
        stream.update(t[k : k + chunk_size], q[k : k + chunk_size], f[k : k + chunk_size])
    return stream


def identify_run(
    t: FloatArray,
    q: FloatArray,
    f: FloatArray,
    spec: RegressorSpec | ModelStructure,
    *,
    filters: FilterSettings | None = None,
    window: float | None = 5.0,
    forgetting_time: float | None = 5.0,
    output_period: float = 0.1,
    excitation_reference: FloatArray | None = None,
    chunk_size: int = _DEFAULT_CHUNK,
) -> RunIdentification:
    """Batch, windowed and recursive estimates of one run, in one pass over chunks.

    Parameters
    ----------
    t : ndarray, shape (n_samples,)
        Time [s], regular steps (relative or UNIX time).
    q : ndarray, shape (n_samples, n_dof)
        Measured position [m or rad].
    f : ndarray, shape (n_samples, n_dof)
        Applied force [N or N m].
    spec : RegressorSpec or ModelStructure
        Columns to fit.
    filters, window, forgetting_time, output_period, excitation_reference
        As for :class:`IdentificationStream`.
    chunk_size : int
        Samples per chunk [samples] (memory per chunk ~ chunk_size n_dof n_params 8 B).

    Examples
    --------
    >>> import numpy as np
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
    >>> t = np.arange(0.0, 20.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    >>> dq = np.gradient(q, t, axis=0)
    >>> f = s.regressor(q, dq, dq, np.gradient(dq, t, axis=0)) @ np.array([4.0, 5.0, 0.0, 20.0])
    >>> run = identify_run(t, q, f, s, window=5.0, forgetting_time=2.0)
    >>> run.windows.n_windows, run.trajectory.theta_hat.shape
    (4, (198, 4))
    >>> np.round(run.windows.theta[:, 0], 2)
    array([4., 4., 4., 4.])
    """
    stream = _run(
        t,
        q,
        f,
        spec,
        filters=filters,
        window=window,
        forgetting_time=forgetting_time,
        output_period=output_period,
        excitation_reference=excitation_reference,
        chunk_size=chunk_size,
    )
    return stream.finish()


def identify(
    t: FloatArray,
    q: FloatArray,
    f: FloatArray,
    spec: RegressorSpec | ModelStructure,
    *,
    filters: FilterSettings | None = None,
    excitation_reference: FloatArray | None = None,
    chunk_size: int = _DEFAULT_CHUNK,
) -> IdentificationResult:
    """Batch least-squares estimate of a whole run (see the module docstring).

    Parameters are those of :func:`identify_run`.

    Examples
    --------
    >>> import numpy as np
    >>> from estimator.terms import OFFSET
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False,
    ...                    v_eps=1e-4)
    >>> spec = RegressorSpec(structure=s, labels=("inertia_x", "coulomb_x", "viscous_x"),
    ...                      terms=(OFFSET,))
    >>> t = np.arange(0.0, 20.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    >>> dq = np.gradient(q, t, axis=0)
    >>> f = spec.columns(q, dq, np.gradient(dq, t, axis=0)) @ np.array([4.0, 5.0, 20.0, -1.0])
    >>> f = f + np.random.default_rng(0).normal(0.0, 0.5, f.shape)
    >>> res = identify(t, q, f, spec)
    >>> {k: round(v, 1) for k, v in res.to_dict().items()}
    {'inertia_x': 4.0, 'coulomb_x': 5.0, 'viscous_x': 20.0, 'offset_x': -1.0}
    >>> bool(res.relative_error < 0.05), res.n_samples
    (True, 1974)
    """
    stream = _run(
        t,
        q,
        f,
        spec,
        filters=filters,
        window=None,
        forgetting_time=None,
        output_period=0.1,
        excitation_reference=excitation_reference,
        chunk_size=chunk_size,
    )
    return stream.finish().batch


def identify_windows(
    t: FloatArray,
    q: FloatArray,
    f: FloatArray,
    spec: RegressorSpec | ModelStructure,
    *,
    window: float = 5.0,
    filters: FilterSettings | None = None,
    excitation_reference: FloatArray | None = None,
    chunk_size: int = _DEFAULT_CHUNK,
) -> WindowedResult:
    """One batch estimate per `window` seconds of a run.

    Examples
    --------
    >>> import numpy as np
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
    >>> t = np.arange(0.0, 12.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    >>> dq = np.gradient(q, t, axis=0)
    >>> f = s.regressor(q, dq, dq, np.gradient(dq, t, axis=0)) @ np.array([4.0, 5.0, 0.0, 20.0])
    >>> w = identify_windows(t, q, f, s, window=4.0)
    >>> w.n_windows, np.round(w.theta[:, 3], 2)
    (3, array([20., 20., 20.]))
    """
    stream = _run(
        t,
        q,
        f,
        spec,
        filters=filters,
        window=window,
        forgetting_time=None,
        output_period=0.1,
        excitation_reference=excitation_reference,
        chunk_size=chunk_size,
    )
    return cast(WindowedResult, stream.finish().windows)


def track(
    t: FloatArray,
    q: FloatArray,
    f: FloatArray,
    spec: RegressorSpec | ModelStructure,
    *,
    forgetting_time: float = 5.0,
    output_period: float = 0.1,
    filters: FilterSettings | None = None,
    excitation_reference: FloatArray | None = None,
    chunk_size: int = _DEFAULT_CHUNK,
) -> TrajectoryResult:
    """Recursive least-squares trajectory theta_hat(t) with exponential forgetting.

    Examples
    --------
    >>> import numpy as np
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
    >>> t = np.arange(0.0, 20.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    >>> dq = np.gradient(q, t, axis=0)
    >>> y = s.regressor(q, dq, dq, np.gradient(dq, t, axis=0))
    >>> viscous = np.where(t < 10.0, 20.0, 30.0)          # a step at t = 10 s
    >>> f = np.einsum("nkp,np->nk", y, np.stack(
    ...     [np.full_like(t, 4.0), np.full_like(t, 5.0), 0 * t, viscous], axis=-1))
    >>> tr = track(t, q, f, s, forgetting_time=1.0, output_period=1.0)
    >>> np.round(tr.theta_hat[[7, 18], 3], 1)          # at t = 7.1 s and 18.1 s
    array([20., 30.])
    """
    stream = _run(
        t,
        q,
        f,
        spec,
        filters=filters,
        window=None,
        forgetting_time=forgetting_time,
        output_period=output_period,
        excitation_reference=excitation_reference,
        chunk_size=chunk_size,
    )
    return cast(TrajectoryResult, stream.finish().trajectory)


def relative_force_error(
    t: FloatArray,
    q: FloatArray,
    f: FloatArray,
    theta: FloatArray,
    spec: RegressorSpec | ModelStructure,
    *,
    filters: FilterSettings | None = None,
    chunk_size: int = _DEFAULT_CHUNK,
) -> float:
    """||f - Y theta|| / ||f|| of given parameters on a record (a cross-test).

    The record is prepared exactly as for identification, so the figure is
    comparable with :attr:`IdentificationResult.relative_error`.

    Examples
    --------
    >>> import numpy as np
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
    >>> t = np.arange(0.0, 10.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t))[:, None]
    >>> dq = np.gradient(q, t, axis=0)
    >>> theta = np.array([4.0, 5.0, 0.0, 20.0])
    >>> f = s.regressor(q, dq, dq, np.gradient(dq, t, axis=0)) @ theta
    >>> round(relative_force_error(t, q, f, 1.1 * theta, s), 3)
    0.1
    """
    spec = _as_spec(spec)
    theta = as_array(theta, "theta", ndim=1)
    if theta.shape != (spec.n_params,):
        msg = (
            f"theta must have shape ({spec.n_params},) (one per {spec.param_labels}), "
            f"got {theta.shape}"
        )
        raise ValueError(msg)
    stream = _run(
        t,
        q,
        f,
        spec,
        filters=filters,
        window=None,
        forgetting_time=None,
        output_period=0.1,
        excitation_reference=None,
        chunk_size=chunk_size,
    )
    stream.finish()
    return stream._relative_error(theta)


def regression_data(
    t: FloatArray,
    q: FloatArray,
    f: FloatArray,
    spec: RegressorSpec | ModelStructure,
    *,
    filters: FilterSettings | None = None,
) -> RegressionData:
    """The filtered, decimated samples (t, Y, f) a fit of this record uses.

    For plots, residual analysis and refits with other columns; it holds the whole
    decimated record in memory.

    Examples
    --------
    >>> import numpy as np
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
    >>> t = np.arange(0.0, 5.0, 0.001)
    >>> q = (0.1 * np.sin(2 * np.pi * 0.5 * t))[:, None]
    >>> data = regression_data(t, q, 10.0 * q, s)
    >>> data.y.shape, data.f.shape
    ((474, 1, 4), (474, 1))
    """
    stream = _run(
        t,
        q,
        f,
        spec,
        filters=filters,
        window=None,
        forgetting_time=None,
        output_period=0.1,
        excitation_reference=None,
        chunk_size=_DEFAULT_CHUNK,
        keep_data=True,
    )
    stream.finish()
    return stream._regression_data()


__all__ = [
    "AXIS_UNITS",
    "FilterSettings",
    "IdentificationResult",
    "IdentificationStream",
    "RegressionData",
    "RegressorSpec",
    "RunIdentification",
    "TrajectoryResult",
    "WindowedResult",
    "identify",
    "identify_run",
    "identify_windows",
    "regression_data",
    "relative_force_error",
    "track",
]
