"""Tests of estimator.identify: offline identification of recordings.

Figures measured on this machine (seeded), with the margins the asserts use:

* noise-free multi-sine, all 12 columns of a 2-axis merged model: every parameter
  within 1.7e-4 relative (assert 1e-3);
* chunked = one-piece: theta within 1e-14 relative, covariance 5e-12 (assert 1e-9);
* white force noise, 40 seeds: empirical std / reported std = 0.75 ... 0.94 (the
  AR(1) inflation over-corrects band-limited white noise; assert 0.6 ... 1.15);
* PD-controlled plant with the merged model's exact force law (own integrator, below)
  with seeded force noise and a 1 um encoder, zero-order-hold alignment on, worst of
  6 seeds: inertia within 0.08 %, Coulomb 2.9 %, viscous 1.6 %, periodic 0.008 N,
  the friction curve 1.7 % over the motion's speeds; sqrt is poorly excited by this
  motion (excitation 0.005, collinear with Coulomb and viscous) and off by up to 33 %
  (asserted on seed 0: inertia 0.5 %, Coulomb 5 %, viscous 3 %, periodic 0.03 N,
  curve 3 %, sqrt within a factor 0.4 ... 1.6);
* plant.sim XY-table under the Slotine-Li controller with adaptation off (a PD law):
  inertia 0.17 %, Coulomb 1.7 %, viscous 0.9 %, periodic 0.02 N, sqrt 12 %;
* EMPS (Janot, Gautier, Brunot 2019): M, Fv, Fc, offset within 0.5 % of the published
  IDIM-LS values; relative force error 4.00 % (published 4.08 %) and cross-test on the
  PULSES record 5.76 % (published 5.98 %).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from estimator.identify import (
    FilterSettings,
    IdentificationStream,
    RegressorSpec,
    identify,
    identify_run,
    identify_windows,
    regression_data,
    relative_force_error,
    track,
)
from estimator.regressor import ModelStructure
from estimator.terms import OFFSET

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"
NAMES = ("inertia", "coulomb", "sqrt", "viscous", "periodic_sin", "periodic_cos")


def multisine(duration: float = 20.0, dt: float = 1e-3, n_dof: int = 2, seed: int = 0):
    """Analytic q, dq, ddq (n, n_dof): four sines per axis with seeded phases."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration / dt)) * dt
    w = 2.0 * np.pi * np.array([0.23, 0.61, 1.17, 1.9])
    arg = t[:, None, None] * w + rng.uniform(0.0, 2.0 * np.pi, (n_dof, w.size))
    amp = 0.1 / w.size
    q = np.sum(amp * np.sin(arg), -1)
    dq = np.sum(amp * w * np.cos(arg), -1)
    ddq = -np.sum(amp * w * w * np.sin(arg), -1)
    return t, q, dq, ddq


STRUCTURE = ModelStructure(axis_names=("x", "y"), spatial_frequency=(50.0, 50.0))
THETA = np.array([20.0, 5.0, 2.0, 30.0, 1.5, -0.8, 8.0, 4.0, 1.0, 15.0, 0.6, 0.4])
SINGLE = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)


@pytest.fixture(scope="module")
def record() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """20 s, 2 axes, 1 kHz, exact inverse dynamics plus 0.5 N white force noise."""
    t, q, dq, ddq = multisine()
    f = STRUCTURE.regressor(q, dq, dq, ddq) @ THETA
    f = f + np.random.default_rng(1).normal(0.0, 0.5, f.shape)
    return t, q, f


def test_noise_free_record_gives_the_parameters() -> None:
    t, q, dq, ddq = multisine()
    f = STRUCTURE.regressor(q, dq, dq, ddq) @ THETA
    res = identify(t, q, f, STRUCTURE)
    assert res.labels == STRUCTURE.param_labels
    np.testing.assert_allclose(res.theta, THETA, rtol=1e-3)
    assert res.relative_error < 1e-4
    assert res.units[:4] == ("kg", "N", "N (s/m)^0.5", "N s/m")


