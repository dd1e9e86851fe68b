"""The store (api.store) on SQLite and on a real PostgreSQL server, and concurrency."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest
import sqlalchemy as sa

from api.machine_config import machine_config_from_mapping
from api.store import SCHEMA_VERSION, SchemaError, Store, database_url, machines, meta
from api.stream import BatchError, StreamService, initial_health
from tests._pg import fresh_database, postgres_url
from tests._service_data import STEP_CONFIG, step_estimates


@pytest.fixture(params=["sqlite", "postgresql"])
def url(request, tmp_path) -> str:
    if request.param == "sqlite":
        return database_url(tmp_path)
    pg, reason = postgres_url()
    if pg is None:
        pytest.skip(reason)
    return database_url(database=fresh_database(pg, f"tw_{abs(hash(str(tmp_path)))}"))


def _register(store: Store, machine: str) -> None:
    cfg = machine_config_from_mapping(STEP_CONFIG)
    with store.write() as conn:
        conn.execute(machines.insert().values(
            id=machine, config=json.dumps(STEP_CONFIG), created=0.0, n_samples=0, version=0,
            health=initial_health(cfg)))


def _batches(n: int = 400, duration: float = 240.0):
    t, est = step_estimates(duration=duration, t_step=min(150.0, 0.8 * duration))
    for k in range(0, t.size, n):
        sl = slice(k, k + n)
        yield t[sl], {p: v[sl] for p, v in est.items()}


def _health(store: Store, machine: str) -> str:
    with store.read() as conn:
        return conn.execute(sa.select(machines.c.health).where(
            machines.c.id == machine)).scalar_one()


def test_schema_is_created_versioned_and_kept(url) -> None:
    store = Store.open(url)
    assert store.schema_version() == SCHEMA_VERSION
    _register(store, "m")
    store.dispose()
    again = Store.open(url)  # reopening upgrades nothing and keeps the data
    with again.read() as conn:
        assert conn.execute(sa.select(machines.c.id)).scalars().all() == ["m"]
    with again.write() as conn:
        conn.execute(meta.update().values(value=str(SCHEMA_VERSION + 1)))
    again.dispose()
    with pytest.raises(SchemaError, match="newer"):
        Store.open(url)


def test_sqlite_default_is_a_wal_file_in_the_data_folder(tmp_path) -> None:
    store = Store.open(database_url(tmp_path / "data"))
    assert (tmp_path / "data" / "torquewatch.db").exists()
    with store.read() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 2  # FULL


@pytest.mark.slow
def test_batches_and_health_on_the_store(url) -> None:
    store = Store.open(url)
    _register(store, "drive")
    svc = StreamService(store)
    for t, est in _batches():
        assert svc.ingest_estimates("drive", t, est, None, None)["accepted"] == t.size
    doc = json.loads(_health(store, "drive"))
    assert doc["health"]["x"]["status"] == "break"
    assert [a["parameter"] for a in doc["alarms"]] == ["coulomb"]
    # a fresh service (another process, or after a restart) continues from the store
    other = StreamService(store)
    t = np.array([240.0, 240.1])
    other.ingest_estimates("drive", t, {"coulomb_x": [6.0, 6.0], "viscous_x": [20.0, 20.0]},
                           None, None)
    with store.read() as conn:
        assert conn.execute(sa.select(machines.c.n_samples)).scalar_one() == 2402


@pytest.mark.slow
@pytest.mark.parametrize("overlap", [False, True], ids=["commit-in-slot", "overlap-commit"])
def test_one_machine_is_serialized_and_machines_run_in_parallel(url, overlap) -> None:
    """Two services on one store stand for two worker processes (separate caches); with
    overlap_commit a thread's commit overlaps another thread's computation."""
    store = Store.open(url)
    names = ["m0", "m1"]
    for m in names:
        _register(store, m)
    services = [StreamService(store, overlap_commit=overlap),
                StreamService(store, overlap_commit=overlap)]
    errors: list[BaseException] = []

    def feed(machine: str, k: int) -> None:
        try:
            for j, (t, est) in enumerate(_batches(100, 90.0)):
                services[(j + k) % 2].ingest_estimates(machine, t, est, None, None)
        except BaseException as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=feed, args=(m, k)) for k, m in enumerate(names)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(120)
    assert not errors
    # every machine ends as one sequential run does
    _register(store, "ref")
    for t, est in _batches(100, 90.0):
        StreamService(store).ingest_estimates("ref", t, est, None, None)
    want = json.loads(_health(store, "ref"))
    for m in names:
        got = json.loads(_health(store, m))
        for a in got["alarms"]:
            a.pop("machine"), a.pop("uid")
        for a in want["alarms"]:
            a.pop("machine", None), a.pop("uid", None)
        assert got == want
    # the same batch sent twice at once to two workers: exactly one is accepted
    t = np.array([300.0, 300.1])
    est = {"coulomb_x": [6.0, 6.0], "viscous_x": [20.0, 20.0]}
    outcome: list[str] = []
    barrier = threading.Barrier(2)

    def send(svc: StreamService) -> None:
        barrier.wait()
        try:
            svc.ingest_estimates("m0", t, est, None, None)
            outcome.append("accepted")
        except BatchError as exc:
            outcome.append(exc.msg)

    pair = [threading.Thread(target=send, args=(s,)) for s in services]
    for th in pair:
        th.start()
    for th in pair:
        th.join(60)
    assert sorted(outcome)[0] == "accepted" and "after the last accepted" in sorted(outcome)[1]
