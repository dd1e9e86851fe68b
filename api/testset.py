"""A seeded test set of single recordings, unlike the data the monitor was tuned on.

torquewatch was built on 126 s runs of its own adaptive controller on the paper's
circle at constant speed. This set (issue 7, item 6) holds what users record instead:
one recording of 30 to 180 s of the realistic XY-table
(:func:`plant.model.xy_table_realistic`: Stribeck and saturating friction, belt
compliance, encoder quantization, force noise), each machine a little different,
under someone else's controller, on another trajectory, with or without a
reference-position column, and either healthy or with one fault on one axis.

Controllers (:data:`CONTROLLERS`)
    ``pid_ff``: PID with the nominal feed-forward (:class:`plant.controllers.PIDController`),
    what an industrial drive runs; ``pd_ff``: PD with the nominal feed-forward;
    ``adaptive``: torquewatch's own Slotine-Li controller (seed section 3.4), from the
    nominal projection; ``pid``: PID without feed-forward (available, not in the
    default set). The feed-forward's nominal machine is the catalogue table
    (:func:`plant.model.xy_table`), not the machine recorded: it is off by the
    machine's spread and its unmodelled effects, as a real drive's is. Gains: those of
    :func:`api.scenario.servo_gains` (kp = lam k_v, kd = k_v, ki = kp lam / 4).
Trajectories (:data:`TRAJECTORIES`)
    ``varying_circle`` (the speed swings between 0.5 and 1.5 pi rad/s over 20 s),
    ``point_to_point`` (four waypoints, 1 s moves, 0.8 s dwell at each), ``multisine``
    (four sines per axis, 0.2 to 1.1 Hz) and ``mixed`` (15 s of the varying circle,
    10 s of point-to-point, 15 s of multi-sine, blended; a 40 s cycle).
The machine (per recording, from its seed)
    Coulomb and viscous friction of each axis x U(0.75, 1.25), masses x U(0.85, 1.15),
    periodic amplitude x U(0.7, 1.3), force noise U(0.1, 0.5) N, encoder resolution
    1, 2 or 5 um; sampled at 1 kHz or 500 Hz; a quarter of the recordings have no
    ``q_ref`` columns.
Faults (:class:`RecordingFault`)
    On one axis, on ``coulomb``, ``viscous`` or ``periodic`` (the amplitude of the
    position-periodic disturbance, both coefficients in proportion), at an onset
    drawn uniformly in [20 s, 20 s + 0.6 (duration - 20 s)] (so the first 20 s are
    healthy and some recorded time follows). A break multiplies the parameter by
    1 + size at the onset; wear raises it linearly from the onset so that it has grown
    by size x value at the end of the recording (and holds that after it). Sizes: break
    +30 to +100 % (one in five a drop of 25 to 50 %), wear +30 to +100 % by the end; the
    periodic amplitude +50 to +150 % (it is small: 0.5 to 1.3 N). A share of the
    recordings (30 % by default) is healthy.

Parts: every set has a ``tuning`` part and a ``held_out`` part drawn from independent
seed streams (:func:`recording_set`); report the held-out part separately and do not
look at it while tuning anything.

Vectorization: the recordings of one controller and trajectory are simulated as one
:class:`plant.sim.PlantSim` batch (each run its own machine and faults), for the longest
duration among them; each recording is the first ``duration`` seconds of its run (the
simulation is causal, so this is the recording a shorter simulation would give with the
same noise). The measurement noise is drawn from one generator per batch, so a
recording made alone (:func:`generate_recording`) is another draw of the same case
than the one made in its batch (:func:`generate_recordings`): same machine, fault and
trajectory, other noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from plant.controllers import PDController, PIDController
from plant.faults import AbruptFault, Fault, GradualWear
from plant.model import PlantParams, with_overrides, xy_table, xy_table_realistic
from plant.recording import Samples
from plant.sim import PlantSim, Trajectory, simulate
from plant.trajectories import Mixed, MultiSine, PointToPoint, VaryingCircle

from .scenario import ControllerConfig, Scenario, build_controller, initial_theta, servo_gains

CONTROLLERS: tuple[str, ...] = ("pid_ff", "pd_ff", "adaptive")
ALL_CONTROLLERS: tuple[str, ...] = (*CONTROLLERS, "pid")
TRAJECTORIES: tuple[str, ...] = ("varying_circle", "point_to_point", "multisine", "mixed")
FAULT_PARAMETERS: tuple[str, ...] = ("coulomb", "viscous", "periodic")
FAULT_KINDS: tuple[str, ...] = ("break", "wear")
DURATIONS: tuple[float, ...] = (30.0, 45.0, 60.0, 90.0, 120.0, 180.0)
PARTS: tuple[str, ...] = ("tuning", "held_out")
#: Healthy time at the start of every recording [s] (the issue's "first 20 s").
HEALTHY_START = 20.0
#: Control period [s] and sub-steps of the simulation (the realistic table's belt
#: resonance near 125 Hz needs h < 1.2 ms: 2 sub-steps of 0.5 ms).
DT = 1e-3
N_SUBSTEPS = 2


def trajectory(kind: str) -> Trajectory:
    """The set's trajectory of `kind` (module docstring), the same in every recording.

    Examples
    --------
    >>> trajectory("mixed").cycle_time
    40.0
    """
    if kind == "varying_circle":
        return VaryingCircle(radius=0.2, angular_velocity=math.pi, swing=0.5 * math.pi,
                             swing_period=20.0)
    if kind == "point_to_point":
        return PointToPoint(waypoints=((0.3, 0.3), (0.7, 0.5), (0.6, 0.75), (0.35, 0.65)),
                            move_time=1.0, dwell_time=0.8)
    if kind == "multisine":
        return MultiSine(amplitude=(0.15, 0.15), frequencies=(0.2, 0.45, 0.7, 1.1),
                         center=(0.5, 0.5), seed=7)
    if kind == "mixed":
        return Mixed(segments=((trajectory("varying_circle"), 15.0),
                               (trajectory("point_to_point"), 10.0),
                               (trajectory("multisine"), 15.0)), blend_time=1.0)
    msg = f"trajectory must be one of {TRAJECTORIES}, got {kind!r}"
    raise ValueError(msg)


@dataclass(frozen=True, slots=True, kw_only=True)
class RecordingFault:
    """The one fault of a recording.

    Parameters
    ----------
    kind : str
        ``break`` (a step at the onset) or ``wear`` (a linear rise from the onset).
    axis : str
    parameter : str
        ``coulomb``, ``viscous`` or ``periodic`` (the periodic amplitude).
    onset : float
        [s], >= 0.
    size : float
        Relative change: the step (break), or the rise reached at the end of the
        recording (wear); > -1 and != 0.

    Examples
    --------
    >>> RecordingFault(kind="break", axis="x", parameter="coulomb", onset=31.0, size=0.5).name
    'break coulomb x +50 %'
    """

    kind: str
    axis: str
    parameter: str
    onset: float
    size: float

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            msg = f"fault kind must be one of {FAULT_KINDS}, got {self.kind!r}"
            raise ValueError(msg)
        if self.parameter not in FAULT_PARAMETERS:
            msg = f"fault parameter must be one of {FAULT_PARAMETERS}, got {self.parameter!r}"
            raise ValueError(msg)
        if not (math.isfinite(self.onset) and self.onset >= 0):
            msg = f"fault onset must be >= 0 [s], got {self.onset!r}"
            raise ValueError(msg)
        if not (math.isfinite(self.size) and self.size > -1.0 and self.size != 0.0):
            msg = f"fault size must be a relative change > -1 and != 0, got {self.size!r}"
            raise ValueError(msg)

    @property
    def name(self) -> str:
        """``<kind> <parameter> <axis> <+size %>``."""
        return f"{self.kind} {self.parameter} {self.axis} {100.0 * self.size:+.3g} %"


@dataclass(frozen=True, slots=True, kw_only=True)
class RecordingCase:
    """One recording of the set (module docstring).

    Parameters
    ----------
    controller : str
        One of :data:`ALL_CONTROLLERS`.
    trajectory : str
        One of :data:`TRAJECTORIES`.
    duration : float
        Recorded time [s], >= 1.
    fault : RecordingFault or None
        None: healthy.
    seed : int
        Seed of the measurement noise when the case is made alone.
    plant_overrides : tuple of (str, float)
        ``<field>_<axis>`` values on :func:`plant.model.xy_table_realistic`.
    q_ref : bool
        Whether the recording has the reference-position columns.
    sample_rate : float
        [Hz]: 1000 or a divisor of it (the 1 kHz simulation, decimated).
    part : str
        ``tuning`` or ``held_out``.
    index : int
        Position in its set (names the file).

    Examples
    --------
    >>> case = RecordingCase(controller="pid_ff", trajectory="varying_circle", duration=60.0,
    ...                      fault=None, seed=3)
    >>> case.name, case.plant().axis("x").coulomb_pos
    ('000 pid_ff varying_circle 60 s healthy', 8.0)
    """

    controller: str
    trajectory: str
    duration: float
    fault: RecordingFault | None
    seed: int
    plant_overrides: tuple[tuple[str, float], ...] = ()
    q_ref: bool = True
    sample_rate: float = 1000.0
    part: str = "tuning"
    index: int = 0

    def __post_init__(self) -> None:
        if self.controller not in ALL_CONTROLLERS:
            msg = f"controller must be one of {ALL_CONTROLLERS}, got {self.controller!r}"
            raise ValueError(msg)
        if self.trajectory not in TRAJECTORIES:
            msg = f"trajectory must be one of {TRAJECTORIES}, got {self.trajectory!r}"
            raise ValueError(msg)
        if not (math.isfinite(self.duration) and self.duration >= 1.0):
            msg = f"duration must be >= 1 [s], got {self.duration!r}"
            raise ValueError(msg)
        if self.fault is not None and self.fault.onset >= self.duration:
            msg = (f"fault onset {self.fault.onset!r} s must lie inside the recording "
                   f"(duration {self.duration!r} s)")
            raise ValueError(msg)
        step = 1.0 / (self.sample_rate * DT) if self.sample_rate > 0 else math.nan
        if not (math.isfinite(step) and abs(step - round(step)) < 1e-9 and round(step) >= 1):
            msg = f"sample_rate must be 1000 Hz or a divisor of it, got {self.sample_rate!r}"
            raise ValueError(msg)
        if self.part not in PARTS:
            msg = f"part must be one of {PARTS}, got {self.part!r}"
            raise ValueError(msg)
        object.__setattr__(self, "plant_overrides", tuple(
            (str(k), float(v)) for k, v in self.plant_overrides))

    @property
    def name(self) -> str:
        """``<index> <controller> <trajectory> <duration> s <fault or healthy>``."""
        what = "healthy" if self.fault is None else self.fault.name
        ref = "" if self.q_ref else " no-q_ref"
        head = f"{self.index:03d} {self.controller} {self.trajectory}"
        return f"{head} {self.duration:g} s {what}{ref}"

    @property
    def group(self) -> tuple[str, str]:
        """(controller, trajectory): the cases simulated as one batch."""
        return self.controller, self.trajectory

    def plant(self) -> PlantParams:
        """The recorded machine: the realistic table with this case's overrides."""
        return with_overrides(xy_table_realistic(), dict(self.plant_overrides))

    def faults(self) -> tuple[Fault, ...]:
        """The plant faults of this case (module docstring, "Faults")."""
        f = self.fault
        if f is None:
            return ()
        axis = self.plant().axis(f.axis)
        names = ("periodic_sin", "periodic_cos") if f.parameter == "periodic" else (f.parameter,)
        if f.kind == "break":
            return tuple(AbruptFault(axis=f.axis, parameter=n, t_start=f.onset,
                                     factor=1.0 + f.size) for n in names)
        span = self.duration - f.onset
        # the wear stops at the recording's end: a batch simulates past a short case's
        # end (to its longest case), and unbounded wear there (+2500 % of Coulomb by
        # 144 s for a 30-s case) made the stiff friction diverge in data never recorded
        return tuple(GradualWear(axis=f.axis, parameter=n, t_start=f.onset,
                                 rate=f.size * getattr(axis, f"{n}_pos") / span,
                                 t_end=self.duration) for n in names)

    def truth(self) -> dict[str, object]:
        """What the recording holds, for scoring (plain, JSON-ready)."""
        plant = self.plant()
        out: dict[str, object] = {
            "name": self.name, "index": self.index, "part": self.part,
            "controller": self.controller, "trajectory": self.trajectory,
            "duration": self.duration, "sample_rate": self.sample_rate, "q_ref": self.q_ref,
            "seed": self.seed, "plant_overrides": dict(self.plant_overrides),
            "kind": "none", "axis": "", "parameter": "", "onset": math.nan, "size": 0.0,
            "value_before": math.nan, "value_end": math.nan, "rate": 0.0,
        }
        f = self.fault
        if f is not None:
            a = plant.axis(f.axis)
            before = (math.hypot(a.periodic_sin_pos, a.periodic_cos_pos)
                      if f.parameter == "periodic" else getattr(a, f"{f.parameter}_pos"))
            out.update({
                "kind": f.kind, "axis": f.axis, "parameter": f.parameter, "onset": f.onset,
                "size": f.size, "value_before": before, "value_end": before * (1.0 + f.size),
                "rate": (f.size * before / (self.duration - f.onset) if f.kind == "wear" else 0.0),
            })
        return out