def test_batch_equals_least_squares_on_the_prepared_samples(record) -> None:
    t, q, f = record
    res = identify(t, q, f, STRUCTURE)
    data = regression_data(t, q, f, STRUCTURE)
    assert data.y.shape == (res.n_samples, 2, 12)
    y = data.y.reshape(-1, 12)
    theta, *_ = np.linalg.lstsq(y, data.f.reshape(-1), rcond=None)
    # normal equations vs QR on the ill-conditioned sqrt column: 2e-9 measured
    np.testing.assert_allclose(res.theta, theta, rtol=1e-7)
    e = data.f - np.einsum("nkp,p->nk", data.y, theta)
    np.testing.assert_allclose(
        res.relative_error, np.linalg.norm(e) / np.linalg.norm(data.f), rtol=1e-7
    )
    # an axis at rest is out of its own fit: its rows are zero, and its RMS counts the rest
    assert data.moving.shape == data.f.shape
    assert np.all(e[~data.moving] == 0.0)
    np.testing.assert_allclose(res.residual_rms,
                               np.sqrt(np.sum(e**2, axis=0) / data.moving.sum(axis=0)),
                               rtol=1e-7)
    # covariance: per axis kappa sigma^2 (Y^T Y)^-1 (the axes are decoupled here)
    for i, axis in enumerate(("x", "y")):
        cols = [res.labels.index(f"{n}_{axis}") for n in NAMES]
        yi = data.y[:, i][:, cols]
        ei = e[:, i]
        rho = np.clip(np.sum(ei[1:] * ei[:-1]) / np.sum(ei**2), 0.0, 0.99)
        kappa = (1 + rho) / (1 - rho)
        n_i = int(data.moving[:, i].sum())  # the axis's own fitted samples
        cov = kappa * np.sum(ei**2) / (n_i - 6) * np.linalg.inv(yi.T @ yi)
        np.testing.assert_allclose(res.covariance[np.ix_(cols, cols)], cov, rtol=1e-6)
        np.testing.assert_allclose(res.inflation[i], kappa, rtol=1e-7)  # RSS from sums
    assert res.t_start == pytest.approx(t[0] + FilterSettings().edge_margin(1e-3))


def test_chunked_processing_equals_one_piece(record) -> None:
    t, q, f = record
    kw = {"window": 3.0, "forgetting_time": 2.0, "output_period": 0.25}
    whole = identify_run(t, q, f, STRUCTURE, chunk_size=len(t), **kw)
    for chunk in (97, 1000, 7777):  # 97 is shorter than the filters' overlap
        part = identify_run(t, q, f, STRUCTURE, chunk_size=chunk, **kw)
        np.testing.assert_allclose(part.batch.theta, whole.batch.theta, rtol=1e-9)
        # the covariance uses RSS from sums (cancellation): 1e-9 measured
        np.testing.assert_allclose(part.batch.covariance, whole.batch.covariance, rtol=1e-7)
        np.testing.assert_array_equal(part.windows.t_start, whole.windows.t_start)
        np.testing.assert_allclose(part.windows.theta, whole.windows.theta, rtol=1e-9)
        np.testing.assert_allclose(part.windows.covariance, whole.windows.covariance, rtol=1e-7)
        np.testing.assert_array_equal(part.trajectory.t, whole.trajectory.t)
        np.testing.assert_allclose(
            part.trajectory.theta_hat, whole.trajectory.theta_hat, rtol=1e-9, atol=1e-9
        )
        np.testing.assert_allclose(
            part.trajectory.excitation, whole.trajectory.excitation, rtol=1e-9, atol=1e-12
        )


def test_unix_time_base_gives_the_same_estimates(record) -> None:
    t, q, f = record
    rel = identify_run(t, q, f, STRUCTURE, window=5.0, forgetting_time=None)
    unix = identify_run(1.7e9 + t, q, f, STRUCTURE, window=5.0, forgetting_time=None)
    # dt from 20 s of UNIX time carries 1e-8 relative rounding
    np.testing.assert_allclose(unix.batch.theta, rel.batch.theta, rtol=1e-6)
    np.testing.assert_allclose(unix.windows.t_start - 1.7e9, rel.windows.t_start, rtol=0, atol=1e-6)
    np.testing.assert_allclose(unix.windows.theta, rel.windows.theta, rtol=1e-6)


