"""Scenarios: a plant, a task, a controller, faults and a run length, from code or TOML.

A scenario file (every table optional; defaults are the paper's XY-table setup)::

    [plant]
    preset = "xy_table"            # xy_table | xy_table_realistic | two_link_arm
    [plant.overrides]              # <field>_<axis> = value (SI), aliases allowed
    coulomb_y = 5.0

    [trajectory]
    kind = "circle"                # circle | varying_circle | point_to_point | multisine | mixed
    radius = 0.2                   # [m]; other keys: the trajectory's fields
    angular_velocity = 3.14159     # [rad/s]
    # kind = "mixed" takes its segments as an array of tables, each with a kind and a
    # duration [s] besides that trajectory's fields, and an optional blend_time [s]:
    # segments = [{kind = "circle", duration = 12.0}, {kind = "multisine", duration = 8.0}]

    [controller]
    kind = "adaptive"              # adaptive | pd (adaptation off, theta_hat = 0) | pid | pd_ff
    lam = 30.0                     # [1/s]
    k_v = [300.0, 100.0]           # [N s/m] per axis
    adaptation_rate = 2.0          # [1/s]
    ridge = 0.05
    initial = "nominal"            # nominal | zero | a fraction of nominal (0.8)
    # pid / pd_ff (plant.controllers, a conventional drive; no estimates are logged):
    # kp = [9000.0, 3000.0]        # [N/m], default lam * k_v (the adaptive law's PD part)
    # kd = [300.0, 100.0]          # [N s/m], default k_v
    # ki = [67500.0, 22500.0]      # [N/(m s)] (pid), default kp * lam / 4
    # feed_forward = true          # pid: nominal feed-forward (pd_ff always has it)
    # integral_limit = 50.0        # [N] (pid), largest integral force

    [simulation]
    duration = 20.0                # [s]
    dt = 0.001                     # control period [s]
    n_substeps = 2
    seed = 0
    log_every = 1

    [[fault]]                      # any number; see plant.faults
    kind = "abrupt"
    axis = "y"
    parameter = "coulomb"
    t_start = 8.0
    factor = 2.0

Errors name the file, the table and the key.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import pandas as pd

from estimator.excitation import excitation, record_reference
from estimator.regressor import ModelStructure
from estimator.slotine_li import SlotineLiController, SlotineLiGains, task_gains
from plant.controllers import PDController, PIDController
from plant.faults import Fault, fault_from_mapping
from plant.model import PlantParams, two_link_arm, with_overrides, xy_table, xy_table_realistic
from plant.recording import Samples
from plant.sim import PlantSim, SimResult, Trajectory, simulate
from plant.trajectories import Circle, Mixed, MultiSine, PointToPoint, VaryingCircle

from ._toml import load_toml, table
from ._types import FloatArray
from .truth import nominal_theta, task_states

PLANT_PRESETS: dict[str, Callable[..., PlantParams]] = {
    "xy_table": xy_table,
    "xy_table_realistic": xy_table_realistic,
    "two_link_arm": two_link_arm,
}
TRAJECTORIES: dict[str, type] = {
    "circle": Circle,
    "varying_circle": VaryingCircle,
    "point_to_point": PointToPoint,
    "multisine": MultiSine,
    "mixed": Mixed,
}
CONTROLLER_KINDS: tuple[str, ...] = ("adaptive", "pd", "pid", "pd_ff")


@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """Controller settings (seed section 3.4): see the module docstring for units."""

    kind: str = "adaptive"
    lam: float = 30.0
    k_v: tuple[float, ...] = (300.0, 100.0)
    adaptation_rate: float = 2.0
    ridge: float = 0.05
    initial: str | float = "nominal"
    bounds: bool = True
    # conventional drives (kind pid / pd_ff); None: derived from lam and k_v
    kp: tuple[float, ...] | None = None  # [N/m]
    ki: tuple[float, ...] | None = None  # [N/(m s)]
    kd: tuple[float, ...] | None = None  # [N s/m]
    feed_forward: bool = True  # pid: nominal feed-forward on (pd_ff: always)
    integral_limit: float = 50.0  # [N]

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLER_KINDS:
            msg = f"controller.kind must be one of {CONTROLLER_KINDS}, got {self.kind!r}"
            raise ValueError(msg)
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if value is not None and (
                not value or any(not (math.isfinite(v) and v >= 0) for v in value)
            ):
                msg = f"controller.{name} must be finite values >= 0 per axis, got {value!r}"
                raise ValueError(msg)
        if not self.integral_limit > 0:
            msg = f"controller.integral_limit must be > 0 [N], got {self.integral_limit!r}"
            raise ValueError(msg)
        if isinstance(self.initial, str) and self.initial not in ("nominal", "zero"):
            msg = (
                "controller.initial must be 'nominal', 'zero' or a fraction of nominal, "
                f"got {self.initial!r}"
            )
            raise ValueError(msg)
        if not isinstance(self.initial, str) and not (
            math.isfinite(self.initial) and self.initial >= 0
        ):
            msg = f"controller.initial as a fraction of nominal must be >= 0, got {self.initial!r}"
            raise ValueError(msg)


def servo_gains(cfg: ControllerConfig, n_dof: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(kp, ki, kd) per axis for a pid / pd_ff controller, (n_dof,) each.

    Defaults follow the adaptive law's PD part f = K_v (de + Lambda e): kp = lam k_v,
    kd = k_v, and ki = kp lam / 4 (integral time 4 / lam, slower than the position
    loop's 1 / lam so it does not cost phase margin).

    Examples
    --------
    >>> kp, ki, kd = servo_gains(ControllerConfig(kind="pid"), 2)
    >>> kp.tolist(), ki.tolist(), kd.tolist()
    ([9000.0, 3000.0], [67500.0, 22500.0], [300.0, 100.0])
    """
    per_axis = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (n_dof,)).copy()  # noqa: E731
    k_v = per_axis(cfg.k_v)
    kp = per_axis(cfg.kp) if cfg.kp is not None else cfg.lam * k_v
    kd = per_axis(cfg.kd) if cfg.kd is not None else k_v
    ki = per_axis(cfg.ki) if cfg.ki is not None else kp * cfg.lam / 4.0
    return kp, ki, kd


