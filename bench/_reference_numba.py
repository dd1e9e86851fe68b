"""Compiled reference loop of the closed loop that bench_sim.py times (numba, bench/ only).

The same equations as plant.sim.PlantSim + estimator.slotine_li.SlotineLiController for
the model-matched XY-table (a diagonal mechanism, rigid transmissions, symmetric
friction, no noise, encoder or actuator effects), written as scalar loops over runs
and time, operation for operation in the package's order so that the results can be
compared bit for bit:

Controller, per control period and axis i (seed eqs. 2-4, e = q_d - q):

    s = (dq_d - dq) + lam_i e,   ddq_r = ddq_d + lam_i (dq_d - dq)
    Y_i = [ddq_r, sg, sqrt|dq| sg, dq, sin(w_i q), cos(w_i q)],
          sg = copysign((1 - d) / (1 + d), x), d = exp(-2 min(|x|, 20)), x = dq / v_eps
    f_i = sum_k Y_ik theta_ik (k sequential) + k_v_i s_i
    step = dt Gamma^-1 (Y^T s)        (full 12 x 12 Gamma^-1, sums sequential in j)
    if theta_i + step_i leaves the box for a bounded i, then for each bounded i in order:
        excess = theta_i + step_i - clip(theta_i + step_i, lower_i, upper_i)
        step -= Gamma^-1[:, i] / Gamma^-1[i, i] * excess   (projection in the Gamma metric)
    theta = min(max(theta + step, lower), upper)

Plant, n_substeps sub-steps of h per period, f held (semi-implicit Euler with the
set-valued static friction of plant.sim):

    load = F_v v + F_sqrt copysign(sqrt|v|, v) + A sin(w_p q + psi)
    v* = v + (h / m_i) (f - load)
    v+ = v* - min(max(v*, -(h / m_i) F_c), (h / m_i) F_c),   q+ = q + h v+

Only the final state is kept (no logging). A velocity |v| >= 1e3 (or NaN) after a
control period stops that run and is reported through `diverged_at` (the step index),
as PlantSim raises SimulationDiverged.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

_V_DIVERGED = 1e3  # same threshold as plant.sim [m/s]


@njit(cache=True, inline="always")
def _run_one(
    r, q, v, theta, q_d, dq_d, ddq_d,
    lam, k_v, w_ctl, inv_v_eps, dt, gamma_inv, lower, upper, bounded, gamma_ratio,
    h, n_substeps, h_inv_m, viscous, sqrt_coef, amp, shift, w_plant, fc_pos, fc_neg,
    diverged_at,
):  # fmt: skip
    n_steps = q_d.shape[0]
    n_dof = q.shape[1]
    n_params = theta.shape[1]
    n_axis = n_params // n_dof
    qr = np.empty(n_dof)
    vr = np.empty(n_dof)
    f = np.empty(n_dof)
    th = np.empty(n_params)
    yts = np.empty(n_params)
    inc = np.empty(n_params)
    cols = np.empty(n_axis)
    for i in range(n_dof):
        qr[i] = q[r, i]
        vr[i] = v[r, i]
    for j in range(n_params):
        th[j] = theta[r, j]
    for k in range(n_steps):
        # -- controller: f = Y theta_hat + K_v s, then theta_hat += dt Gamma^-1 Y^T s --
        for i in range(n_dof):
            e = q_d[k, i] - qr[i]
            de = dq_d[k, i] - vr[i]
            s = de + lam[i] * e
            dq = vr[i]
            x = dq * inv_v_eps
            decay = math.exp(-2.0 * min(abs(x), 20.0))
            sg = math.copysign((1.0 - decay) / (1.0 + decay), x)
            phase = w_ctl[i] * qr[i]
            cols[0] = ddq_d[k, i] + lam[i] * de
            cols[1] = sg
            cols[2] = math.sqrt(abs(dq)) * sg
            cols[3] = dq
            cols[4] = math.sin(phase)
            cols[5] = math.cos(phase)
            acc = 0.0
            base = i * n_axis
            for c in range(n_axis):
                acc += cols[c] * th[base + c]
                yts[base + c] = cols[c] * s
            f[i] = acc + k_v[i] * s
        # inc = Gamma^-1 yts, each row summed in j order; the loop over i is innermost
        # (Gamma^-1 is symmetric: column j = row j, contiguous) so it vectorizes
        for i in range(n_params):
            inc[i] = 0.0
        for j in range(n_params):
            y_j = yts[j]
            for i in range(n_params):
                inc[i] += gamma_inv[j, i] * y_j
        for j in range(n_params):
            inc[j] = dt * inc[j]  # the step
        # projection of the step in the Gamma metric, only when a bounded estimate would
        # leave the box (the package tests the whole batch at once; for the other runs
        # its excess is exactly 0, so the per-run test gives the same numbers)
        n_out = 0
        for j in range(n_params):  # unbounded rows have -inf / inf bounds: never out
            t = th[j] + inc[j]
            n_out += (t < lower[j]) | (t > upper[j])
        if n_out:
            for b in range(bounded.shape[0]):
                i = bounded[b]
                t = th[i] + inc[i]
                target = min(max(t, lower[i]), upper[i])  # np.clip
                excess = t - target
                for j in range(n_params):
                    inc[j] -= gamma_ratio[i, j] * excess
        for j in range(n_params):
            t = th[j] + inc[j]
            # the final clip: np.maximum / np.minimum (no NaN handling needed here)
            if t < lower[j]:
                t = lower[j]
            if t > upper[j]:
                t = upper[j]
            th[j] = t
        # -- plant: n_substeps semi-implicit Euler steps with f held --
        for _ in range(n_substeps):
            for i in range(n_dof):
                vi = vr[i]
                load = viscous[i] * vi
                load += sqrt_coef[i] * math.copysign(math.sqrt(abs(vi)), vi)
                load += amp[i] * math.sin(w_plant[i] * qr[i] + shift[i])
                v_free = vi + h_inv_m[i] * (f[i] - load)
                lo = -h_inv_m[i] * fc_neg[i]
                hi = h_inv_m[i] * fc_pos[i]
                c = v_free if v_free > lo else lo
                c = c if c < hi else hi
                v_new = v_free - c
                qr[i] = qr[i] + h * v_new
                vr[i] = v_new
        bad = False
        for i in range(n_dof):
            if not abs(vr[i]) < _V_DIVERGED:
                bad = True
        if bad:
            diverged_at[r] = k
            break
    for i in range(n_dof):
        q[r, i] = qr[i]
        v[r, i] = vr[i]
    for j in range(n_params):
        theta[r, j] = th[j]


@njit(cache=True)
def closed_loop_serial(
    q, v, theta, q_d, dq_d, ddq_d,
    lam, k_v, w_ctl, inv_v_eps, dt, gamma_inv, lower, upper, bounded, gamma_ratio,
    h, n_substeps, h_inv_m, viscous, sqrt_coef, amp, shift, w_plant, fc_pos, fc_neg,
    diverged_at,
):  # fmt: skip
    """All runs one after the other on one thread; q, v, theta updated in place."""
    for r in range(q.shape[0]):
        _run_one(
            r, q, v, theta, q_d, dq_d, ddq_d,
            lam, k_v, w_ctl, inv_v_eps, dt, gamma_inv, lower, upper, bounded, gamma_ratio,
            h, n_substeps, h_inv_m, viscous, sqrt_coef, amp, shift, w_plant, fc_pos, fc_neg,
            diverged_at,
        )  # fmt: skip


@njit(cache=True, parallel=True)
def closed_loop_parallel(
    q, v, theta, q_d, dq_d, ddq_d,
    lam, k_v, w_ctl, inv_v_eps, dt, gamma_inv, lower, upper, bounded, gamma_ratio,
    h, n_substeps, h_inv_m, viscous, sqrt_coef, amp, shift, w_plant, fc_pos, fc_neg,
    diverged_at,
):  # fmt: skip
    """The same, runs spread over numba's threads (prange); results identical to serial."""
    for r in prange(q.shape[0]):
        _run_one(
            r, q, v, theta, q_d, dq_d, ddq_d,
            lam, k_v, w_ctl, inv_v_eps, dt, gamma_inv, lower, upper, bounded, gamma_ratio,
            h, n_substeps, h_inv_m, viscous, sqrt_coef, amp, shift, w_plant, fc_pos, fc_neg,
            diverged_at,
        )  # fmt: skip