# -- the set -------------------------------------------------------------------------------
def _draw_case(rng: np.random.Generator, *, controller: str, trajectory_kind: str,
               duration: float, healthy: bool, fault_parameter: str, fault_kind: str,
               part: str, index: int) -> RecordingCase:
    """One case with its machine, sampling and fault drawn from `rng`."""
    base = xy_table_realistic()
    overrides: dict[str, float] = {}
    for name, a in zip(base.axis_names, base.axes, strict=True):
        overrides[f"coulomb_{name}"] = a.coulomb_pos * rng.uniform(0.75, 1.25)
        overrides[f"stribeck_{name}"] = 0.4 * overrides[f"coulomb_{name}"]
        overrides[f"viscous_{name}"] = a.viscous_pos * rng.uniform(0.75, 1.25)
        overrides[f"mass_{name}"] = a.mass * rng.uniform(0.85, 1.15)
        amp = rng.uniform(0.7, 1.3)
        overrides[f"periodic_sin_{name}"] = a.periodic_sin_pos * amp
        overrides[f"periodic_cos_{name}"] = a.periodic_cos_pos * amp
        overrides[f"force_noise_{name}"] = rng.uniform(0.1, 0.5)
        overrides[f"encoder_resolution_{name}"] = float(rng.choice([1e-6, 2e-6, 5e-6]))
    q_ref = bool(rng.uniform() >= 0.25)
    sample_rate = float(rng.choice([1000.0, 500.0]))
    axis = str(rng.choice(base.axis_names))
    onset = float(rng.uniform(HEALTHY_START, HEALTHY_START + 0.6 * (duration - HEALTHY_START)))
    if fault_parameter == "periodic":
        size = rng.uniform(0.5, 1.5)
    elif fault_kind == "break" and rng.uniform() < 0.2:
        size = -rng.uniform(0.25, 0.5)
    else:
        size = rng.uniform(0.3, 1.0)
    fault = None if healthy else RecordingFault(
        kind=fault_kind, axis=axis, parameter=fault_parameter, onset=round(onset, 3),
        size=round(float(size), 3))
    return RecordingCase(
        controller=controller, trajectory=trajectory_kind, duration=float(duration), fault=fault,
        seed=int(rng.integers(2**31)), plant_overrides=tuple(sorted(overrides.items())),
        q_ref=q_ref, sample_rate=sample_rate, part=part, index=index,
    )