def _default_trajectory() -> Trajectory:
    return Circle()


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything one simulation needs. `n_runs` copies run as one batch."""

    plant: PlantParams = field(default_factory=xy_table)
    trajectory: Trajectory = field(default_factory=_default_trajectory)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    faults: tuple[Fault, ...] = ()
    duration: float = 20.0  # [s]
    dt: float = 1e-3  # [s]
    n_substeps: int = 2
    seed: int = 0
    log_every: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration > 0):
            msg = f"simulation.duration must be > 0 [s], got {self.duration!r}"
            raise ValueError(msg)
        if self.trajectory.n_dof != self.plant.n_dof:
            msg = f"trajectory has {self.trajectory.n_dof} axes, the plant {self.plant.n_dof}"
            raise ValueError(msg)
        for name in ("k_v", "kp", "ki", "kd"):
            value = getattr(self.controller, name)
            if value is not None and len(value) not in (1, self.plant.n_dof):
                n = self.plant.n_dof
                msg = f"controller.{name} needs 1 or {n} values, got {len(value)}"
                raise ValueError(msg)

    def structure(self) -> ModelStructure:
        """The estimator's model for this plant (spatial frequency: a design constant)."""
        mechanism = "two_link_arm" if self.plant.mechanism == "two_link_arm" else "cartesian"
        freq = tuple(a.spatial_frequency for a in self.plant.axes)
        return ModelStructure(
            mechanism=mechanism, axis_names=self.plant.axis_names, spatial_frequency=freq
        )

    def start(self) -> tuple[FloatArray, FloatArray]:
        """Initial state on the trajectory [m], [m/s]."""
        q, dq, _ = self.trajectory.sample(np.zeros(1))
        return q[0], dq[0]