def plant_constants(params, dt: float, n_substeps: int) -> dict[str, np.ndarray | float | int]:
    """Per-axis constants of the sub-step, computed as PlantSim computes them.

    Refuses a plant with effects the reference loop does not implement.
    """
    if params.mechanism not in ("xy_table", "independent"):
        msg = f"reference loop: diagonal mechanisms only, got {params.mechanism!r}"
        raise ValueError(msg)
    a = {n: np.array([getattr(ax, n) for ax in params.axes], dtype=float) for n in _FIELDS}
    for name in _MUST_BE_ZERO:
        if np.any(a[name] != 0):
            msg = f"reference loop: {name} must be 0 (not implemented), got {a[name]}"
            raise ValueError(msg)
    for name in ("coulomb", "sqrt", "viscous", "periodic_sin", "periodic_cos"):
        if np.any(a[name + "_pos"] != a[name + "_neg"]):
            msg = f"reference loop: {name} must be direction-independent"
            raise ValueError(msg)
    if np.any(np.isfinite(a["stiffness"])) or np.any(np.isfinite(a["force_limit"])):
        msg = "reference loop: rigid transmissions and no force limit only"
        raise ValueError(msg)
    h = float(dt) / n_substeps
    # load-side mass as PlantSim._set_fields: (m_x + m_y) + b_x on the x carriage
    m_load = np.copy(a["mass"])
    if params.mechanism == "xy_table":
        m_load[0] += a["mass"][1]
    m_load += a["rotor_inertia"]
    return {
        "h": h,
        "n_substeps": int(n_substeps),
        "h_inv_m": h / m_load,
        "viscous": a["viscous_pos"],
        "sqrt_coef": a["sqrt_pos"],
        # A_sin sin(w q) + A_cos cos(w q) = R sin(w q + psi), as the simulator evaluates it
        "amp": np.hypot(a["periodic_sin_pos"], a["periodic_cos_pos"]),
        "shift": np.arctan2(a["periodic_cos_pos"], a["periodic_sin_pos"]),
        "w_plant": a["spatial_frequency"],
        "fc_pos": a["coulomb_pos"],
        "fc_neg": a["coulomb_neg"],
    }