def test_recursive_estimate_is_exponentially_weighted_least_squares(record) -> None:
    t, q, f = record
    tau, period = 2.0, 0.5
    tr = track(t, q, f, STRUCTURE, forgetting_time=tau, output_period=period)
    data = regression_data(t, q, f, STRUCTURE)
    a = math.exp(-0.01 / tau)
    stride = 50
    r_mat, r_vec = np.zeros((12, 12)), np.zeros(12)
    expected = []
    for k in range(len(data.t)):  # reference loop over decimated samples (test only)
        y = data.y[k]
        r_mat = a * r_mat + y.T @ y
        r_vec = a * r_vec + y.T @ data.f[k]
        if k % stride == 0 and k >= 400:
            expected.append((k // stride, np.linalg.solve(r_mat, r_vec)))
    assert tr.theta_hat.shape == (len(range(0, len(data.t), stride)), 12)
    for j, theta in expected:
        np.testing.assert_allclose(tr.theta_hat[j], theta, rtol=1e-7, atol=1e-9)
    assert np.all((tr.excitation >= 0) & (tr.excitation <= 1))
    assert np.isinf(tr.variance[0]).all()  # one sample cannot fix 12 parameters
    assert np.all(np.isfinite(tr.variance[-10:]))


def test_growing_memory_trajectory_ends_at_the_batch_estimate(record) -> None:
    t, q, f = record
    run = identify_run(
        t, q, f, STRUCTURE, window=None, forgetting_time=math.inf, output_period=0.01
    )
    np.testing.assert_allclose(run.trajectory.theta_hat[-1], run.batch.theta, rtol=1e-9)
    batch_var = np.diagonal(run.batch.covariance)
    np.testing.assert_allclose(run.trajectory.variance[-1], batch_var, rtol=1e-7)
    np.testing.assert_allclose(run.trajectory.excitation[-1], run.batch.excitation, rtol=1e-9)
    assert run.trajectory.t[-1] == run.batch.t_end


def test_covariance_matches_the_spread_over_noise_seeds() -> None:
    t, q, dq, ddq = multisine(10.0, n_dof=1)
    theta = np.array([20.0, 5.0, 2.0, 30.0])
    f0 = SINGLE.regressor(q, dq, dq, ddq) @ theta
    est, std = [], []
    for seed in range(40):
        f = f0 + np.random.default_rng(100 + seed).normal(0.0, 2.0, f0.shape)
        res = identify(t, q, f, SINGLE)
        est.append(res.theta)
        std.append(res.std)
    ratio = np.std(est, axis=0, ddof=1) / np.mean(std, axis=0)
    # measured 0.75 ... 0.94: conservative, as the AR(1) inflation over-corrects
    # band-limited white noise; 40 seeds give about +-11 % sampling error on a std.
    assert np.all((ratio > 0.6) & (ratio < 1.15)), ratio
    # the mean over 40 seeds is unbiased within 3 standard errors
    bias = np.abs(np.mean(est, axis=0) - theta) / (np.std(est, axis=0, ddof=1) / np.sqrt(40))
    assert np.all(bias < 3.0), bias


def test_windows_see_a_step_between_them() -> None:
    t, q, dq, ddq = multisine(20.0, n_dof=1, seed=3)
    y = SINGLE.regressor(q, dq, dq, ddq)
    viscous = np.where(t < 10.0, 30.0, 45.0)
    theta_t = np.stack([np.full_like(t, 20.0), np.full_like(t, 5.0), 0 * t, viscous], axis=-1)
    f = np.einsum("nkp,np->nk", y, theta_t)
    w = identify_windows(t, q, f, SINGLE, window=5.0)
    assert w.n_windows == 4
    assert w.labels[3] == "viscous_x"
    np.testing.assert_allclose(w.theta[:, 3], [30.0, 30.0, 45.0, 45.0], rtol=0, atol=1.0)
    assert np.all(w.t_end < w.t_start + 5.0) and np.all(w.n_samples <= 500)
    assert w.covariance.shape == (4, 4, 4) and np.all(w.std > 0)


def test_excitation_tells_which_parameters_a_motion_cannot_separate() -> None:
    t, q, dq, ddq = multisine(10.0, n_dof=1)
    f = SINGLE.regressor(q, dq, dq, ddq) @ np.array([20.0, 5.0, 2.0, 30.0])
    baseline = identify(t, q, f, SINGLE)
    assert baseline.excitation[0] > 0.9 and np.all(baseline.excitation[1:] > 1e-3)
    # one direction at one speed: no acceleration, Coulomb / sqrt / viscous collinear
    q = (0.05 * t)[:, None]
    f = np.full_like(q, 5.0 + 30.0 * 0.05)
    reference = baseline.column_mean_square  # a healthy run's, as the monitor would
    res = identify(t, q, f, SINGLE, excitation_reference=reference)
    assert np.all(res.excitation < 1e-3)
    assert np.isfinite(res.theta).all()


def test_subset_of_labels_with_an_offset_term() -> None:
    t, q, dq, ddq = multisine(10.0, n_dof=2)
    spec = RegressorSpec(
        structure=STRUCTURE,
        labels=("viscous_y", "inertia_x", "inertia_y", "coulomb_x"),
        terms=(OFFSET.on("y"),),
    )
    assert spec.param_labels == ("inertia_x", "coulomb_x", "inertia_y", "viscous_y", "offset_y")
    truth = np.array([20.0, 5.0, 8.0, 15.0, -2.0])
    f = spec.columns(q, dq, ddq) @ truth
    res = identify(t, q, f, spec)
    np.testing.assert_allclose(res.theta, truth, rtol=1e-3)
    assert res.to_dict()["offset_y"] == pytest.approx(-2.0, rel=1e-3)
    assert res.units == ("kg", "N", "kg", "N s/m", "N")


def test_zero_order_hold_averages_consecutive_forces() -> None:
    t, q, dq, ddq = multisine(5.0, n_dof=1)
    f = SINGLE.regressor(q, dq, dq, ddq) @ np.array([20.0, 5.0, 2.0, 30.0])
    f_avg = np.concatenate([f[:1], 0.5 * (f[1:] + f[:-1])])
    held = regression_data(t, q, f, SINGLE, filters=FilterSettings(zero_order_hold=True))
    manual = regression_data(t, q, f_avg, SINGLE)
    np.testing.assert_allclose(held.f, manual.f, rtol=1e-12, atol=1e-12)


def test_revolute_axes_get_revolute_units() -> None:
    spec = RegressorSpec(structure=SINGLE, axis_units=("rad",), terms=(OFFSET,))
    assert spec.param_units == ("kg m^2", "N m", "N m (s/rad)^0.5", "N m s/rad", "N m")


# -- PD-controlled plants ------------------------------------------------------------
PD_TRUE = {
    "x": {"inertia": 20.0, "coulomb": 5.0, "sqrt": 2.0, "viscous": 30.0, "periodic_sin": 1.5,
          "periodic_cos": -0.8},
    "y": {"inertia": 8.0, "coulomb": 4.0, "sqrt": 1.0, "viscous": 15.0, "periodic_sin": 0.6,
          "periodic_cos": 0.4},
}  # fmt: skip
W_P, V_EPS = 50.0, 1e-3


def simulate_pd(seed: int, duration: float = 20.0, dt: float = 1e-3, n_sub: int = 5):
    """Two independent axes with the merged model's exact force law,

        m ddq = f + w - (coulomb + sqrt |dq|^0.5) tanh(dq / v_eps) - viscous dq
                - periodic_sin sin(w_p q) - periodic_cos cos(w_p q),

    w a seeded white force disturbance (0.5 N per period, not recorded), a 1 um
    encoder, under the PD law f = kp (q_d - q) + kd (dq_d - dq_encoder) at 1 kHz with
    zero-order hold, integrated by semi-implicit Euler with 5 sub-steps. Test fixture
    only (a loop over time, pure Python floats).
    """
    rng = np.random.default_rng(seed)
    n = round(duration / dt)
    t = np.arange(n) * dt
    w = 2.0 * np.pi * np.array([0.23, 0.61, 1.17, 1.9])
    arg = t[:, None, None] * w + rng.uniform(0.0, 2.0 * np.pi, (2, 4))
    amp = np.array([0.12, 0.08])[:, None] / 4
    q_d = np.sum(amp * np.sin(arg), -1)
    dq_d = np.sum(amp * w * np.cos(arg), -1)
    kp, kd = (8000.0, 3000.0), (400.0, 150.0)
    pars = (PD_TRUE["x"], PD_TRUE["y"])
    noise = rng.normal(0.0, 0.5, (n, 2))
    q_log, f_log = np.empty((n, 2)), np.empty((n, 2))
    h = dt / n_sub
    for i, p in enumerate(pars):  # the axes are independent
        qi, vi = float(q_d[0, i]), float(dq_d[0, i])
        q_prev = None
        for k in range(n):
            q_meas = round(qi / 1e-6) * 1e-6
            dq_meas = 0.0 if q_prev is None else (q_meas - q_prev) / dt
            q_prev = q_meas
            fk = kp[i] * (q_d[k, i] - q_meas) + kd[i] * (dq_d[k, i] - dq_meas)
            q_log[k, i], f_log[k, i] = q_meas, fk
            force = fk + noise[k, i]
            for _ in range(n_sub):
                friction = (p["coulomb"] + p["sqrt"] * math.sqrt(abs(vi))) * math.tanh(vi / V_EPS)
                friction += p["viscous"] * vi + p["periodic_sin"] * math.sin(W_P * qi)
                friction += p["periodic_cos"] * math.cos(W_P * qi)
                vi += h * (force - friction) / p["inertia"]
                qi += h * vi
    return t, q_log, f_log


def _friction_curve(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    coulomb, sqrt, viscous = theta
    return coulomb + sqrt * np.sqrt(v) + viscous * v


def test_pd_recording_gives_the_parameters() -> None:
    t, q, f = simulate_pd(seed=0)
    structure = ModelStructure(axis_names=("x", "y"), spatial_frequency=(W_P, W_P), v_eps=V_EPS)
    # the fixture holds f over each period: align it (without, viscous -1.4 %)
    res = identify(t, q, f, structure, filters=FilterSettings(zero_order_hold=True))
    est = res.to_dict()
    for axis in ("x", "y"):
        p = PD_TRUE[axis]
        assert est[f"inertia_{axis}"] == pytest.approx(p["inertia"], rel=0.005)
        assert est[f"coulomb_{axis}"] == pytest.approx(p["coulomb"], rel=0.05)
        assert est[f"viscous_{axis}"] == pytest.approx(p["viscous"], rel=0.03)
        assert 0.4 * p["sqrt"] < est[f"sqrt_{axis}"] < 1.6 * p["sqrt"]
        for name in ("periodic_sin", "periodic_cos"):
            assert est[f"{name}_{axis}"] == pytest.approx(p[name], abs=0.03)
        v = np.linspace(0.01, np.abs(np.gradient(q[:, "xy".index(axis)], t)).max(), 50)
        hat = _friction_curve(np.array([est[f"{n}_{axis}"] for n in NAMES[1:4]]), v)
        true = _friction_curve(np.array([p[n] for n in NAMES[1:4]]), v)
        np.testing.assert_allclose(hat, true, rtol=0.03)  # measured 1.7 % (6 seeds)
    assert res.excitation[res.labels.index("sqrt_x")] < 0.05  # why sqrt is loose


@pytest.mark.slow
def test_plant_sim_recording_under_pd_control(tmp_path: Path) -> None:
    """The project's simulator, XY-table, Slotine-Li with adaptation off = PD law;
    the recording goes through the file format before identification."""
    from estimator.slotine_li import SlotineLiController, SlotineLiGains
    from plant.model import mass_matrix, xy_table
    from plant.recording import Samples, read_recording, write_recording
    from plant.sim import PlantSim, simulate
    from plant.trajectories import MultiSine

    params = xy_table()
    w_p = params.axes[0].spatial_frequency
    structure = ModelStructure(axis_names=("x", "y"), spatial_frequency=(w_p, w_p))
    traj = MultiSine(
        amplitude=(0.15, 0.15), frequencies=(0.23, 0.61, 1.17, 1.9), center=(0.5, 0.5), seed=3
    )
    q0, dq0, _ = traj.sample(np.zeros(1))
    sim = PlantSim(params, q0=q0[0], dq0=dq0[0], seed=1)
    gains = SlotineLiGains(lam=30.0, k_v=[400.0, 150.0], gamma_inv=np.ones(12), n_dof=2)
    pd = SlotineLiController(structure, gains, dt=sim.dt, theta0=np.zeros(12), adapt=False)
    res = simulate(sim, pd, traj, 20.0)
    mass = np.diag(mass_matrix(params, q0[0]))
    truth = {}
    for i, a in enumerate(("x", "y")):
        ax = params.axis(a)
        truth |= {f"inertia_{a}": mass[i], f"coulomb_{a}": ax.coulomb_pos, f"sqrt_{a}": ax.sqrt_pos,
                  f"viscous_{a}": ax.viscous_pos, f"periodic_sin_{a}": ax.periodic_sin_pos,
                  f"periodic_cos_{a}": ax.periodic_cos_pos}  # fmt: skip
    extra = {f"theta_true_{k}": np.full(res.t.shape, v) for k, v in truth.items()}
    samples = Samples(t=res.t, q=res.q[0], f=res.f[0], v=res.v[0], q_ref=res.q_ref[0],
                      axis_names=res.axis_names, extra=extra, source="plant.sim")  # fmt: skip
    path = tmp_path / "pd.parquet"
    write_recording(samples, path)
    rec = read_recording(path)
    est = identify(rec.t, rec.q, rec.f, structure).to_dict()
    for label, value in truth.items():
        assert rec.extra[f"theta_true_{label}"][0] == value
        name = label.rsplit("_", 1)[0]
        if name.startswith("periodic"):
            assert est[label] == pytest.approx(value, abs=0.06), label  # measured 0.02 N
        else:
            rel = {"inertia": 0.005, "coulomb": 0.05, "sqrt": 0.3, "viscous": 0.03}[name]
            assert est[label] == pytest.approx(value, rel=rel), label


# -- EMPS: the published IDIM-LS figures ---------------------------------------------
EMPS_PUBLISHED = {
    "inertia_x": 95.1089,
    "viscous_x": 203.5034,
    "coulomb_x": 20.3935,
    "offset_x": -3.1648,
}


def emps_figures() -> dict[str, float]:
    """Identify DATA_EMPS ([ddq, dq, sign(dq), 1]) and cross-test on DATA_EMPS_PULSES."""
    from plant.datasets import read_emps

    est = read_emps(REAL / "emps" / "DATA_EMPS.mat")
    val = read_emps(REAL / "emps" / "DATA_EMPS_PULSES.mat")
    # v_eps = 1e-4 m/s: 0.1 % of the peak speed, a sign(dq) for these motions.
    structure = ModelStructure(
        axis_names=("x",), spatial_frequency=(1.0,), periodic=False, v_eps=1e-4
    )
    spec = RegressorSpec(
        structure=structure, labels=("inertia_x", "coulomb_x", "viscous_x"), terms=(OFFSET,)
    )
    res = identify(est.t, est.q, est.f, spec)
    cross = relative_force_error(val.t, val.q, val.f, res.theta, spec)
    return {**res.to_dict(), "relative_error": res.relative_error, "cross_test_error": cross}


@pytest.mark.skipif(not (REAL / "emps").is_dir(), reason=f"EMPS data not found at {REAL / 'emps'}")
def test_emps_matches_the_published_identification() -> None:
    fig = emps_figures()
    print(
        "\nEMPS IDIM-LS: "
        + ", ".join(f"{k} {fig[k]:.4f} (published {v})" for k, v in EMPS_PUBLISHED.items())
        + f"; relative error {100 * fig['relative_error']:.2f} % (published 4.08 %), "
        f"cross-test {100 * fig['cross_test_error']:.2f} % (published 5.98 %)"
    )
    for label, value in EMPS_PUBLISHED.items():
        assert fig[label] == pytest.approx(value, rel=0.02), label
    assert fig["relative_error"] < 0.045  # measured 4.00 %
    assert fig["cross_test_error"] < 0.065  # measured 5.76 %


@pytest.mark.skipif(
    not (REAL / "kuka_kr300_weigand").is_dir(), reason=f"KUKA data not found at {REAL}"
)
def test_kuka_recording_is_identified_axis_by_axis() -> None:
    """Six independent axes (no coupling, no gravity model): the rigid per-axis model
    leaves 10-31 % relative error, as SOURCE.md's rough check (16-18 % on axis 1)."""
    from plant.datasets import read_kuka

    rec = read_kuka(REAL / "kuka_kr300_weigand" / "recording_2020-10-21_10s_FF_A_08ms.mat")
    structure = ModelStructure(
        axis_names=rec.axis_names, spatial_frequency=(1.0,) * 6, periodic=False
    )
    labels = tuple(x for x in structure.param_labels if not x.startswith("sqrt"))
    spec = RegressorSpec(
        structure=structure, labels=labels, terms=(OFFSET,), axis_units=rec.axis_units
    )
    res = identify(rec.t, rec.q, rec.f, spec)
    assert res.units[0] == "kg m^2"
    assert np.all(res.relative_error_axis < 0.35)  # measured 0.10 ... 0.31
    # axis 1: 2027 kg m^2 on the link side = SOURCE.md's 7.9 (motor torque) * u = 256.9
    assert res.to_dict()["inertia_a1"] == pytest.approx(7.9 * 256.857, rel=0.05)


# -- bad input -----------------------------------------------------------------------
def _good():
    t, q, dq, ddq = multisine(3.0, n_dof=1)
    return t, q, 20.0 * ddq


def _one_dimensional(t, q, f):
    return t, q[:, 0], f


def _two_axes(t, q, f):
    return t, np.hstack([q, q]), f


def _nan_force(t, q, f):
    return t, q, np.where(np.arange(len(t))[:, None] == 5, np.nan, f)


def _time_jump(t, q, f):
    return np.where(np.arange(len(t)) >= 1500, t + 0.0005, t), q, f


def _reversed(t, q, f):
    return t[::-1], q, f


def _short(t, q, f):
    return t[:300], q[:300], f[:300]


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (_one_dimensional, r"q must have 2 dimension\(s\)"),
        (_two_axes, r"q must have shape \(n_samples, n_dof\) = \(3000, 1\)"),
        (_nan_force, r"f must be finite, got nan at sample 5 \(0-based\), axis 'x'"),
        (_time_jump, r"regular steps of dt.*between samples 1499 and 1500"),
        (_reversed, "t must increase"),
        (_short, "recording too short for identification"),
    ],
)
def test_bad_records_are_refused(change, match) -> None:
    t, q, f = change(*_good())
    with pytest.raises(ValueError, match=match):
        identify(t, q, f, SINGLE)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"cutoff": -1.0}, "cutoff must be > 0"),
        ({"order": 0}, "order must be an integer in 1..8"),
        ({"decimation": 0}, "decimation must be an integer >= 1"),
        ({"decimation": 2.5}, "decimation must be an integer"),
        ({"parallel_cutoff": 1.5}, r"parallel_cutoff must be in \(0, 1\]"),
    ],
)
def test_bad_filter_settings(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        FilterSettings(**kwargs)


def test_cutoff_too_high_for_the_sampling_period() -> None:
    t, q, f = _good()
    with pytest.raises(
        ValueError,
        match=r"t: sampling period 0.001 s is too coarse for a position cutoff of 200 Hz",
    ):
        identify(t, q, f, SINGLE, filters=FilterSettings(cutoff=200.0))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"labels": ("inertia_z",)}, ValueError, r"labels \['inertia_z'\] are not in the model"),
        ({"labels": ("inertia_x", "inertia_x")}, ValueError, "labels must be unique"),
        ({"labels": ()}, ValueError, "nothing to fit"),
        ({"terms": ("offset",)}, TypeError, "terms must be Term objects"),
        ({"axis_units": ("deg",)}, ValueError, "axis_units must be one of"),
        (
            {"terms": (dataclasses.replace(OFFSET, name="viscous"),)},
            ValueError,
            r"\['viscous_x'\] appear twice",
        ),
    ],
)
def test_bad_regressor_spec(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        RegressorSpec(structure=SINGLE, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"window": 0.0}, "window must be > 0"),
        ({"forgetting_time": -1.0}, "forgetting_time must be > 0"),
        ({"output_period": 0.0}, "output_period must be > 0"),
        ({"excitation_reference": np.ones(3)}, r"excitation_reference must have shape \(4,\)"),
        ({"dt": 0.0}, "dt must be > 0"),
    ],
)
def test_bad_stream_options(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        IdentificationStream(SINGLE, **{"dt": 1e-3, **kwargs})


def test_stream_refuses_a_gap_between_chunks_and_use_after_finish() -> None:
    t, q, f = _good()
    stream = IdentificationStream(SINGLE, dt=1e-3)
    stream.update(t[:1000], q[:1000], f[:1000])
    with pytest.raises(ValueError, match="between samples 999 and 1000"):
        stream.update(t[1001:], q[1001:], f[1001:])
    bad = f[1000:1100].copy()
    bad[7] = np.inf
    with pytest.raises(ValueError, match=r"f must be finite, got inf at sample 1007 \(0-based\)"):
        stream.update(t[1000:1100], q[1000:1100], bad)
    stream.update(t[1000:], q[1000:], f[1000:])
    stream.finish()
    with pytest.raises(RuntimeError, match="update after finish"):
        stream.update(t[:10], q[:10], f[:10])


def test_relative_force_error_checks_theta() -> None:
    t, q, f = _good()
    with pytest.raises(ValueError, match=r"theta must have shape \(4,\)"):
        relative_force_error(t, q, f, np.ones(3), SINGLE)
    with pytest.raises(TypeError, match="spec must be a RegressorSpec or a ModelStructure"):
        identify(t, q, f, "cartesian")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="chunk_size must be an integer >= 1"):
        identify(t, q, f, SINGLE, chunk_size=0)


