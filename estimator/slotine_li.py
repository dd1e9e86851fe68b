"""The Slotine-Li adaptive controller of seed section 3.4, equations (2)-(4).

Sign conventions (the paper's): e = q_d - q is the tracking error (seed: q tilde),

    dq_r = dq_d + Lambda e              (virtual reference velocity)
    s    = de + Lambda e                (measure of tracking accuracy)
    f    = Y(q, dq, dq_r, ddq_r) theta_hat + K_v s                       (3)
    d theta_hat / dt = Gamma^-1 Y^T s                                     (4)

with ddq_r = ddq_d + Lambda de. The adaptation law is integrated by forward Euler at
the control period, theta_hat += dt Gamma^-1 Y^T s, and optionally projected onto
physical bounds (friction coefficients >= 0, inertias > 0) by clipping, which is the
exact Euclidean projection onto the box for a diagonal Gamma^-1 (and keeps
theta_hat physical, not optimal, for a full one). Stability (seed section 3.5) needs
K_v, Lambda and Gamma^-1 symmetric positive definite; :class:`SlotineLiGains` refuses
anything else, naming the matrix and its smallest eigenvalue. With adaptation off
and theta_hat = 0 the law is the PD controller f = K_v (de + Lambda e).

The controller is batched: q, dq of shape (n_runs, n_dof) give forces (n_runs, n_dof)
and keep theta_hat (n_runs, n_params), one estimate per simulated run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._types import FloatArray
from ._validate import as_array, as_spd
from .regressor import ModelStructure


@dataclass(frozen=True, eq=False, kw_only=True)
class SlotineLiGains:
    """Controller matrices (seed section 3.5): all symmetric positive definite.

    Parameters
    ----------
    lam : array_like, (n_dof, n_dof), (n_dof,) or scalar
        Lambda [1/s]: the tracking error's bandwidth on the sliding surface s = 0.
    k_v : array_like, (n_dof, n_dof), (n_dof,) or scalar
        K_v [N s/m]: feedback on s.
    gamma_inv : array_like, (n_params, n_params) or (n_params,)
        Gamma^-1: adaptation gain of each parameter [param unit^2 / (N m)] per s.

    Examples
    --------
    >>> g = SlotineLiGains(lam=20.0, k_v=[300.0, 100.0], gamma_inv=np.ones(12), n_dof=2)
    >>> g.k_v.tolist()
    [[300.0, 0.0], [0.0, 100.0]]
    >>> SlotineLiGains(lam=20.0, k_v=[[1.0, 2.0], [2.0, 1.0]], gamma_inv=np.ones(12), n_dof=2)
    Traceback (most recent call last):
    ...
    ValueError: k_v must be positive definite (seed section 3.5), got smallest eigenvalue -1
    """

    lam: FloatArray
    k_v: FloatArray
    gamma_inv: FloatArray
    n_dof: int

    def __post_init__(self) -> None:
        lam = as_spd(self.lam, self.n_dof, "lam")
        k_v = as_spd(self.k_v, self.n_dof, "k_v")
        g = as_array(self.gamma_inv, "gamma_inv")
        n_params = g.shape[0] if g.ndim >= 1 else 1
        gamma_inv = as_spd(g, n_params, "gamma_inv")
        for name, arr in (("lam", lam), ("k_v", k_v), ("gamma_inv", gamma_inv)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_params(self) -> int:
        """Size of Gamma^-1."""
        return int(self.gamma_inv.shape[0])


def default_gains(
    structure: ModelStructure,
    *,
    lam: float = 30.0,
    k_v: FloatArray | float = 200.0,
    adaptation_rate: float = 2.0,
    velocity: float = 0.4,
    acceleration: float = 2.0,
) -> SlotineLiGains:
    """Gains whose adaptation time constant is about 1 / `adaptation_rate` [s].

    For a well-excited parameter i the adaptation law behaves like
    d theta~_i / dt = -(gamma_i E[Y_i^2] / K_v) theta~_i, so choosing
    gamma_i = rate K_v / E[Y_i^2] makes every parameter converge at roughly the same
    rate. E[Y_i^2] is taken from the typical `velocity` [m/s] and `acceleration`
    [m/s^2] of the task: acceleration^2 / 2 (inertia), 1 (Coulomb), velocity (sqrt),
    velocity^2 / 2 (viscous), 1/2 (periodic); mechanism parameters of the arm use the
    inertia value (gravity parameters 1/2).

    Examples
    --------
    >>> g = default_gains(ModelStructure(), k_v=[300.0, 100.0])
    >>> g.gamma_inv.shape
    (12, 12)
    """
    k = np.broadcast_to(np.asarray(k_v, dtype=float), (structure.n_dof,))
    mean_square = {
        "inertia": acceleration**2 / 2,
        "coulomb": 1.0,
        "sqrt": velocity,
        "viscous": velocity**2 / 2,
        "periodic": 0.5,
        "link_inertia": acceleration**2 / 2,
        "link_coupling": acceleration**2 / 2,
        "link_gravity": 0.5,
        "rotor_inertia": acceleration**2 / 2,
    }
    gam = np.empty(structure.n_params)
    for i, (name, axis) in enumerate(zip(structure.param_names, structure.param_axes, strict=True)):
        stem = next(s for s in mean_square if name.startswith(s))
        k_axis = k[structure.axis_names.index(axis)] if axis is not None else float(k.mean())
        gam[i] = adaptation_rate * k_axis / mean_square[stem]
    return SlotineLiGains(lam=lam, k_v=k, gamma_inv=gam, n_dof=structure.n_dof)


def task_gains(
    structure: ModelStructure,
    y_task: FloatArray,
    *,
    lam: float = 30.0,
    k_v: FloatArray | float = 200.0,
    adaptation_rate: float = 2.0,
    ridge: float = 0.05,
) -> SlotineLiGains:
    """Gains with Gamma^-1 shaped by the information of the task to be tracked.

    Near convergence s ~ K_v^-1 Y theta~ and the adaptation law (4) gives
    d theta~/dt = -Gamma^-1 R theta~ with R = E[Y^T K_v^-1 Y] along the task. A diagonal
    Gamma^-1 makes directions of R with small eigenvalues converge slowly; on the
    paper's circle the Coulomb, sqrt and viscous columns are nearly collinear
    (smallest eigenvalue of the normalized R about 1e-3), so that a Coulomb change
    would take minutes to appear in the Coulomb estimate. With D = diag(R)^(1/2) and
    the correlation matrix C = D^-1 R D^-1,

        Gamma^-1 = rate (1 + ridge) D^-1 (C + ridge I)^-1 D^-1

    whitens R up to the ridge: every direction converges at about `adaptation_rate`
    [1/s] where C's eigenvalue exceeds `ridge`, and no direction is amplified more
    than (1 + ridge) / ridge times, which bounds the noise and transient gain along
    poorly excited directions (full whitening, ridge -> 0, destabilizes the start-up
    transient). ridge -> inf gives the diagonal gains of :func:`default_gains`.

    Parameters
    ----------
    y_task : ndarray, shape (n_samples, n_dof, n_params)
        Regressor along the desired trajectory (q_d, dq_d, dq_d, ddq_d).

    Examples
    --------
    >>> t = np.linspace(0, 2, 200)
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(50.0,))
    >>> w = np.pi
    >>> q, dq, ddq = 0.1 * np.sin(w * t), 0.1 * w * np.cos(w * t), -0.1 * w**2 * np.sin(w * t)
    >>> y = s.regressor(q[:, None], dq[:, None], dq[:, None], ddq[:, None])
    >>> g = task_gains(s, y, k_v=100.0)
    >>> bool(np.all(np.linalg.eigvalsh(g.gamma_inv) > 0))
    True
    """
    if not (ridge > 0 and adaptation_rate > 0):
        msg = f"ridge and adaptation_rate must be > 0, got {ridge!r}, {adaptation_rate!r}"
        raise ValueError(msg)
    y = as_array(y_task, "y_task", ndim=3)
    if y.shape[1:] != (structure.n_dof, structure.n_params):
        expected = f"(n_samples, {structure.n_dof}, {structure.n_params})"
        msg = f"y_task must have shape {expected}, got {y.shape}"
        raise ValueError(msg)
    k = as_spd(
        np.broadcast_to(np.asarray(k_v, dtype=float), (structure.n_dof,))
        if np.ndim(k_v) < 2
        else k_v,
        structure.n_dof,
        "k_v",
    )
    # R = E[Y^T K_v^-1 Y]
    k_inv_y = np.linalg.solve(k, y)
    r = np.einsum("nki,nkj->ij", y, k_inv_y) / y.shape[0]
    d = np.sqrt(np.diag(r))
    if np.any(d <= 0):
        label = structure.param_labels[int(np.argmin(d))]
        msg = f"y_task does not excite {label} at all (zero column); choose another task"
        raise ValueError(msg)
    c = r / d[:, None] / d[None, :]
    n = structure.n_params
    core = np.linalg.solve(c + ridge * np.eye(n), np.eye(n))
    gamma_inv = adaptation_rate * (1.0 + ridge) * core / d[:, None] / d[None, :]
    gamma_inv = 0.5 * (gamma_inv + gamma_inv.T)
    return SlotineLiGains(lam=lam, k_v=k, gamma_inv=gamma_inv, n_dof=structure.n_dof)


def physical_bounds(structure: ModelStructure) -> tuple[FloatArray, FloatArray]:
    """Default projection box: inertias >= 1e-6, friction coefficients >= 0.

    The periodic coefficients and the arm's gravity and coupling terms are signed and
    left free. Returns (lower, upper), each (n_params,).

    Examples
    --------
    >>> lo, hi = physical_bounds(ModelStructure(axis_names=("x",), spatial_frequency=(50.0,)))
    >>> lo.tolist()
    [1e-06, 0.0, 0.0, 0.0, -inf, -inf]
    """
    lower = np.full(structure.n_params, -np.inf)
    for i, name in enumerate(structure.param_names):
        if name in ("inertia", "link_inertia_1", "link_inertia_2", "rotor_inertia_2"):
            lower[i] = 1e-6
        elif name.startswith(("coulomb", "sqrt", "viscous")):
            lower[i] = 0.0
    return lower, np.full(structure.n_params, np.inf)


@dataclass(frozen=True, slots=True, eq=False)
class ControlStep:
    """One control period: f (..., n_dof) [N], theta_hat (..., n_params), s (..., n_dof) [m/s]."""

    f: FloatArray
    theta_hat: FloatArray
    s: FloatArray


class SlotineLiController:
    """Adaptive controller with the merged friction/disturbance model (seed eqs. 2-4).

    Parameters
    ----------
    structure : ModelStructure
        The model the controller believes (regressor columns and labels).
    gains : SlotineLiGains
        Lambda, K_v, Gamma^-1 (validated positive definite).
    dt : float
        Control period [s] used to integrate the adaptation law.
    theta0 : array_like, (n_params,) or (n_runs, n_params)
        Initial estimates (a fraction of nominal, or zeros).
    adapt : bool
        Adaptation on (default) or off (fixed model-based compensation).
    bounds : (lower, upper) or None or "physical"
        Projection box for theta_hat; "physical" uses :func:`physical_bounds`.

    Examples
    --------
    >>> s = ModelStructure(axis_names=("x",), spatial_frequency=(50.0,))
    >>> ctl = SlotineLiController(s, default_gains(s), dt=1e-3, theta0=np.zeros(6))
    >>> z = np.zeros((1, 1))
    >>> out = ctl.step(0.0, z, z, np.array([1e-3]), np.zeros(1), np.zeros(1))
    >>> out.f.round(3).tolist()                  # K_v * lam * e = 200 * 30 * 1e-3
    [[6.0]]
    >>> float(out.theta_hat[0, 5]) > 0            # periodic_cos: Y = cos(0) = 1, s > 0
    True
    """

    def __init__(
        self,
        structure: ModelStructure,
        gains: SlotineLiGains,
        *,
        dt: float,
        theta0: FloatArray,
        adapt: bool = True,
        bounds: tuple[FloatArray, FloatArray] | str | None = None,
    ) -> None:
        if not isinstance(structure, ModelStructure):
            msg = f"structure must be a ModelStructure, got {type(structure).__name__}"
            raise TypeError(msg)
        if not isinstance(gains, SlotineLiGains):
            msg = f"gains must be SlotineLiGains, got {type(gains).__name__}"
            raise TypeError(msg)
        if gains.n_dof != structure.n_dof or gains.n_params != structure.n_params:
            msg = (
                f"gains are for n_dof={gains.n_dof}, n_params={gains.n_params}; the model has "
                f"n_dof={structure.n_dof}, n_params={structure.n_params}"
            )
            raise ValueError(msg)
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            msg = f"dt must be > 0 [s], got {dt!r}"
            raise ValueError(msg)
        theta = as_array(theta0, "theta0")
        if theta.shape[-1:] != (structure.n_params,) or theta.ndim not in (1, 2):
            n = structure.n_params
            msg = f"theta0 must have shape ({n},) or (n_runs, {n}), got {theta.shape}"
            raise ValueError(msg)
        self.structure = structure
        self.gains = gains
        self.dt = float(dt)
        self.adapt = bool(adapt)
        if isinstance(bounds, str):
            if bounds != "physical":
                msg = f"bounds must be (lower, upper), 'physical' or None, got {bounds!r}"
                raise ValueError(msg)
            bounds = physical_bounds(structure)
        if bounds is not None:
            lower = np.broadcast_to(
                np.asarray(bounds[0], dtype=float), (structure.n_params,)
            ).copy()
            upper = np.broadcast_to(
                np.asarray(bounds[1], dtype=float), (structure.n_params,)
            ).copy()
            if np.any(lower > upper):
                i = int(np.argmax(lower > upper))
                label = structure.param_labels[i]
                msg = f"bounds: lower > upper for {label} ({lower[i]} > {upper[i]})"
                raise ValueError(msg)
            self.bounds: tuple[FloatArray, FloatArray] | None = (lower, upper)
        else:
            self.bounds = None
        self._theta0 = theta.copy()
        if self.bounds is not None:
            self._theta0 = np.clip(self._theta0, *self.bounds)
        self._diag = {
            name: (np.diag(m).copy() if np.count_nonzero(m - np.diag(np.diag(m))) == 0 else None)
            for name, m in (("lam", gains.lam), ("k_v", gains.k_v), ("gamma_inv", gains.gamma_inv))
        }
        self._n_mech = len(structure.mechanism_param_names)
        self._n_axis = len(structure.axis_param_names)
        self._state: dict[str, FloatArray] | None = None
        self._single = theta.ndim == 1  # the last step had unbatched (n_dof,) inputs
        self._bounded_labels = (
            np.flatnonzero(np.isfinite(self.bounds[0]) | np.isfinite(self.bounds[1]))
            if self.bounds is not None
            else np.zeros(0, dtype=np.intp)
        )

    # -- internal layout ---------------------------------------------------------------
    # theta_hat lives as (n_params, n_runs), runs innermost in memory. Its per-axis part
    # is used through the feature-first view (n_axis, n_runs, n_dof), in which per-axis
    # gains broadcast along the long, contiguous runs axis (numpy is ~2.5x faster there
    # than along a trailing axis of length n_dof), and the (n_runs, n_params) estimate
    # handed out each period is a plain copy of the transpose.
    def _axis_view(self, rows: FloatArray) -> FloatArray:
        """(n_params - n_mech, n_runs) rows -> feature-first (n_axis, n_runs, n_dof) view."""
        n_runs = rows.shape[-1]
        return rows.reshape(self.structure.n_dof, self._n_axis, n_runs).transpose(1, 2, 0)

    def _allocate(self, n_runs: int) -> dict[str, FloatArray]:
        n_mech, n_dof, n_axis = self._n_mech, self.structure.n_dof, self._n_axis
        theta = np.array(
            np.broadcast_to(self._theta0, (n_runs, self.structure.n_params)).T, order="C"
        )
        n_axis_params = self.structure.n_params - n_mech
        state = {
            "theta": theta,
            "axis": self._axis_view(theta[n_mech:]),
            "mech": theta[:n_mech].T,  # (n_runs, n_mech) view
            "cols": self._axis_view(np.empty((n_axis_params, n_runs))),
            "tmp": self._axis_view(np.empty((n_axis_params, n_runs))),
        }
        gam = self._diag["gamma_inv"]
        if gam is not None:
            state["dt_gamma_axis"] = (
                (self.dt * gam[n_mech:]).reshape(n_dof, n_axis).T[:, None, :].copy()
            )
            state["dt_gamma_mech"] = self.dt * gam[:n_mech]
        if self.bounds is not None:
            lo, hi = self.bounds
            state["lower_axis"] = lo[n_mech:].reshape(n_dof, n_axis).T[:, None, :].copy()
            state["upper_axis"] = hi[n_mech:].reshape(n_dof, n_axis).T[:, None, :].copy()
            finite = np.isfinite(state["lower_axis"]) | np.isfinite(state["upper_axis"])
            bounded = np.flatnonzero(finite.any(axis=(1, 2)))
            # a contiguous slice keeps the clipped rows a view (fancy indexing would copy)
            state["bounded_rows"] = (
                slice(int(bounded[0]), int(bounded[-1]) + 1) if bounded.size else slice(0, 0)
            )
            state["has_upper"] = bool(np.isfinite(state["upper_axis"]).any())
        return state

    def _theta_hat(self, state: dict[str, FloatArray]) -> FloatArray:
        """Fresh (n_runs, n_params) copy (Fortran-ordered, like the plant's arrays)."""
        return np.copy(state["theta"].T)

    @property
    def theta_hat(self) -> FloatArray:
        """Current estimates, a copy, (n_params,) or (n_runs, n_params)."""
        if self._state is None:
            return self._theta0.copy()
        theta = self._theta_hat(self._state)
        return theta[0] if self._single else theta

    def reset(self) -> None:
        """Back to the initial estimates."""
        self._state = None

    def _mat(self, name: str, x: FloatArray) -> FloatArray:
        diag = self._diag[name]
        if diag is not None:
            return diag * x
        return x @ getattr(self.gains, name).T

    def step(
        self,
        t: float,
        q: FloatArray,
        dq: FloatArray,
        q_d: FloatArray,
        dq_d: FloatArray,
        ddq_d: FloatArray,
    ) -> ControlStep:
        """One control period: force from (3), then the adaptation step (4).

        Parameters
        ----------
        t : float
            Time [s] (unused by the law; part of the controller signature).
        q, dq : ndarray, shape (n_runs, n_dof) or (n_dof,)
            Measured position [m] and velocity [m/s].
        q_d, dq_d, ddq_d : ndarray, broadcastable to q
            Desired position, velocity and acceleration.
        """
        structure = self.structure
        single = self._single = np.ndim(q) == 1
        if single:
            q, dq = q[None], dq[None]
        state = self._state
        if state is None or state["theta"].shape[1] != q.shape[0]:
            state = self._state = self._allocate(q.shape[0])
        e = q_d - q
        de = dq_d - dq
        lam_e = self._mat("lam", e)
        s = de + lam_e
        ddq_r = ddq_d + self._mat("lam", de)
        cols, tmp, theta_axis = state["cols"], state["tmp"], state["axis"]
        structure.axis_columns_into(q, dq, ddq_r, cols)
        # f = Y theta_hat + K_v s, Y = [mechanism block | block-diagonal axis block]
        np.multiply(cols, theta_axis, out=tmp)
        f = tmp.sum(axis=0)
        f += self._mat("k_v", s)
        n_mech = self._n_mech
        if n_mech:
            mech_cols = structure.mechanism_columns(q, dq, dq_d + lam_e, ddq_r)
            f += np.einsum("rik,rk->ri", mech_cols, state["mech"])
        if self.adapt:
            # theta_hat += dt Gamma^-1 Y^T s
            np.multiply(cols, s, out=tmp)
            if "dt_gamma_axis" in state:
                tmp *= state["dt_gamma_axis"]
                theta_axis += tmp
                if n_mech:
                    state["mech"] += state["dt_gamma_mech"] * np.einsum("rik,ri->rk", mech_cols, s)
            else:
                self._full_gamma_step(state, tmp, mech_cols if n_mech else None, s)
            if self.bounds is not None:
                rows = state["bounded_rows"]  # only the axis rows with a finite bound
                np.maximum(theta_axis[rows], state["lower_axis"][rows], out=theta_axis[rows])
                np.minimum(theta_axis[rows], state["upper_axis"][rows], out=theta_axis[rows])
                if n_mech:
                    np.clip(
                        state["mech"],
                        self.bounds[0][:n_mech],
                        self.bounds[1][:n_mech],
                        out=state["mech"],
                    )
        theta_hat = self._theta_hat(state)
        if single:
            return ControlStep(f=f[0], theta_hat=theta_hat.reshape(-1), s=s[0])
        return ControlStep(f=f, theta_hat=theta_hat, s=s)

    def _full_gamma_step(
        self,
        state: dict[str, FloatArray],
        yts_axis: FloatArray,
        mech_cols: FloatArray | None,
        s: FloatArray,
    ) -> None:
        """Adaptation with a full Gamma^-1: Y^T s in label order, one matrix product."""
        n_runs = yts_axis.shape[1]
        yts = np.empty((self.structure.n_params, n_runs))  # Y^T s, rows in label order
        n_mech = self._n_mech
        if mech_cols is not None:
            yts[:n_mech] = np.einsum("rik,ri->kr", mech_cols, s)
        self._axis_view(yts[n_mech:])[...] = yts_axis
        gamma_inv = self.gains.gamma_inv
        step = self.dt * (gamma_inv @ yts)
        theta = state["theta"]
        if self.bounds is not None and self._leaves_box(state, step):
            self._project(theta, step, gamma_inv)
        theta += step

    def _leaves_box(self, state: dict[str, FloatArray], step: FloatArray) -> bool:
        """Whether theta + step leaves the box for any run (slices only, no copies)."""
        n_mech = self._n_mech
        rows = state["bounded_rows"]
        new = state["axis"][rows] + self._axis_view(step[n_mech:])[rows]
        out = bool(np.less(new, state["lower_axis"][rows]).any())
        if not out and state["has_upper"]:
            out = bool(np.greater(new, state["upper_axis"][rows]).any())
        if not out and n_mech:
            lower, upper = self.bounds  # type: ignore[misc]
            mech = state["theta"][:n_mech] + step[:n_mech]
            out = bool((mech < lower[:n_mech, None]).any() or (mech > upper[:n_mech, None]).any())
        return out

    def _project(self, theta: FloatArray, step: FloatArray, gamma_inv: FloatArray) -> None:
        """Projection of the adaptation step onto the box in the Gamma metric (in place).

        For a parameter i on its bound with the step pointing out of the box, the step
        loses its component along Gamma^-1 e_i: step -= Gamma^-1[:, i] step_i /
        Gamma^-1[i, i], which zeroes step_i and moves the other estimates as the
        constrained gradient flow does (Ioannou and Sun, Robust Adaptive Control,
        section 4.7). Clipping each coordinate instead is that projection only for a
        diagonal Gamma^-1; with a full one it can hold an estimate on its bound for good.
        Several active bounds are projected one after another (exact when their columns
        of Gamma^-1 do not overlap, an approximation otherwise); the final clip keeps
        rounding inside the box.
        """
        lower, upper = self.bounds  # type: ignore[misc]
        rows = self._bounded_labels
        # every bounded row in a fixed order (a projection can push another row out),
        # so that a run's result does not depend on the other runs of the batch
        for i in rows:
            target = np.clip(theta[i] + step[i], lower[i], upper[i])
            # the part of step_i that would leave the box; what stays reaches the bound
            excess = theta[i] + step[i] - target
            step -= np.outer(gamma_inv[:, i] / gamma_inv[i, i], excess)