def controller_constants(controller) -> dict[str, np.ndarray | float]:
    """Gains of a SlotineLiController (cartesian model, 6 columns per axis)."""
    structure, gains = controller.structure, controller.gains
    cartesian = structure.mechanism == "cartesian"
    if not cartesian or structure.direction_dependent or not structure.periodic:
        msg = "reference loop: cartesian, direction-independent model with periodic columns only"
        raise ValueError(msg)
    for name in ("lam", "k_v"):
        m = getattr(gains, name)
        if np.count_nonzero(m - np.diag(np.diag(m))):
            msg = f"reference loop: {name} must be diagonal"
            raise ValueError(msg)
    g = np.ascontiguousarray(gains.gamma_inv)
    if not np.array_equal(g, g.T):
        msg = "reference loop: gamma_inv must be exactly symmetric (rows read as columns)"
        raise ValueError(msg)
    if not controller.adapt:
        msg = "reference loop: adaptation on only"
        raise ValueError(msg)
    n = structure.n_params
    lower, upper = controller.bounds if controller.bounds is not None else (None, None)
    lower = np.full(n, -np.inf) if lower is None else np.asarray(lower, dtype=float)
    upper = np.full(n, np.inf) if upper is None else np.asarray(upper, dtype=float)
    bounded = np.flatnonzero(np.isfinite(lower) | np.isfinite(upper))
    return {
        "lam": np.diag(gains.lam).copy(),
        "k_v": np.diag(gains.k_v).copy(),
        "w_ctl": np.asarray(structure.spatial_frequency, dtype=float),
        "inv_v_eps": 1.0 / structure.v_eps,  # smooth_sign multiplies by 1 / v_eps
        "dt": float(controller.dt),
        "gamma_inv": g,
        "lower": lower,
        "upper": upper,
        "bounded": bounded.astype(np.int64),
        # gamma_ratio[i, j] = Gamma^-1[j, i] / Gamma^-1[i, i], as the package divides
        "gamma_ratio": np.ascontiguousarray((g / np.diag(g)[None, :]).T),
    }


_FIELDS = (
    "mass", "rotor_inertia", "coulomb_pos", "coulomb_neg", "sqrt_pos", "sqrt_neg",
    "viscous_pos", "viscous_neg", "periodic_sin_pos", "periodic_sin_neg", "periodic_cos_pos",
    "periodic_cos_neg", "spatial_frequency", "stribeck_pos", "stribeck_neg", "saturating_pos",
    "saturating_neg", "offset", "periodic2_sin", "periodic2_cos", "backlash", "actuator_lag",
    "encoder_resolution", "force_noise", "velocity_noise", "stiffness", "force_limit",
)  # fmt: skip
_MUST_BE_ZERO = (
    "stribeck_pos", "stribeck_neg", "saturating_pos", "saturating_neg", "offset",
    "periodic2_sin", "periodic2_cos", "backlash", "actuator_lag", "encoder_resolution",
    "force_noise", "velocity_noise",
)  # fmt: skip


def run_reference(
    plant: dict, ctl: dict, q0: np.ndarray, dq0: np.ndarray, theta0: np.ndarray,
    q_d: np.ndarray, dq_d: np.ndarray, ddq_d: np.ndarray, *, parallel: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Final (q, dq, theta_hat) after len(q_d) control periods, and diverged_at (-1: never).

    q0, dq0 (n_runs, n_dof), theta0 (n_runs, n_params); q_d, dq_d, ddq_d (n_steps, n_dof)
    sampled at the control instants, as plant.sim.simulate samples them.
    """
    q = np.array(q0, dtype=float, order="C")
    v = np.array(dq0, dtype=float, order="C")
    theta = np.array(theta0, dtype=float, order="C")
    diverged_at = np.full(q.shape[0], -1, dtype=np.int64)
    fn = closed_loop_parallel if parallel else closed_loop_serial
    fn(
        q, v, theta,
        np.ascontiguousarray(q_d), np.ascontiguousarray(dq_d), np.ascontiguousarray(ddq_d),
        ctl["lam"], ctl["k_v"], ctl["w_ctl"], ctl["inv_v_eps"], ctl["dt"], ctl["gamma_inv"],
        ctl["lower"], ctl["upper"], ctl["bounded"], ctl["gamma_ratio"],
        plant["h"], plant["n_substeps"], plant["h_inv_m"], plant["viscous"], plant["sqrt_coef"],
        plant["amp"], plant["shift"], plant["w_plant"], plant["fc_pos"], plant["fc_neg"],
        diverged_at,
    )  # fmt: skip
    return q, v, theta, diverged_at