def _construct(cls: type, values: dict[str, object], where: str) -> object:
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        msg = f"{where}: unknown key(s) {unknown}; known: {sorted(known)}"
        raise ValueError(msg)
    converted = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    if "waypoints" in converted:
        converted["waypoints"] = tuple(tuple(p) for p in converted["waypoints"])  # type: ignore[union-attr]
    try:
        return cls(**converted)
    except (TypeError, ValueError) as exc:
        msg = f"{where}: {exc}"
        raise ValueError(msg) from None


def _trajectory(kind: str, values: dict[str, object], where: str) -> Trajectory:
    """A trajectory of `kind` from its keys; ``mixed`` builds its segments first."""
    if kind != "mixed":
        return _construct(TRAJECTORIES[kind], values, where)  # type: ignore[return-value]
    raw = values.pop("segments", None)
    segments = []
    if raw is not None:
        if not isinstance(raw, list) or not raw:
            msg = f"{where}: segments must be a non-empty array of tables, got {raw!r}"
            raise ValueError(msg)
        for i, item in enumerate(raw):
            here = f"{where} segments[{i}]"
            if not isinstance(item, Mapping):
                msg = f"{here}: must be a table with kind and duration, got {item!r}"
                raise ValueError(msg)
            item = dict(item)
            seg_kind = item.pop("kind", None)
            duration = item.pop("duration", None)
            if seg_kind not in TRAJECTORIES or seg_kind == "mixed":
                known = sorted(k for k in TRAJECTORIES if k != "mixed")
                msg = f"{here}: kind must be one of {known}, got {seg_kind!r}"
                raise ValueError(msg)
            if not isinstance(duration, int | float) or isinstance(duration, bool):
                msg = f"{here}: duration [s] must be a number, got {duration!r}"
                raise ValueError(msg)
            segments.append((_trajectory(str(seg_kind), item, here), float(duration)))
    values = dict(values)
    if segments:
        values["segments"] = tuple(segments)
    return _construct(Mixed, values, where)  # type: ignore[return-value]