def _two_sine_record(seconds: float = 12.0):
    s = ModelStructure(axis_names=("x",), spatial_frequency=(1.0,), periodic=False)
    t = np.arange(0.0, seconds, 0.001)
    q = (0.1 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * np.sin(2 * np.pi * 2.1 * t))[:, None]
    dq = np.gradient(q, t, axis=0)
    ddq = np.gradient(dq, t, axis=0)
    f = s.regressor(q, dq, dq, ddq) @ np.array([4.0, 5.0, 0.0, 20.0])
    f = f + np.random.default_rng(0).normal(0.0, 0.3, f.shape)
    return s, t, q, f


def test_overlapping_windows_are_the_sums_of_their_steps() -> None:
    s, t, q, f = _two_sine_record()

    def windows(chunk: int, **kw):
        st = IdentificationStream(s, dt=0.001, forgetting_time=None, **kw)
        for k in range(0, t.size, chunk):
            st.update(t[k:k + chunk], q[k:k + chunk], f[k:k + chunk])
        return st.finish().windows

    plain = windows(2500, window=2.0)
    over = windows(2500, window=2.0, window_step=0.5)
    # one window every 0.5 s, each over 2 s: every 4th is a non-overlapping window
    # 12 s: 4 * 5 + 1 windows, less the one whose last step the record's end cuts short
    assert (plain.t_start.size, over.t_start.size) == (6, 20)
    np.testing.assert_allclose(over.theta[::4], plain.theta[:5], rtol=1e-9, atol=1e-9)
    # 2 s of decimated samples (10 ms apart) each; the first starts after the edge margin
    np.testing.assert_allclose((over.t_end - over.t_start)[1:], 1.99, atol=1e-9)
    np.testing.assert_allclose(np.diff(over.t_start)[1:], 0.5, atol=1e-9)
    # handed over as they complete (a service's chunks): the same windows, none twice
    st = IdentificationStream(s, dt=0.001, forgetting_time=None, window=2.0, window_step=0.5)
    parts = []
    for k in range(0, t.size, 1700):
        st.update(t[k:k + 1700], q[k:k + 1700], f[k:k + 1700])
        parts.append(st.take_windows().theta)
    parts.append(st.finish().windows.theta)
    np.testing.assert_allclose(np.concatenate(parts), over.theta, rtol=1e-9, atol=1e-9)


