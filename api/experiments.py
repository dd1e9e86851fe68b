"""The experiments of the paper (seed section 4), reproduced on the simulated XY-table.

* Fig. 2 (section 4.3.1): circle tracking, y tracking error with and without
  adaptation, initial parameters at 80 % of nominal.
* Fig. 3 (section 4.3.2, the paper's experimental run): initial estimates zero on a
  plant that behaves like a real one (Stribeck and saturating friction, belt
  compliance, encoder quantization, force noise: :func:`plant.model.xy_table_realistic`);
  the estimates converge, a deterministic tracking error remains because the model
  leaves physics out.
* Fig. 4 (section 4.4.1): the y-axis Coulomb friction doubles at t = 8 s (a failing
  bearing); the Coulomb estimate shows the increase and the tracking error a temporary
  rise.

Every experiment is a plain function returning a frozen result with a JSON-ready
``summary`` and the traces for plotting. Numbers are in SI units.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from estimator.regressor import ModelStructure
from estimator.slotine_li import SlotineLiController, SlotineLiGains, task_gains
from plant.faults import AbruptFault
from plant.model import PlantParams, xy_table, xy_table_realistic
from plant.sim import PlantSim, SimResult, simulate
from plant.trajectories import Circle

from ._types import FloatArray
from .truth import friction_curve_error, nominal_theta, task_states

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True, kw_only=True)
class PaperSetup:
    """Plant, task and controller settings shared by the three experiments.

    The controller settings are the same for all three (as in the paper): Lambda =
    30 1/s, K_v = diag(300, 100) N s/m, Gamma^-1 from :func:`estimator.task_gains` on
    the circle (adaptation rate 2 1/s, ridge 0.05), projection onto physical bounds.
    """

    plant: PlantParams = field(default_factory=xy_table)
    realistic_plant: PlantParams = field(default_factory=xy_table_realistic)
    trajectory: Circle = field(default_factory=Circle)
    lam: float = 30.0  # [1/s]
    k_v: tuple[float, float] = (300.0, 100.0)  # [N s/m]
    adaptation_rate: float = 2.0  # [1/s]
    ridge: float = 0.05
    dt: float = 1e-3  # control period [s]
    n_substeps: int = 2
    seed: int = 0

    def structure(self) -> ModelStructure:
        """The estimator's model: the merged model at the pulley's spatial frequency.

        The spatial frequency is a design constant of the machine (one cycle per pulley
        turn), which the engineer configures; it is not estimated.
        """
        freq = tuple(a.spatial_frequency for a in self.plant.axes)
        return ModelStructure(axis_names=self.plant.axis_names, spatial_frequency=freq)

    def gains(self, structure: ModelStructure) -> SlotineLiGains:
        """Controller gains, Gamma^-1 shaped by one period of the circle."""
        period = 2 * np.pi / abs(self.trajectory.angular_velocity)
        _, q, dq, ddq = task_states(self.trajectory, period, self.dt)
        y = structure.regressor(q, dq, dq, ddq)
        return task_gains(
            structure,
            y,
            lam=self.lam,
            k_v=self.k_v,
            adaptation_rate=self.adaptation_rate,
            ridge=self.ridge,
        )

    def start(self) -> tuple[FloatArray, FloatArray]:
        """Initial state: on the circle at its start, moving with it [m], [m/s]."""
        q, dq, _ = self.trajectory.sample(np.zeros(1))
        return q[0], dq[0]


def _rms_tail(x: FloatArray, fraction: float = 0.25) -> float:
    """RMS over the last `fraction` of the samples."""
    n = x.shape[0]
    tail = x[int(round((1 - fraction) * n)) :]
    return float(np.sqrt(np.mean(tail**2)))


def _run(
    setup: PaperSetup, params: PlantParams, controller: SlotineLiController, duration: float,
    *, faults: tuple = (), seed: int = 0, label: str = "", progress: Progress | None = None,
) -> SimResult:  # fmt: skip
    q0, dq0 = setup.start()
    sim = PlantSim(
        params, q0=q0, dq0=dq0, dt=setup.dt, n_substeps=setup.n_substeps, faults=faults, seed=seed
    )
    report = None if progress is None else (lambda k, n: progress(label, k, n))
    return simulate(sim, controller, setup.trajectory, duration, progress=report)


def _estimates(res: SimResult) -> FloatArray:
    """theta_hat of the single run, (n_samples, n_params)."""
    if res.theta_hat is None:
        msg = "the controller reported no theta_hat"
        raise RuntimeError(msg)
    return res.theta_hat[0]


@dataclass(frozen=True, eq=False, kw_only=True)
class ExperimentResult:
    """Summary (JSON-ready) and traces of one experiment.

    traces: name -> array; t (n_samples,) [s]; errors (n_samples,) [m]; estimates
    (n_samples, n_params) with labels in ``labels``.
    """

    name: str
    summary: dict[str, object]
    traces: dict[str, FloatArray]
    labels: tuple[str, ...] = ()


def fig2_tracking(
    setup: PaperSetup | None = None, *, duration: float = 20.0, progress: Progress | None = None
) -> ExperimentResult:
    """Fig. 2: y tracking error with and without adaptation from 80 % of nominal.

    Summary keys: ``rms_without``, ``rms_with`` (RMS y error [m] over the last 25 %
    of the run) and ``ratio`` = rms_without / rms_with.
    """
    setup = setup or PaperSetup()
    structure = setup.structure()
    gains = setup.gains(structure)
    theta_nom, _ = nominal_theta(setup.plant, structure, setup.trajectory)
    runs = {}
    for adapt in (False, True):
        ctl = SlotineLiController(
            structure, gains, dt=setup.dt, theta0=0.8 * theta_nom, adapt=adapt, bounds="physical"
        )
        label = "fig2 with adaptation" if adapt else "fig2 without adaptation"
        runs[adapt] = _run(
            setup, setup.plant, ctl, duration, seed=setup.seed, label=label, progress=progress
        )
    iy = structure.axis_names.index("y")
    e_without = runs[False].error()[0, :, iy]
    e_with = runs[True].error()[0, :, iy]
    rms_without, rms_with = _rms_tail(e_without), _rms_tail(e_with)
    summary = {
        "rms_without": rms_without,
        "rms_with": rms_with,
        "ratio": rms_without / rms_with,
        "duration": duration,
        "initial_fraction_of_nominal": 0.8,
    }
    traces = {"t": runs[True].t, "e_without": e_without, "e_with": e_with}
    return ExperimentResult(name="fig2", summary=summary, traces=traces)


def fig3_convergence(
    setup: PaperSetup | None = None, *, duration: float = 30.0, progress: Progress | None = None
) -> ExperimentResult:
    """Fig. 3: estimates from zero on the realistic plant.

    Summary keys: ``param_error_final`` ({label: (theta_hat - theta_nom) / |theta_nom|}
    at the end, with theta_nom the projection of :func:`api.truth.nominal_theta`),
    ``rms_with`` (RMS y error [m], last 25 %), ``friction_curve_error`` (relative RMS
    error of the estimated friction curve per axis, which is well determined even
    where the collinear Coulomb / sqrt / viscous split is not) and
    ``projection_residual`` (how much of the true force the model cannot express).
    """
    setup = setup or PaperSetup()
    structure = setup.structure()
    gains = setup.gains(structure)
    params = setup.realistic_plant
    theta_nom, residual = nominal_theta(params, structure, setup.trajectory)
    ctl = SlotineLiController(
        structure, gains, dt=setup.dt, theta0=np.zeros(structure.n_params), bounds="physical"
    )
    res = _run(
        setup, params, ctl, duration, seed=setup.seed + 1, label="fig3 from zero", progress=progress
    )
    final = _estimates(res)[-1]
    error = (final - theta_nom) / np.abs(theta_nom)
    iy = structure.axis_names.index("y")
    e_y = res.error()[0, :, iy]
    v_max = np.abs(res.dq_ref[0]).max(axis=0)
    summary = {
        "param_error_final": {
            k: float(v) for k, v in zip(structure.param_labels, error, strict=True)
        },
        "rms_with": _rms_tail(e_y),
        "friction_curve_error": friction_curve_error(params, structure, final, v_max),
        "projection_residual": residual,
        "theta_nominal": structure.theta_to_dict(theta_nom),
        "theta_final": structure.theta_to_dict(final),
        "duration": duration,
    }
    traces = {"t": res.t, "e_y": e_y, "theta_hat": _estimates(res), "theta_nominal": theta_nom}
    return ExperimentResult(
        name="fig3", summary=summary, traces=traces, labels=structure.param_labels
    )


def fig4_failure(
    setup: PaperSetup | None = None,
    *,
    duration: float = 16.0,
    t_fault: float = 8.0,
    factor: float = 2.0,
    progress: Progress | None = None,
) -> ExperimentResult:
    """Fig. 4: the y Coulomb friction is multiplied by `factor` at `t_fault` [s].

    The controller starts from the nominal parameters. Summary keys:
    ``coulomb_true_before`` / ``coulomb_true_after`` [N], ``coulomb_hat_before``
    (mean estimate over the 2 s before the step), ``coulomb_hat_after`` (mean over the
    last 2 s), ``settle_s`` (time from the step until the estimate stays within 10 %
    of the new true value) and ``error_peak_ratio`` (peak |y error| in the 2 s after
    the step over that in the 2 s before).
    """
    setup = setup or PaperSetup()
    structure = setup.structure()
    gains = setup.gains(structure)
    params = setup.plant
    theta_nom, _ = nominal_theta(params, structure, setup.trajectory)
    fault = AbruptFault(axis="y", parameter="coulomb", t_start=t_fault, factor=factor)
    ctl = SlotineLiController(structure, gains, dt=setup.dt, theta0=theta_nom, bounds="physical")
    res = _run(
        setup,
        params,
        ctl,
        duration,
        faults=(fault,),
        seed=setup.seed + 2,
        label="fig4 failure",
        progress=progress,
    )
    t = res.t
    coulomb_hat = _estimates(res)[:, structure.index("coulomb", "y")]
    coulomb_true = res.true_values(0, "coulomb", "y")
    before = (t >= t_fault - 2.0) & (t < t_fault)
    after = (t >= t_fault) & (t < t_fault + 2.0)
    last = t >= t[-1] - 2.0
    true_after = float(coulomb_true[-1])
    outside = np.flatnonzero((t >= t_fault) & (np.abs(coulomb_hat - true_after) > 0.1 * true_after))
    settle = float(t[outside[-1]] + (t[1] - t[0]) - t_fault) if outside.size else 0.0
    e_y = np.abs(res.error()[0, :, structure.axis_names.index("y")])
    summary = {
        "coulomb_true_before": float(coulomb_true[before].mean()),
        "coulomb_true_after": true_after,
        "coulomb_hat_before": float(coulomb_hat[before].mean()),
        "coulomb_hat_after": float(coulomb_hat[last].mean()),
        "settle_s": settle,
        "error_peak_ratio": float(e_y[after].max() / e_y[before].max()),
        "t_fault": t_fault,
        "factor": factor,
        "duration": duration,
    }
    traces = {
        "t": t,
        "e_y": res.error()[0, :, 1],
        "coulomb_hat": coulomb_hat,
        "coulomb_true": coulomb_true,
    }
    return ExperimentResult(name="fig4", summary=summary, traces=traces)