def scenario_from_mapping(data: Mapping[str, object], *, where: str = "scenario") -> Scenario:
    """A Scenario from a parsed TOML document; errors name `where` and the table."""
    allowed = {"plant", "trajectory", "controller", "simulation", "fault", "campaign", "monitor"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        msg = f"{where}: unknown table(s) {unknown}; known: {sorted(allowed)}"
        raise ValueError(msg)
    plant_t = table(data, "plant", where)
    preset = plant_t.pop("preset", "xy_table")
    if preset not in PLANT_PRESETS:
        msg = f"{where}: [plant] preset must be one of {sorted(PLANT_PRESETS)}, got {preset!r}"
        raise ValueError(msg)
    overrides = plant_t.pop("overrides", {})
    if plant_t:
        msg = f"{where}: [plant] unknown key(s) {sorted(plant_t)}; known: preset, overrides"
        raise ValueError(msg)
    try:
        plant = with_overrides(
            PLANT_PRESETS[str(preset)](), {k: float(v) for k, v in dict(overrides).items()}
        )
    except (TypeError, ValueError) as exc:
        msg = f"{where}: [plant.overrides] {exc}"
        raise ValueError(msg) from None
    traj_t = table(data, "trajectory", where)
    kind = traj_t.pop("kind", "circle" if plant.mechanism != "two_link_arm" else "multisine")
    if kind not in TRAJECTORIES:
        msg = f"{where}: [trajectory] kind must be one of {sorted(TRAJECTORIES)}, got {kind!r}"
        raise ValueError(msg)
    if kind == "multisine" and plant.mechanism == "two_link_arm":
        traj_t.setdefault("center", [0.3, 0.8])
        traj_t.setdefault("amplitude", [0.6, 0.6])
    trajectory = _trajectory(str(kind), traj_t, f"{where}: [trajectory]")
    ctl_t = table(data, "controller", where)
    ctl_t.setdefault(
        "k_v", [300.0, 100.0] if plant.mechanism == "xy_table" else [20.0] * plant.n_dof
    )
    controller = _construct(ControllerConfig, ctl_t, f"{where}: [controller]")
    sim_t = table(data, "simulation", where)
    faults_raw = data.get("fault", [])
    if not isinstance(faults_raw, list):
        msg = f"{where}: 'fault' must be an array of tables ([[fault]])"
        raise ValueError(msg)
    faults = tuple(
        fault_from_mapping(f, where=f"{where}: fault {i + 1}") for i, f in enumerate(faults_raw)
    )
    values: dict[str, object] = {
        "plant": plant,
        "trajectory": trajectory,
        "controller": controller,
        "faults": faults,
    }
    for key in ("duration", "dt", "n_substeps", "seed", "log_every"):
        if key in sim_t:
            values[key] = sim_t.pop(key)
    if sim_t:
        msg = f"{where}: [simulation] unknown key(s) {sorted(sim_t)}"
        raise ValueError(msg)
    try:
        return Scenario(**values)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        msg = f"{where}: {exc}"
        raise ValueError(msg) from None


def load_scenario(path: str | Path) -> Scenario:
    """A Scenario from a TOML file."""
    return scenario_from_mapping(load_toml(path), where=str(path))


def controller_gains(scenario: Scenario, structure: ModelStructure) -> SlotineLiGains:
    """Gains for the scenario: Gamma^-1 shaped by 4 s of the task (estimator.task_gains)."""
    cfg = scenario.controller
    _, q, dq, ddq = task_states(scenario.trajectory, 4.0, 4e-3)
    k_v = np.broadcast_to(np.asarray(cfg.k_v, dtype=float), (structure.n_dof,))
    return task_gains(
        structure,
        structure.regressor(q, dq, dq, ddq),
        lam=cfg.lam,
        k_v=k_v,
        adaptation_rate=cfg.adaptation_rate,
        ridge=cfg.ridge,
    )


def initial_theta(scenario: Scenario, structure: ModelStructure) -> FloatArray:
    """theta_hat(0) (n_params,) as the scenario asks: nominal, zero or a fraction."""
    initial = scenario.controller.initial
    if scenario.controller.kind != "adaptive" or initial == "zero":
        return np.zeros(structure.n_params)
    theta, _ = nominal_theta(scenario.plant, structure, scenario.trajectory)
    return theta if initial == "nominal" else float(initial) * theta


def build_controller(
    scenario: Scenario, structure: ModelStructure, theta0: FloatArray
) -> SlotineLiController | PIDController | PDController:
    """The scenario's controller; theta0 is (n_params,) or (n_runs, n_params).

    ``adaptive`` and ``pd``: the Slotine-Li controller (adaptation on or off). ``pid``
    and ``pd_ff``: a conventional drive (:mod:`plant.controllers`) whose nominal
    feed-forward uses the scenario's healthy plant (theta0 is not used).
    """
    cfg = scenario.controller
    if cfg.kind in ("pid", "pd_ff"):
        kp, ki, kd = servo_gains(cfg, scenario.plant.n_dof)
        if cfg.kind == "pd_ff":
            return PDController(kp=kp, kd=kd, params=scenario.plant)
        return PIDController(
            kp=kp,
            ki=ki,
            kd=kd,
            params=scenario.plant if cfg.feed_forward else None,
            dt=scenario.dt,
            integral_limit=cfg.integral_limit,
        )
    return SlotineLiController(
        structure,
        controller_gains(scenario, structure),
        dt=scenario.dt,
        theta0=theta0,
        adapt=cfg.kind == "adaptive",
        bounds="physical" if cfg.bounds else None,
    )


@dataclass(frozen=True, eq=False, kw_only=True)
class ScenarioResult:
    """A simulated scenario: the logged signals and the estimator's labels."""

    scenario: Scenario
    sim: SimResult
    param_labels: tuple[str, ...]

    def regressor(self, run: int = 0) -> FloatArray:
        """Y(q, dq, dq_r, ddq_r) the controller used, at the logged samples of `run`.

        Shape (n_samples, n_dof, n_params); dq_r = dq_d + Lambda e and ddq_r = ddq_d +
        Lambda de from the logged measurement and desired trajectory.
        """
        sim = self.sim
        structure = self.scenario.structure()
        lam = np.diag(
            np.broadcast_to(np.asarray(self.scenario.controller.lam, float), (sim.q.shape[-1],))
        )
        q, v = sim.q[run], sim.v[run]
        e, de = sim.q_ref[run] - q, sim.dq_ref[run] - v
        return structure.regressor(q, v, sim.dq_ref[run] + e @ lam.T, sim.ddq_ref[run] + de @ lam.T)

    def excitation(self, run: int = 0, *, window: float | None = None) -> FloatArray:
        """Excitation of each parameter along `run`, (n_samples, n_params) in [0, 1].

        The estimator's measure (:func:`estimator.excitation.excitation`) over a window
        of 1 / adaptation_rate by default (the adaptation's memory), relative to the
        task's own information (4 s of the desired trajectory), so that it reads 1 while
        the machine moves as the task does and falls towards 0 when it stands still.
        """
        structure = self.scenario.structure()
        if window is None:
            window = 1.0 / self.scenario.controller.adaptation_rate
        _, q, dq, ddq = task_states(self.scenario.trajectory, 4.0, self.sim.dt)
        reference = record_reference(structure.regressor(q, dq, dq, ddq))
        return excitation(self.regressor(run), self.sim.dt, window, reference=reference)

    def to_samples(self, run: int = 0) -> Samples:
        """Run `run` as Samples in the recording format.

        Extras: ``theta_hat_<label>`` (estimates), ``excitation_<label>`` (their
        excitation, see :meth:`excitation`) and ``theta_true_<name>_<axis>`` (truth).
        """
        if self.sim.theta_hat is None:
            return self.sim.to_samples(run, None)
        samples = self.sim.to_samples(run, self.param_labels)
        exc = self.excitation(run)
        extra = dict(samples.extra)
        for i, label in enumerate(self.param_labels):
            extra[f"excitation_{label}"] = exc[:, i]
        return replace(samples, extra=extra)

    def to_frame(self, run: int = 0) -> pd.DataFrame:
        """Run `run` as a recording-format DataFrame."""
        return self.to_samples(run).to_frame()


def run_scenario(
    scenario: Scenario,
    *,
    faults_per_run: tuple[tuple[Fault, ...], ...] | None = None,
    seeds: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ScenarioResult:
    """Simulate `scenario` (one run, or one run per entry of `faults_per_run`)."""
    structure = scenario.structure()
    runs = faults_per_run if faults_per_run is not None else (scenario.faults,)
    theta0 = initial_theta(scenario, structure)
    controller = build_controller(
        scenario, structure, np.broadcast_to(theta0, (len(runs), structure.n_params))
    )
    q0, dq0 = scenario.start()
    sim = PlantSim(
        scenario.plant,
        n_runs=len(runs),
        dt=scenario.dt,
        n_substeps=scenario.n_substeps,
        faults=[list(f) for f in runs],
        q0=q0,
        dq0=dq0,
        seed=scenario.seed if seeds is None else seeds,
    )
    res = simulate(
        sim,
        controller,
        scenario.trajectory,
        scenario.duration,
        log_every=scenario.log_every,
        progress=progress,
    )
    return ScenarioResult(scenario=scenario, sim=res, param_labels=structure.param_labels)