def recording_set(seed: int = 0, *, per_group: int = 12,
                  controllers: Sequence[str] = CONTROLLERS,
                  trajectories: Sequence[str] = TRAJECTORIES,
                  durations: Sequence[float] = DURATIONS,
                  parameters: Sequence[str] = FAULT_PARAMETERS,
                  kinds: Sequence[str] = FAULT_KINDS,
                  healthy_share: float = 0.3,
                  parts: Sequence[str] = PARTS) -> tuple[RecordingCase, ...]:
    """The test set: `per_group` recordings per controller, trajectory and part.

    Within a group the durations cycle through `durations`, a `healthy_share` of the
    recordings (rounded, at least one when the share is > 0) are healthy, and the
    faulted ones cycle through `kinds` x `parameters` (axis, onset and size drawn).
    The ``tuning`` part comes from seed stream (seed, 0), the ``held_out`` part from
    (seed, 1): the parts are independent and each is reproducible on its own.

    Examples
    --------
    >>> cases = recording_set(0, per_group=4, controllers=("pid_ff",),
    ...                       trajectories=("multisine",), durations=(60.0,))
    >>> len(cases), sorted({c.part for c in cases}), sum(c.fault is None for c in cases)
    (8, ['held_out', 'tuning'], 2)
    >>> cases[0] == recording_set(0, per_group=4, controllers=("pid_ff",),
    ...                           trajectories=("multisine",), durations=(60.0,))[0]
    True
    """
    for name, values, allowed in (("controllers", controllers, ALL_CONTROLLERS),
                                  ("trajectories", trajectories, TRAJECTORIES),
                                  ("parameters", parameters, FAULT_PARAMETERS),
                                  ("kinds", kinds, FAULT_KINDS), ("parts", parts, PARTS)):
        values = tuple(values)
        if not values or any(v not in allowed for v in values) or len(set(values)) != len(values):
            msg = f"{name} must be distinct values among {allowed}, got {list(values)}"
            raise ValueError(msg)
    durations = tuple(float(d) for d in durations)
    if not durations or any(not (math.isfinite(d) and d > HEALTHY_START) for d in durations):
        msg = (f"durations must be > {HEALTHY_START:g} [s] (the healthy start), "
               f"got {list(durations)}")
        raise ValueError(msg)
    if isinstance(per_group, bool) or not isinstance(per_group, int) or per_group < 1:
        msg = f"per_group must be an integer >= 1, got {per_group!r}"
        raise ValueError(msg)
    if not 0.0 <= healthy_share <= 1.0:
        msg = f"healthy_share must be in [0, 1], got {healthy_share!r}"
        raise ValueError(msg)
    n_healthy = round(healthy_share * per_group)
    if healthy_share > 0:
        n_healthy = max(1, n_healthy)
    combos = [(k, p) for k in kinds for p in parameters]
    cases: list[RecordingCase] = []
    for part in parts:
        stream = np.random.SeedSequence([int(seed), PARTS.index(part)])
        groups = [(c, t) for c in controllers for t in trajectories]
        for g, (ctl, traj), child in zip(range(len(groups)), groups,
                                         stream.spawn(len(groups)), strict=True):
            rng = np.random.default_rng(child)
            healthy_at = set(rng.permutation(per_group)[:n_healthy].tolist())
            n_fault = 0
            for i in range(per_group):
                healthy = i in healthy_at
                kind, param = combos[(n_fault + g) % len(combos)]
                if not healthy:
                    n_fault += 1
                cases.append(_draw_case(
                    rng, controller=ctl, trajectory_kind=traj,
                    duration=durations[(i + g) % len(durations)], healthy=healthy,
                    fault_parameter=param, fault_kind=kind, part=part, index=len(cases)))
    return tuple(cases)


