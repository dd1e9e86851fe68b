"""Identification of recordings as runs, in this process, local workers or on Dask.

One :class:`IdentifyTask` reads one recording in chunks (memory flat in its length)
and identifies the configured model (:mod:`estimator.identify`): the batch estimate
of the whole run and one estimate per window. :func:`run_tasks` runs many, in worker
processes on the local cores or as tasks on a Dask distributed cluster; the result
does not depend on where (each run's arithmetic is the same, results come in task
order). Shared by ``analyze``, ``explain`` and the service's batch jobs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from estimator.identify import FilterSettings, IdentificationStream, RegressorSpec
from plant.sources import RecordingSource, iter_source

from ._types import FloatArray
from .machine_config import ModelPlan


# -- identification of one run (runs in a worker) ------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True)
class IdentifyTask:
    """One identification job (picklable: plain values only).

    ``window`` [s] gives windowed estimates (None: the batch fit only), one every
    ``window_step`` [s] (None: ``window``, no overlap), ``span`` [s]
    reads only the first seconds of the recording, ``reference`` is the excitation
    reference u_i / n (None: the run's own). ``probe_windows`` [s] are further window
    lengths identified from the same read (one more stream each), reported as
    :class:`WindowProbe` in ``RunEstimates.probes``: analyze chooses its window from
    them.
    """

    source: RecordingSource
    plan: ModelPlan
    filters: FilterSettings
    window: float | None
    chunk_rows: int
    axis_units: str | tuple[tuple[str, str], ...] | None
    reference: tuple[float, ...] | None
    span: float | None
    probe_windows: tuple[float, ...] = ()
    window_step: float | None = None


@dataclass(frozen=True, eq=False, kw_only=True)
class WindowProbe:
    """Windowed estimates of one run at one candidate window length (own time base).

    Attributes
    ----------
    window : float
        Window length [s].
    t_start, t_end : ndarray, shape (n_windows,)
        Window bounds [s].
    std, excitation : ndarray, shape (n_windows, n_params)
    relative_error : ndarray, shape (n_windows,)
    theta : ndarray, shape (n_windows, n_params), optional
        The windows' estimates [parameter units] (their scatter is the monitor's noise).
    """

    window: float
    t_start: FloatArray
    t_end: FloatArray
    std: FloatArray
    excitation: FloatArray
    relative_error: FloatArray
    theta: FloatArray | None = None


@dataclass(frozen=True, eq=False, kw_only=True)
class RunEstimates:
    """What the identification of one run gives (own time base of the recording).

    Attributes
    ----------
    source : RecordingSource
    labels, units : tuple of str
        Parameter labels and units, in theta order.
    axis_names, axis_units : tuple of str
    t_first, t_last : float
        First and last time of the recording [s].
    n_samples : int
        Rows read.
    dt : float
        Sampling period [s].
    theta, std, excitation : ndarray, shape (n_params,)
        Batch estimate of the whole run [parameter units], its standard deviation and
        excitation.
    relative_error : float
        ||f - Y theta|| / ||f|| of the batch fit.
    t_start, t_end : float
        First and last sample the batch fit used [s].
    window_t_start, window_t_end : ndarray, shape (n_windows,)
        Window bounds [s].
    window_theta, window_std, window_excitation : ndarray, shape (n_windows, n_params)
    window_relative_error : ndarray, shape (n_windows,)
    column_mean_square : ndarray, shape (n_params,)
    relative_error_axis, residual_rms, inflation : ndarray, shape (n_axes,)
        Batch fit per axis: ||f_i - Y_i theta|| / ||f_i||, the residual RMS [N or
        N m] and the residual variance inflation (1 + rho) / (1 - rho) of lag-1
        autocorrelation rho (the model check reads them).
    window_residual_rms : ndarray, shape (n_windows, n_axes)
        Residual RMS of each window's fit per axis [N or N m].
    window_speed : ndarray, shape (n_windows,)
        RMS over each window of the speed |dq| = sqrt(sum over the axes of dq_i^2)
        (first differences of q) [m/s or rad/s]: the window's operating point. On a
        circle it is r w whatever the phase, unlike a single axis's RMS velocity.
    speed : float
        The same over the whole run.
    speed_profile : ndarray, shape (n_bins,)
        The same per bin of ``profile_period`` seconds (about PROFILE_PERIOD, a whole
        number of samples) from the run's first sample: the motion's repetition is read
        from it.
    profile_period : float
        Bin length of ``speed_profile`` [s].
    probes : tuple of WindowProbe
        The task's probe windows, in its order.
    """

    source: RecordingSource
    labels: tuple[str, ...]
    units: tuple[str, ...]
    axis_names: tuple[str, ...]
    axis_units: tuple[str, ...]
    t_first: float
    t_last: float
    n_samples: int
    dt: float
    theta: FloatArray
    std: FloatArray
    excitation: FloatArray
    relative_error: float
    t_start: float
    t_end: float
    column_mean_square: FloatArray
    window_t_start: FloatArray
    window_t_end: FloatArray
    window_theta: FloatArray
    window_std: FloatArray
    window_excitation: FloatArray
    window_relative_error: FloatArray
    relative_error_axis: FloatArray | None = None
    residual_rms: FloatArray | None = None
    inflation: FloatArray | None = None
    window_residual_rms: FloatArray | None = None
    window_speed: FloatArray | None = None
    speed: float | None = None
    speed_profile: FloatArray | None = None
    profile_period: float | None = None
    probes: tuple[WindowProbe, ...] = ()

    @property
    def n_windows(self) -> int:
        """Number of windowed estimates."""
        return int(self.window_t_start.shape[0])

    @property
    def reference(self) -> FloatArray:
        """Unique information per sample of each parameter, u_i / n (excitation reference)."""
        return self.excitation * self.column_mean_square

    def theta_dict(self) -> dict[str, float]:
        """The batch estimate as {label: value}."""
        return {k: float(v) for k, v in zip(self.labels, self.theta, strict=True)}


def identify_task(task: IdentifyTask,
                   progress: Callable[[int], None] | None = None) -> RunEstimates | SkippedRun:
    """Read one recording in chunks and identify it (module-level: runs in workers).

    Returns a SkippedRun for a recording too short to fit; errors name the file.
    """
    source = task.source
    try:
        return _identify(task, progress)
    except ValueError as exc:
        text = str(exc)
        if source.path in text:
            raise
        msg = f"{source.path}: {text}"
        raise ValueError(msg) from None


def _identify(task: IdentifyTask,
              progress: Callable[[int], None] | None) -> RunEstimates | SkippedRun:
    spec = task.plan.spec()
    units = dict(task.axis_units) if isinstance(task.axis_units, tuple) else task.axis_units
    stream: IdentificationStream | None = None
    probes: list[IdentificationStream] = []
    index: list[int] | None = None
    t_first = t_last = math.nan
    n = 0
    dt = math.nan
    names: tuple[str, ...] = ()
    force_units: tuple[str, ...] = ()
    # per raw window index j = n // win_raw (the stream's rule): sum of |dq|^2, count
    win_raw = 1 << 62
    speed_sum = np.zeros(0)
    speed_n = np.zeros(0)
    # the speed profile: the same sums per PROFILE_PERIOD bin (the motion's cycle)
    prof_raw = 1
    prof_sum = np.zeros(0)
    prof_n = np.zeros(0)
    q_prev = None
    for chunk in iter_source(task.source, task.chunk_rows, units):
        if stream is None:
            names = chunk.axis_names
            missing = [a for a in task.plan.axis_names if a not in names]
            if missing:
                msg = (f"axes {missing} of the history are not in this recording; it has axes "
                       f"{list(names)} (analyse one machine per call)")
                raise ValueError(msg)
            index = [names.index(a) for a in task.plan.axis_names]
            got_units = tuple(chunk.axis_units[i] for i in index)
            if got_units != task.plan.axis_units:
                msg = (f"axis units {got_units} differ from the history's "
                       f"{task.plan.axis_units} (analyse one machine per call)")
                raise ValueError(msg)
            if chunk.n_samples < 2:
                return SkippedRun(source=task.source, n_samples=chunk.n_samples,
                                  reason="fewer than 2 samples: no sampling period")
            force_units = tuple(chunk.force_units[i] for i in index)
            dt = chunk.dt
            step = task.window if task.window_step is None else task.window_step
            if task.window is not None:
                win_raw = max(task.filters.decimation, round(step / dt))
            prof_raw = max(1, round(PROFILE_PERIOD / dt))
            t_first = float(chunk.t[0])
            ref = None if task.reference is None else np.array(task.reference)
            stream = IdentificationStream(
                spec, dt=dt, filters=task.filters, window=task.window, forgetting_time=None,
                excitation_reference=ref, window_step=task.window_step,
            )
            probes = [IdentificationStream(spec, dt=dt, filters=task.filters, window=w,
                                           forgetting_time=None, excitation_reference=ref)
                      for w in task.probe_windows]
        elif chunk.axis_names != names:  # pragma: no cover - readers keep the columns
            msg = "the axes change within the recording"
            raise ValueError(msg)
        t, q, f = chunk.t, chunk.q[:, index], chunk.f[:, index]
        if task.span is not None:
            keep = t < t_first + task.span
            t, q, f = t[keep], q[keep], f[keep]
        if t.size:
            stream.update(t, q, f)
            for p in probes:
                p.update(t, q, f)
            # |dq_k|^2 = sum_i ((q_ik - q_i,k-1) / dt)^2, assigned to sample k's window
            prev = q[:1] if q_prev is None else q_prev
            v2 = np.sum(np.diff(np.concatenate((prev, q)), axis=0) ** 2, axis=1) / dt**2
            speed_sum, speed_n = _add_binned(speed_sum, speed_n, v2, n, win_raw)
            prof_sum, prof_n = _add_binned(prof_sum, prof_n, v2, n, prof_raw)
            q_prev = q[-1:]
            t_last = float(t[-1])
            n += int(t.size)
        if progress is not None:
            progress(chunk.n_samples)
        if task.span is not None and t.size < chunk.n_samples:
            break
    try:
        result = stream.finish()
    except ValueError as exc:  # finish() refuses only a record too short for one fit
        return SkippedRun(source=task.source, n_samples=n, reason=str(exc))
    probe_results = []
    for p in probes:
        pw = p.finish().windows
        probe_results.append(WindowProbe(
            window=float(p.window), t_start=pw.t_start.copy(), t_end=pw.t_end.copy(),
            std=std_from_covariance(pw.covariance), excitation=pw.excitation.copy(),
            relative_error=pw.relative_error.copy(), theta=pw.theta.copy()))
    b = result.batch
    w = result.windows
    empty = np.zeros((0, spec.n_params))
    speed = float(np.sqrt(speed_sum.sum() / max(1.0, float(speed_n.sum()))))
    if w is None:
        win_speed = np.zeros(0)
    else:
        # the speed sums per step; a window is its last `blocks` steps
        blocks = 1 if task.window_step is None else max(1, round(task.window / step))
        jw = np.round((w.t_start - t_first) / dt).astype(np.int64) // win_raw
        jw = np.clip(jw, 0, max(0, speed_n.size - 1))
        cs = np.concatenate(([0.0], np.cumsum(speed_sum)))
        cn = np.concatenate(([0.0], np.cumsum(speed_n)))
        hi = np.minimum(jw + blocks, speed_n.size)
        win_speed = np.sqrt((cs[hi] - cs[jw]) / np.maximum(cn[hi] - cn[jw], 1.0))
    return RunEstimates(
        source=task.source,
        labels=b.labels,
        units=_force_units(b.units, spec, force_units),
        axis_names=spec.axis_names,
        axis_units=task.plan.axis_units,
        t_first=t_first,
        t_last=t_last,
        n_samples=n,
        dt=float(dt),
        theta=b.theta.copy(),
        std=std_from_covariance(b.covariance),
        excitation=b.excitation.copy(),
        relative_error=float(b.relative_error),
        t_start=float(b.t_start),
        t_end=float(b.t_end),
        column_mean_square=b.column_mean_square.copy(),
        window_t_start=np.zeros(0) if w is None else w.t_start.copy(),
        window_t_end=np.zeros(0) if w is None else w.t_end.copy(),
        window_theta=empty if w is None else w.theta.copy(),
        window_std=empty if w is None else std_from_covariance(w.covariance),
        window_excitation=empty if w is None else w.excitation.copy(),
        window_relative_error=np.zeros(0) if w is None else w.relative_error.copy(),
        relative_error_axis=b.relative_error_axis.copy(),
        residual_rms=b.residual_rms.copy(),
        inflation=b.inflation.copy(),
        window_residual_rms=(np.zeros((0, spec.n_dof)) if w is None
                             else w.residual_rms.copy()),
        window_speed=win_speed,
        speed=speed,
        speed_profile=np.sqrt(prof_sum / np.maximum(prof_n, 1.0)),
        profile_period=prof_raw * float(dt),
        probes=tuple(probe_results),
    )



#: Bin length of a run's speed profile [s] (RunEstimates.speed_profile).
PROFILE_PERIOD = 0.1


def _add_binned(total: FloatArray, count: FloatArray, values: FloatArray, first: int,
                width: int) -> tuple[FloatArray, FloatArray]:
    """Add `values` (samples first, first + 1, ... of the run) to per-bin sums and counts
    of `width` samples each, growing the arrays as the run goes on."""
    j = (first + np.arange(values.size)) // width
    size = int(j[-1]) + 1
    if size > count.size:
        total = np.concatenate((total, np.zeros(size - count.size)))
        count = np.concatenate((count, np.zeros(size - count.size)))
    return (total + np.bincount(j, weights=values, minlength=size),
            count + np.bincount(j, minlength=size))

_STANDARD_FORCE = {"m": "N", "rad": "N m"}


def _force_units(units: tuple[str, ...], spec: RegressorSpec,
                 force_units: tuple[str, ...]) -> tuple[str, ...]:
    """Parameter units when a recording's force is not in N / N m (e.g. a current in A):
    the force unit replaces N (N m) in each unit; inertias become <unit> s^2/m (s^2/rad)."""
    axis_units = dict(zip(spec.axis_names, spec.axis_units, strict=True))
    force = dict(zip(spec.axis_names, force_units, strict=True))
    if all(force[a] == _STANDARD_FORCE[u] for a, u in axis_units.items()):
        return units
    out = []
    for label, unit in zip(spec.param_labels, units, strict=True):
        axis = next((a for a in spec.axis_names if label.endswith("_" + a)), None)
        if axis is None or force[axis] == _STANDARD_FORCE[axis_units[axis]]:
            out.append(unit)
            continue
        std, fu = _STANDARD_FORCE[axis_units[axis]], force[axis]
        if unit.startswith("kg"):
            out.append(f"{fu} s^2/{axis_units[axis]}")
        else:
            out.append(unit.replace(std, fu, 1))
    return tuple(out)


@dataclass(frozen=True, slots=True, kw_only=True)
class SkippedRun:
    """A recording left out of the history: too short to identify."""

    source: RecordingSource
    n_samples: int
    reason: str


def std_from_covariance(covariance: FloatArray) -> FloatArray:
    """Standard deviations from covariances (..., p, p); a negative diagonal (round-off
    in a nearly singular window) means no information: inf."""
    diag = np.diagonal(covariance, axis1=-2, axis2=-1)
    return np.where(diag >= 0.0, np.sqrt(np.abs(diag)), np.inf)


# -- running tasks ----------------------------------------------------------------------
def _default_workers() -> int:
    from .service import default_workers

    return default_workers()


def run_tasks(tasks: Sequence[IdentifyTask], *, scheduler: object, workers: int | None,
               progress: Callable[[float], None] | None,
               rows: Sequence[int | None] | None = None) -> list[RunEstimates | SkippedRun]:
    """Identify every task: in this process, in `workers` local processes or on the
    Dask cluster `scheduler`; results in task order, whatever ran them."""
    if scheduler is not None:
        return _run_dask(tasks, scheduler, progress)
    n_workers = _default_workers() if workers is None else int(workers)
    if n_workers < 1:
        msg = f"workers must be >= 1 [processes], got {workers!r}"
        raise ValueError(msg)
    if n_workers == 1 or len(tasks) == 1:
        out = []
        for k, task in enumerate(tasks):
            total = None if rows is None else rows[k]
            done = [0]

            def step(n: int, k: int = k, total: int | None = total, done: list = done) -> None:
                done[0] += n
                if progress is not None and total:
                    progress(k + min(done[0] / total, 0.999))

            out.append(identify_task(task, step))
            if progress is not None:
                progress(k + 1.0)
        return out
    from concurrent.futures import ProcessPoolExecutor, as_completed

    results: list[RunEstimates | SkippedRun | None] = [None] * len(tasks)
    with ProcessPoolExecutor(max_workers=min(n_workers, len(tasks))) as pool:
        futures = {pool.submit(identify_task, task): k for k, task in enumerate(tasks)}
        n_done = 0
        try:
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                n_done += 1
                if progress is not None:
                    progress(float(n_done))
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return [r for r in results if r is not None]


def _run_dask(tasks: Sequence[IdentifyTask], scheduler: object,
              progress: Callable[[float], None] | None) -> list[RunEstimates | SkippedRun]:
    try:
        from dask.distributed import Client
    except ImportError as exc:
        msg = ("scheduler: running on a Dask cluster needs the optional dependency "
               "dask[distributed] (pip install 'torquewatch[dask]')")
        raise ImportError(msg) from exc
    own = not isinstance(scheduler, Client)
    if own:
        try:
            client = Client(str(scheduler), timeout="10s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            msg = f"scheduler {scheduler!r}: cannot connect to the Dask scheduler: {exc}"
            raise ValueError(msg) from None
    else:
        client = scheduler
    try:
        futures = client.map(identify_task, list(tasks), pure=False)
        results: list[RunEstimates | SkippedRun] = []
        try:
            for fut in futures:  # in task order (the cluster runs them in parallel)
                results.append(fut.result())
                if progress is not None:
                    progress(float(len(results)))
        except BaseException:
            client.cancel(futures)
            raise
        return results
    finally:
        if own:
            client.close()


__all__ = [
    "IdentifyTask",
    "RunEstimates",
    "SkippedRun",
    "WindowProbe",
    "identify_task",
    "run_tasks",
    "std_from_covariance",
]
