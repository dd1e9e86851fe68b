"""Batch analysis jobs: an uploaded recording analysed like ``torquewatch analyze``.

A job is a row of the ``jobs`` table (queued, running, done, failed) and its uploaded
file under ``DIR/uploads/<job>/``. A :class:`JobRunner` thread in each server process
claims queued jobs one at a time (an UPDATE that only one process can win), runs
:func:`api.analysis.analyze` with the machine's config (one worker: the server's cores
serve requests), writes the progress, then the ``--json`` document or the error (a
recording that does not parse: the reader's message). Jobs survive a restart: at start
the jobs left running by a killed server are queued again (:func:`requeue_running`)
and run.
"""

from __future__ import annotations

import json
import threading

import sqlalchemy as sa

from ._json import json_clean
from .store import Store, jobs, machines, now


def requeue_running(store: Store) -> int:
    """Queue again the jobs a stopped server left running; returns how many."""
    with store.write() as conn:
        return conn.execute(jobs.update().where(jobs.c.status == "running").values(
            status="queued", progress=0.0, updated=now())).rowcount


def claim_next(store: Store) -> tuple[str, str, str] | None:
    """Claim the oldest queued job: (id, machine, path), or None."""
    while True:
        with store.write() as conn:
            row = conn.execute(sa.select(jobs.c.id, jobs.c.machine, jobs.c.path).where(
                jobs.c.status == "queued").order_by(jobs.c.created).limit(1)).first()
            if row is None:
                return None
            won = conn.execute(jobs.update().where(
                jobs.c.id == row.id, jobs.c.status == "queued").values(
                status="running", updated=now())).rowcount
        if won:
            return row.id, row.machine, row.path


def run_job(store: Store, job: str, machine: str, path: str) -> None:
    """Analyse one claimed job's recording and record the result or the error."""
    from .analysis import analyze
    from .machine_config import machine_config_from_mapping

    def progress(done: float, total: float) -> None:
        frac = min(0.99, done / total) if total > 0 else 0.0
        with store.write() as conn:
            conn.execute(jobs.update().where(jobs.c.id == job).values(
                progress=frac, updated=now()))

    try:
        with store.read() as conn:
            cfg = conn.execute(sa.select(machines.c.config).where(
                machines.c.id == machine)).scalar_one_or_none()
        if cfg is None:
            msg = f"machine {machine!r} was deleted"
            raise ValueError(msg)
        config = machine_config_from_mapping(json.loads(cfg), where="machine config")
        report = analyze([path], machine_config=config, workers=1, out_dir=None, plots=False,
                         progress=progress)
        doc = json.dumps(json_clean(report.to_json_dict()), allow_nan=False)
        values = {"status": "done", "progress": 1.0, "result": doc, "error": None}
    except Exception as exc:  # noqa: BLE001 - a job fails with its message, the server lives
        name = path.rsplit("/", 1)[-1]
        text = str(exc).replace(path, name)
        values = {"status": "failed", "error": f"{type(exc).__name__}: {text}"
                  if not isinstance(exc, ValueError | FileNotFoundError) else text}
    with store.write() as conn:
        conn.execute(jobs.update().where(jobs.c.id == job).values(updated=now(), **values))


class JobRunner:
    """A daemon thread that runs queued jobs (woken on upload, else polling)."""

    def __init__(self, store: Store, poll: float = 1.0) -> None:
        self.store = store
        self.poll = poll
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the thread."""
        self._thread = threading.Thread(target=self._loop, name="torquewatch-jobs", daemon=True)
        self._thread.start()

    def wake(self) -> None:
        """Look for queued jobs now."""
        self._wake.set()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop after the current job."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                claimed = claim_next(self.store)
            except sa.exc.SQLAlchemyError:
                claimed = None
            if claimed is None:
                self._wake.wait(self.poll)
                self._wake.clear()
                continue
            run_job(self.store, *claimed)


__all__ = ["JobRunner", "claim_next", "requeue_running", "run_job"]