def quick_recording_set(seed: int = 0) -> tuple[RecordingCase, ...]:
    """Three 45 s recordings for tests: healthy, a Coulomb break, a viscous break.

    PID with feed-forward on the varying circle, one batch (about 15 s to simulate).

    Examples
    --------
    >>> for case in quick_recording_set():
    ...     print(case.name)
    000 pid_ff varying_circle 45 s healthy
    001 pid_ff varying_circle 45 s break coulomb x +60 %
    002 pid_ff varying_circle 45 s break viscous y +60 %
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]))
    out = []
    for i, fault in enumerate((None, ("x", "coulomb"), ("y", "viscous"))):
        case = _draw_case(rng, controller="pid_ff", trajectory_kind="varying_circle",
                          duration=45.0, healthy=fault is None,
                          fault_parameter="coulomb" if fault is None else fault[1],
                          fault_kind="break", part="tuning", index=i)
        if fault is not None:
            case = replace(case, fault=RecordingFault(kind="break", axis=fault[0],
                                                      parameter=fault[1], onset=28.0, size=0.6))
        out.append(replace(case, q_ref=True, sample_rate=1000.0))
    return tuple(out)


# -- generation ----------------------------------------------------------------------------
def _controller(kind: str, traj: Trajectory, n_runs: int) -> object:
    """The controller of `kind` for `n_runs` runs; its nominal machine is the catalogue's."""
    nominal = xy_table()
    if kind == "adaptive":
        scenario = Scenario(plant=nominal, trajectory=traj, dt=DT, n_substeps=N_SUBSTEPS,
                            controller=ControllerConfig(kind="adaptive"))
        structure = scenario.structure()
        theta0 = np.broadcast_to(initial_theta(scenario, structure),
                                 (n_runs, structure.n_params)).copy()
        return build_controller(scenario, structure, theta0)
    kp, ki, kd = servo_gains(ControllerConfig(kind="pid"), nominal.n_dof)
    if kind == "pd_ff":
        return PDController(kp=kp, kd=kd, params=nominal)
    return PIDController(kp=kp, ki=ki, kd=kd, dt=DT,
                         params=nominal if kind == "pid_ff" else None)