def test_window_step_must_divide_the_window() -> None:
    s, *_ = _two_sine_record(1.0)
    with pytest.raises(ValueError, match="whole number of window_step"):
        IdentificationStream(s, dt=0.001, window=1.0, window_step=0.3)
    with pytest.raises(ValueError, match="window_step must be > 0"):
        IdentificationStream(s, dt=0.001, window=1.0, window_step=-0.5)


def _moves_with_rests(seed: int = 0, n_moves: int = 16, move: float = 1.0,
                      dwell: float = 0.8, dt: float = 1e-3):
    """Point-to-point moves (1 s, cycloidal) with 0.8-s rests, 1 axis; at each rest the
    controller holds a force of 1-6 N in the direction of the move just made (friction
    at rest balances it: any force below breakaway holds the axis)."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(n_moves * (move + dwell) / dt)) * dt
    q, dq, ddq, held = (np.zeros_like(t) for _ in range(4))
    pos = 0.0
    for k in range(n_moves):
        t0 = k * (move + dwell)
        d = rng.uniform(0.05, 0.3) * (1 if k % 2 == 0 else -1)
        m = (t >= t0) & (t < t0 + move)
        u = (t[m] - t0) / move
        q[m] = pos + d * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
        dq[m] = d / move * (1 - np.cos(2 * np.pi * u))
        ddq[m] = d / move**2 * 2 * np.pi * np.sin(2 * np.pi * u)
        pos += d
        rest = (t >= t0 + move) & (t < t0 + move + dwell)
        q[rest] = pos
        held[rest] = np.sign(d) * rng.uniform(1.0, 6.0)
    return t, q[:, None], dq[:, None], ddq[:, None], held[:, None]


def test_samples_at_rest_are_left_out_of_the_fit() -> None:
    """Measured (seeds 0-3): with the rests left out (the default, 3 v_eps) the relative
    force error is 0.48-0.55 % and the Coulomb std 0.013-0.014 N; fitting the rests too
    (rest_speed = 0) gives 30-36 % and 3.4-3.6 N: the held force is no function of the
    state. 47 % of the fitted samples move (1 s moves of 1.8 s, less their slow ends)."""
    t, q, dq, ddq, held = _moves_with_rests()
    theta = np.array([4.0, 5.0, 0.0, 20.0])
    f = SINGLE.regressor(q, dq, dq, ddq) @ theta + held
    f = f + np.random.default_rng(1).normal(0.0, 0.2, f.shape)
    res = identify(t, q, f, SINGLE)
    assert FilterSettings().rest_speed_for(SINGLE.v_eps) == pytest.approx(3.0 * SINGLE.v_eps)
    np.testing.assert_allclose(res.theta[[0, 1, 3]], theta[[0, 1, 3]], rtol=0.01)
    assert res.relative_error < 0.01
    every = identify(t, q, f, SINGLE, filters=FilterSettings(rest_speed=0.0))
    assert every.relative_error > 0.2
    assert every.std[1] > 100.0 * res.std[1]  # measured 240 times
    moving = regression_data(t, q, f, SINGLE).moving
    assert 0.4 < moving.mean() < 0.55  # measured 0.469
    # the axis's own count of fitted samples: its RMS is over the moving samples only,
    # the white noise through the FIR's band (0.8 of the decimated Nyquist rate):
    # 0.2 N sqrt(0.8 / 10) = 0.057 N (measured 0.053 N)
    assert res.residual_rms[0] == pytest.approx(0.2 * math.sqrt(0.8 / 10), rel=0.15)


def test_rest_speed_must_be_a_speed() -> None:
    for bad in (-1.0, math.nan, math.inf, True, "3"):
        with pytest.raises(ValueError, match="rest_speed must be >= 0"):
            FilterSettings(rest_speed=bad)
    assert FilterSettings(rest_speed=0.002).rest_speed_for(1.0) == 0.002