def _recording(case: RecordingCase, t: np.ndarray, q: np.ndarray, f: np.ndarray,
               q_ref: np.ndarray) -> Samples:
    """The first `duration` seconds of one run, decimated, in the recording format."""
    n = int(round(case.duration / DT))
    step = int(round(1.0 / (case.sample_rate * DT)))
    sel = slice(0, n, step)
    return Samples(
        t=np.array(t[sel]), q=np.array(q[sel]), f=np.array(f[sel]),
        q_ref=np.array(q_ref[sel]) if case.q_ref else None,
        axis_names=("x", "y"), axis_units=("m", "m"),
        source=f"test set recording {case.name}",
    )


def _simulate_group(cases: Sequence[RecordingCase], seed: int,
                    progress: Callable[[int, int], None] | None = None) -> list[Samples]:
    """Simulate cases of one controller and trajectory as one batch (module docstring)."""
    kinds = {c.group for c in cases}
    if len(kinds) != 1:
        msg = f"one batch needs one controller and trajectory, got {sorted(kinds)}"
        raise ValueError(msg)
    controller_kind, traj_kind = cases[0].group
    traj = trajectory(traj_kind)
    duration = max(c.duration for c in cases)
    q0, dq0, _ = traj.sample(np.zeros(1))
    sim = PlantSim([c.plant() for c in cases], dt=DT, n_substeps=N_SUBSTEPS,
                   faults=[list(c.faults()) for c in cases], q0=q0[0], dq0=dq0[0], seed=seed)
    ctl = _controller(controller_kind, traj, len(cases))
    res = simulate(sim, ctl, traj, duration, progress=progress)
    return [_recording(c, res.t, res.q[i], res.f[i], res.q_ref[i]) for i, c in enumerate(cases)]


def generate_recording(case: RecordingCase) -> tuple[Samples, dict[str, object]]:
    """One recording, made alone (noise from ``case.seed``), and its truth.

    Examples
    --------
    >>> case = quick_recording_set()[1]
    >>> samples, truth = generate_recording(replace(case, duration=2.0,
    ...     fault=replace(case.fault, onset=1.0)))
    >>> samples.n_samples, samples.axis_names, truth["kind"], truth["parameter"]
    (2000, ('x', 'y'), 'break', 'coulomb')
    """
    return _simulate_group([case], case.seed)[0], case.truth()


@dataclass(frozen=True, slots=True, kw_only=True)
class _Group:
    key: tuple[str, str]
    cases: tuple[RecordingCase, ...] = field(default_factory=tuple)
    seed: int = 0


def batches(cases: Sequence[RecordingCase], seed: int = 0) -> tuple[_Group, ...]:
    """The cases grouped by controller and trajectory, each with its batch seed."""
    keys = list(dict.fromkeys(c.group for c in cases))
    seeds = np.random.SeedSequence([int(seed), 99]).spawn(len(keys))
    return tuple(
        _Group(key=k, cases=tuple(c for c in cases if c.group == k),
               seed=int(s.generate_state(1)[0]))
        for k, s in zip(keys, seeds, strict=True)
    )


def generate_batch(group: _Group, progress: Callable[[int, int], None] | None = None
                   ) -> list[tuple[RecordingCase, Samples, dict[str, object]]]:
    """Simulate one group of :func:`batches`: (case, recording, truth) per case."""
    samples = _simulate_group(group.cases, group.seed, progress)
    return [(c, s, c.truth()) for c, s in zip(group.cases, samples, strict=True)]


def generate_recordings(cases: Sequence[RecordingCase], seed: int = 0
                        ) -> Iterator[tuple[RecordingCase, Samples, dict[str, object]]]:
    """Every case's recording and truth, simulated batch by batch (one batch per group).

    The order is that of :func:`batches` (group by group, cases in their order within it).
    """
    for group in batches(cases, seed):
        yield from generate_batch(group)


__all__ = [
    "ALL_CONTROLLERS",
    "CONTROLLERS",
    "DURATIONS",
    "FAULT_KINDS",
    "FAULT_PARAMETERS",
    "HEALTHY_START",
    "PARTS",
    "TRAJECTORIES",
    "RecordingCase",
    "RecordingFault",
    "batches",
    "generate_batch",
    "generate_recording",
    "generate_recordings",
    "quick_recording_set",
    "recording_set",
    "trajectory",
]
