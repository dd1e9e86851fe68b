"""Load benchmark of the health service (``torquewatch serve``), on 127.0.0.1 only.

Prints measured figures only (no assertions). For each store (the SQLite default, and
PostgreSQL in a throwaway cluster started by ``tests/_pg.py`` where one can be started):

1. A fresh ``torquewatch serve`` on a free port of 127.0.0.1 with a temporary data
   directory; an admin key from ``torquewatch keys create``; `--machines` machines
   (default 20) registered with a 2-axis cartesian model (inertia, Coulomb and viscous
   friction per axis, 1-s identification windows, 10-s baseline).
2. `--clients` ingest clients (default 20, one machine each) post `--batches` batches
   (default 30) of `--batch-size` samples (default 1000: t, q and f of axes x and y at
   1 kHz; a sum of sinusoids through the cartesian model's force plus 0.5 N noise, the
   recording of ``bench/bench_analyze.py``), while `--health-clients` clients (default
   5, threads of a separate process: their own GIL, so that the latency measured is
   the server's) query ``GET /v1/machines/{id}/health`` of random machines, every fifth request
   ``GET /v1/health`` (the fleet) instead, back to back (``--health-interval S``: one
   request every S seconds per client, as dashboards polling). Every request body is encoded
   before the clock starts, so the clients' cost is the HTTP exchange only.
   Reported: samples ingested per second (accepted samples / wall time from the first
   post to the last answer) and the p50 / p99 latency of the health requests made
   while ingestion ran; then, for comparison, the machine-health latency of the same
   clients for 2 s without ingestion (the read path alone). Repeated `--repeats` times
   (default 3) on fresh machines of the same server, medians reported. The server runs
   ``--workers`` processes (default: the usable cores). SQLite is the default store
   (WAL, ``synchronous=FULL``: one fsync per batch); the PostgreSQL cluster is
   restarted with ``fsync=on`` (``--pg-fsync off`` keeps tests/_pg.py's fast setting).
   Also the CPU time (user + system, from /proc) of the server's processes (and of the
   PostgreSQL server's) during the round, per sample: with it, the rate the CPU allows
   when those processes have the workers' cores to themselves (an upper bound that
   ignores lock and fsync waits), a figure that a busy shared machine does not distort
   as it does the wall-clock rate.
3. ``analyze`` (:func:`api.analysis.analyze`, as ``torquewatch analyze`` runs it) on
   the same samples: one Parquet recording per machine holding exactly the samples its
   client posted, analysed by a pool of as many processes as usable cores (analyze
   reads the recordings of one machine; the service's workers likewise share the
   cores). Reported: samples per second, CPU time per sample, and the service's figures
   as ratios of them.

Bounded: at most `--batches` batches per client, and every client stops at
`--time-limit` seconds (default 120 s) even if the batches are not all posted; the
servers and the PostgreSQL cluster are stopped at the end (also on error or Ctrl-C).
The load average is printed at the start and the end: on a shared machine the figures
are only as good as the cores the benchmark got.

Run: ``python bench/bench_service.py`` (``--repeats 1 --batches 10`` for a quick look;
``--stores sqlite`` to skip PostgreSQL).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import http.client
import json
import os
import random
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

DT = 1e-3  # sample period [s]
# per axis: inertia [kg], Coulomb [N], viscous [N s/m] (as bench/bench_analyze.py)
THETA = {"x": (20.0, 8.0, 30.0), "y": (8.0, 4.0, 15.0)}
#: Machine config of every benchmark machine (the tables of the analyze TOML).
CONFIG: dict[str, object] = {
    "model": {"mechanism": "cartesian", "axes": ["x", "y"], "axis_units": "m"},
    "identification": {"window": 1.0},
    "baseline": {"duration": 10.0},
}
HOST = "127.0.0.1"


# -- the samples --------------------------------------------------------------------------
def synthesize(n: int, *, seed: int) -> dict[str, np.ndarray]:
    """`n` samples at 1 kHz of the 2-axis recording: columns t, q_x, f_x, q_y, f_y."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    w = 2.0 * np.pi * np.array([0.23, 0.61, 1.17, 1.9])  # [rad/s]
    phase = rng.uniform(0.0, 2.0 * np.pi, (2, w.size))
    amp = 0.1 / w.size  # [m]
    arg = t[:, None, None] * w + phase
    q = np.sum(amp * np.sin(arg), -1)
    dq = np.sum(amp * w * np.cos(arg), -1)
    ddq = -np.sum(amp * w * w * np.sin(arg), -1)
    cols = {"t": t}
    for i, a in enumerate(("x", "y")):
        m, fc, fv = THETA[a]
        # f = m ddq + Fc tanh(dq / v_eps) + b dq + noise   [N]
        f = m * ddq[:, i] + fc * np.tanh(dq[:, i] / 1e-3) + fv * dq[:, i]
        cols[f"q_{a}"] = np.round(q[:, i] / 1e-6) * 1e-6  # 1 um encoder
        cols[f"f_{a}"] = f + rng.normal(0.0, 0.5, n)
    return cols


def batch_bodies(cols: dict[str, np.ndarray], batch_size: int) -> list[bytes]:
    """The JSON bodies of ``POST /v1/machines/{id}/samples``, one per batch, in order."""
    out = []
    for k0 in range(0, cols["t"].size, batch_size):
        sl = slice(k0, k0 + batch_size)
        doc = {
            "t": cols["t"][sl].tolist(),
            "axes": {a: {"q": cols[f"q_{a}"][sl].tolist(), "f": cols[f"f_{a}"][sl].tolist()}
                     for a in ("x", "y")},
        }
        out.append(json.dumps(doc).encode())
    return out


def write_recording(cols: dict[str, np.ndarray], path: Path) -> Path:
    """The samples as a Parquet recording (the recording format of ``analyze``)."""
    from plant.recording import Samples
    from plant.recording import write_recording as write

    q = np.column_stack([cols["q_x"], cols["q_y"]])
    f = np.column_stack([cols["f_x"], cols["f_y"]])
    write(Samples(t=cols["t"].copy(), q=q, f=f, axis_names=("x", "y")), path)
    return path


# -- the server ---------------------------------------------------------------------------
def free_port() -> int:
    """A TCP port of 127.0.0.1 that is free now."""
    with socket.socket() as s:
        s.bind((HOST, 0))
        return int(s.getsockname()[1])


def _torquewatch(*args: str) -> list[str]:
    exe = shutil.which("torquewatch")
    return [exe, *args] if exe else [sys.executable, "-m", "api", *args]


def create_key(store_args: Sequence[str], role: str = "admin") -> str:
    """A new API key from ``torquewatch keys create`` (its stdout is the key alone)."""
    res = subprocess.run(_torquewatch("keys", "create", "--role", role, "--name",
                                      f"bench-{role}-{time.monotonic_ns()}", *store_args),
                         check=True, capture_output=True, text=True, timeout=60)
    return res.stdout.strip()


@contextlib.contextmanager
def serve(store_args: Sequence[str], log: Path, workers: int) -> Iterator[tuple[str, int]]:
    """A running ``torquewatch serve`` on 127.0.0.1; yields (base URL, process id), stops
    it after."""
    port = free_port()
    with log.open("w") as fh:
        proc = subprocess.Popen(_torquewatch("serve", "--host", HOST, "--port", str(port),
                                             "--workers", str(workers), *store_args),
                                stdout=fh, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120.0
        while True:
            if proc.poll() is not None:
                msg = f"torquewatch serve exited with {proc.returncode}:\n{log.read_text()}"
                raise RuntimeError(msg)
            try:
                status, _ = request(HOST, port, "GET", "/healthz")
                if status == 200:
                    break
            except OSError:
                pass
            if time.monotonic() > deadline:
                msg = f"torquewatch serve did not answer within 120 s:\n{log.read_text()}"
                raise RuntimeError(msg)
            time.sleep(0.1)
        yield f"{HOST}:{port}", proc.pid
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=20)


def request(host: str, port: int, method: str, path: str, body: bytes | None = None,
            key: str | None = None) -> tuple[int, bytes]:
    """One HTTP request on a fresh connection: (status, body)."""
    conn = http.client.HTTPConnection(host, port, timeout=60)
    try:
        conn.request(method, path, body=body, headers=_headers(key, body))
        res = conn.getresponse()
        return res.status, res.read()
    finally:
        conn.close()


def _headers(key: str | None, body: bytes | None) -> dict[str, str]:
    h = {"Accept": "application/json"}
    if key:
        h["Authorization"] = f"Bearer {key}"
    if body is not None:
        h["Content-Type"] = "application/json"
    return h


# -- the load -----------------------------------------------------------------------------
def register(base: str, key: str, ids: Sequence[str]) -> None:
    """Register the machines `ids` with :data:`CONFIG` (admin key)."""
    host, port = base.split(":")
    for mid in ids:
        body = json.dumps({"id": mid, "config": CONFIG}).encode()
        status, text = request(host, int(port), "POST", "/v1/machines", body, key)
        if status != 201:
            msg = f"POST /v1/machines {mid}: HTTP {status}: {text[:500]!r}"
            raise RuntimeError(msg)


def _health_client(host: str, port: int, key: str, ids: Sequence[str], seed: int,
                   start: threading.Barrier, stop: threading.Event, lat_machine: list[float],
                   lat_fleet: list[float], errors: list[str], lock: threading.Lock,
                   interval: float = 0.0) -> None:
    """GET the health of random machines, every fifth the fleet's, one request every
    `interval` seconds (0: back to back), until `stop`; latencies [s] appended to
    `lat_machine` and `lat_fleet`."""
    rng = random.Random(seed)
    conn = http.client.HTTPConnection(host, port, timeout=60)
    hdrs = _headers(key, None)
    start.wait()
    k = 0
    try:
        while not stop.is_set():
            fleet = k % 5 == 4
            path = "/v1/health" if fleet else f"/v1/machines/{rng.choice(ids)}/health"
            t0 = time.perf_counter()
            conn.request("GET", path, headers=hdrs)
            res = conn.getresponse()
            res.read()
            dt = time.perf_counter() - t0
            if res.status != 200:
                with lock:
                    errors.append(f"{path}: HTTP {res.status}")
                break
            (lat_fleet if fleet else lat_machine).append(dt)
            k += 1
            if interval > dt:
                stop.wait(interval - dt)
    finally:
        conn.close()


def _health_process(host: str, port: int, key: str, ids: Sequence[str], clients: int,
                    seed: int, interval: float, ready, go, stop, out) -> None:  # noqa: ANN001
    """The health clients, as threads of their own process (its own GIL: the latency
    measured is the server's, not this benchmark's ingest clients'): they start at `go`,
    stop at `stop` (multiprocessing events) and send (machine latencies, fleet
    latencies, errors, CPU seconds of this process) through the pipe `out`."""
    start = threading.Barrier(clients + 1)
    halt = threading.Event()
    lat_machine: list[float] = []
    lat_fleet: list[float] = []
    errors: list[str] = []
    lock = threading.Lock()
    threads = [threading.Thread(target=_health_client, args=(
        host, port, key, ids, seed + j, start, halt, lat_machine, lat_fleet, errors, lock,
        interval)) for j in range(clients)]
    for th in threads:
        th.start()
    ready.set()
    go.wait()
    start.wait()
    stop.wait()
    halt.set()
    for th in threads:
        th.join()
    out.send((lat_machine, lat_fleet, errors, time.process_time()))
    out.close()


class HealthClients:
    """`clients` health clients in a separate process (:func:`_health_process`); `start()`
    lets them go, `finish()` stops them and returns (machine latencies, fleet latencies,
    errors, their CPU seconds)."""

    def __init__(self, base: str, key: str, ids: Sequence[str], *, clients: int, seed: int,
                 interval: float) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("fork")  # before this process starts its client threads
        host, port_text = base.split(":")
        self._ready, self._go, self._stop = ctx.Event(), ctx.Event(), ctx.Event()
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_health_process, args=(
            host, int(port_text), key, list(ids), clients, seed, interval, self._ready,
            self._go, self._stop, send), daemon=True)
        self._proc.start()
        send.close()
        if not self._ready.wait(60):
            self._proc.kill()
            msg = "the health-client process did not start within 60 s"
            raise RuntimeError(msg)

    def start(self) -> None:
        self._go.set()

    def finish(self) -> tuple[list[float], list[float], list[str], float]:
        self._go.set()
        self._stop.set()
        try:
            if not self._recv.poll(120):
                msg = "the health clients did not stop within 120 s"
                raise RuntimeError(msg)
            return self._recv.recv()
        finally:
            self._proc.join(10)
            if self._proc.is_alive():
                self._proc.kill()


def idle_health(base: str, key: str, ids: Sequence[str], *, clients: int, seconds: float,
                seed: int, interval: float = 0.0) -> dict[str, object]:
    """Health latency with no ingestion running (the read path alone)."""
    health = HealthClients(base, key, ids, clients=clients, seed=seed, interval=interval)
    health.start()
    time.sleep(seconds)
    lat_machine, lat_fleet, errors, _ = health.finish()
    return {"idle_p50": _quantile(lat_machine, 0.50), "idle_p99": _quantile(lat_machine, 0.99),
            "idle_n": len(lat_machine), "idle_fleet_n": len(lat_fleet), "errors": errors}


def run_load(base: str, key: str, ids: Sequence[str], bodies: Sequence[bytes], *,
             batch_size: int, health_clients: int, time_limit: float,
             seed: int, health_interval: float = 0.0) -> dict[str, object]:
    """One round: a client per machine posts `bodies` in order while others read health."""
    host, port_text = base.split(":")
    port = int(port_text)
    health = HealthClients(base, key, ids, clients=health_clients, seed=seed,
                           interval=health_interval) if health_clients else None
    start = threading.Barrier(len(ids) + 1)
    accepted = [0] * len(ids)
    t_done = [0.0] * len(ids)
    errors: list[str] = []
    lock = threading.Lock()
    t_start = [0.0]

    def ingest(i: int) -> None:
        path = f"/v1/machines/{ids[i]}/samples"
        conn = http.client.HTTPConnection(host, port, timeout=120)
        hdrs = _headers(key, b"")
        start.wait()
        try:
            for body in bodies:
                if time.perf_counter() - t_start[0] > time_limit:
                    break
                conn.request("POST", path, body=body, headers=hdrs)
                res = conn.getresponse()
                text = res.read()
                if res.status != 200:
                    with lock:
                        errors.append(f"{path}: HTTP {res.status}: {text[:300]!r}")
                    break
                accepted[i] += int(json.loads(text)["accepted"])
        finally:
            t_done[i] = time.perf_counter()
            conn.close()

    threads = [threading.Thread(target=ingest, args=(i,)) for i in range(len(ids))]
    for th in threads:
        th.start()
    t_start[0] = time.perf_counter()
    if health is not None:
        health.start()
    start.wait()
    for th in threads:
        th.join()
    lat_machine, lat_fleet, health_errors, health_cpu = (
        health.finish() if health is not None else ([], [], [], 0.0))
    errors += health_errors
    wall = max(t_done) - t_start[0]
    n = sum(accepted)
    return {
        "samples": n,
        "wall": wall,
        "rate": n / wall,
        "batches": n // batch_size,
        "health_p50": _quantile(lat_machine, 0.50),
        "health_p99": _quantile(lat_machine, 0.99),
        "health_n": len(lat_machine),
        "fleet_p50": _quantile(lat_fleet, 0.50),
        "fleet_p99": _quantile(lat_fleet, 0.99),
        "fleet_n": len(lat_fleet),
        "cpu_health_clients": health_cpu,
        "errors": errors,
    }


def _quantile(xs: Sequence[float], p: float) -> float:
    if not xs:
        return float("nan")
    return float(np.quantile(np.asarray(xs), p))


def bench_store(name: str, store_args: Sequence[str], bodies: Sequence[bytes],
                args: argparse.Namespace, tmp: Path,
                db_dir: str | None = None) -> list[dict[str, object]]:
    """Every round of one store on one server (`db_dir`: a PostgreSQL data folder, whose
    server's CPU time counts with the service's)."""
    rounds = []
    key = create_key(store_args)
    with serve(store_args, tmp / f"serve-{name}.log", args.workers) as (base, pid):
        for r in range(args.repeats):
            ids = [f"bench-{r}-{i:02d}" for i in range(args.machines)]
            register(base, key, ids)
            cpu0 = tree_cpu_seconds(pid) + _database_cpu(db_dir)
            own0 = time.process_time()
            res = run_load(base, key, ids, bodies[: args.batches],
                           batch_size=args.batch_size, health_clients=args.health_clients,
                           time_limit=args.time_limit, seed=r,
                           health_interval=args.health_interval)
            res["cpu"] = tree_cpu_seconds(pid) + _database_cpu(db_dir) - cpu0
            res["cpu_clients"] = time.process_time() - own0
            res["cpu_per_sample"] = res["cpu"] / max(1, res["samples"])
            # The same machines, now holding their estimates and alarms, without ingestion.
            cpu1 = tree_cpu_seconds(pid) + _database_cpu(db_dir)
            idle = idle_health(base, key, ids, clients=max(1, args.health_clients),
                               seconds=2.0, seed=r, interval=args.health_interval)
            cpu_read = (tree_cpu_seconds(pid) + _database_cpu(db_dir) - cpu1) / max(
                1, idle["idle_n"] + idle["idle_fleet_n"])
            res["errors"] += idle.pop("errors")
            res.update(idle)
            # Ingestion alone: the round's CPU less its health reads at the idle cost per read.
            n_reads = res["health_n"] + res["fleet_n"]
            res["cpu_read"] = cpu_read
            res["cpu_ingest_per_sample"] = max(0.0, res["cpu"] - n_reads * cpu_read) / max(
                1, res["samples"])
            rounds.append(res)
            print(f"  {name} round {r + 1}: {res['samples']:,} samples in {res['wall']:.2f} s"
                  f" = {res['rate']:,.0f} samples/s; machine health p50 "
                  f"{res['health_p50'] * 1e3:.1f} ms, p99 {res['health_p99'] * 1e3:.1f} ms "
                  f"(n = {res['health_n']}); fleet health p50 {res['fleet_p50'] * 1e3:.1f} ms,"
                  f" p99 {res['fleet_p99'] * 1e3:.1f} ms (n = {res['fleet_n']}); machine health"
                  f" without ingestion p50 {res['idle_p50'] * 1e3:.1f} ms, p99 "
                  f"{res['idle_p99'] * 1e3:.1f} ms (n = {res['idle_n']}); CPU of the server"
                  f"{' and database' if name == 'postgresql' else ''} {res['cpu']:.1f} s = "
                  f"{res['cpu_per_sample'] * 1e6:.1f} us per sample ("
                  f"{res['cpu_ingest_per_sample'] * 1e6:.1f} us for ingestion, less "
                  f"{res['health_n'] + res['fleet_n']} reads at {res['cpu_read'] * 1e3:.2f} ms"
                  f"), of the ingest clients {res['cpu_clients']:.1f} s, of the health "
                  f"clients (own process) {res['cpu_health_clients']:.1f} s", flush=True)
            for e in res["errors"][:5]:
                print(f"    error: {e}", flush=True)
    return rounds


# -- analyze on the same samples ----------------------------------------------------------
def _analyze_one(path: str) -> float:
    """CPU time [s] of one analyze of the recording `path` (this process)."""
    from api.analysis import analyze
    from api.machine_config import machine_config_from_mapping

    config = machine_config_from_mapping(CONFIG)
    t0 = time.process_time()
    analyze([path], machine_config=config, workers=1, out_dir=None, plots=False)
    return time.process_time() - t0


def bench_analyze(cols: dict[str, np.ndarray], n_machines: int, tmp: Path,
                  repeats: int) -> tuple[list[float], list[float]]:
    """Wall times and CPU times of analyze over one recording per machine, on a pool of
    the cores."""
    paths = [str(write_recording(cols, tmp / f"machine-{i:02d}.parquet"))
             for i in range(n_machines)]
    walls, cpus = [], []
    with concurrent.futures.ProcessPoolExecutor(max_workers=_cores()) as pool:
        list(pool.map(_analyze_one, paths[: _cores()]))  # imports and warm-up
        for _ in range(repeats):
            t0 = time.perf_counter()
            cpus.append(sum(pool.map(_analyze_one, paths)))
            walls.append(time.perf_counter() - t0)
    return walls, cpus


def _database_cpu(data_dir: str | None) -> float:
    return 0.0 if data_dir is None else tree_cpu_seconds(_postmaster_pid(data_dir))


def tree_cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of process `pid` and its descendants (Linux /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            # utime, stime, and cutime, cstime: children that ended (reaped), e.g. the
            # PostgreSQL backends of closed connections
            total += sum(int(x) for x in fields[11:15]) / tick
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as fh:
                    todo += [int(c) for c in fh.read().split()]
        except (FileNotFoundError, ProcessLookupError):
            continue  # exited meanwhile
    return total


def _postmaster_pid(data_dir: str) -> int:
    """The pid of the PostgreSQL server of `data_dir` (first line of postmaster.pid)."""
    with open(os.path.join(data_dir, "postmaster.pid")) as fh:
        return int(fh.readline())


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def postgres(fsync: bool) -> tuple[str, str] | None:
    """(URL of a fresh database, data folder) on the throwaway cluster of tests/_pg.py, or
    None.

    That cluster runs with ``fsync=off`` (for fast tests); with `fsync` it is restarted
    with ``fsync=on``, as durable as the SQLite store (WAL, ``synchronous=FULL``). The
    cluster is stopped at exit (tests/_pg.py registers it).
    """
    sys.path.insert(0, str(ROOT / "tests"))
    try:
        import _pg  # tests/_pg.py, by the service tests
    finally:
        sys.path.pop(0)
    url, reason = _pg.postgres_url()
    if url is None:
        print(f"  PostgreSQL skipped: {reason}")
        return None
    import psycopg

    with psycopg.connect(url, autocommit=True) as conn:
        data = conn.execute("SHOW data_directory").fetchone()[0]
    if fsync:
        root = os.path.dirname(data)
        port = url.rsplit(":", 1)[1].split("/")[0]
        prefix = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        subprocess.run([*prefix, f"{_pg._bin_dir()}/pg_ctl", "-D", data, "-w", "-t", "60",
                        "-m", "fast", "-l", os.path.join(root, "log"), "-o",
                        f"-h 127.0.0.1 -p {port} -k {root} -c fsync=on", "restart"],
                       check=True, capture_output=True, timeout=120)
        with psycopg.connect(url, autocommit=True) as conn:
            assert conn.execute("SHOW fsync").fetchone()[0] == "on"
    return _pg.fresh_database(url, "bench_service"), data


def _median(rounds: list[dict[str, object]], key: str) -> float:
    return statistics.median(float(r[key]) for r in rounds)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--machines", type=int, default=20, help="machines = ingest clients")
    parser.add_argument("--health-clients", type=int, default=5)
    parser.add_argument("--health-interval", type=float, default=0.0,
                        help="seconds between a health client's requests (0: back to back)")
    parser.add_argument("--batches", type=int, default=30, help="batches per ingest client")
    parser.add_argument("--batch-size", type=int, default=1000, help="samples per batch")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--time-limit", type=float, default=120.0,
                        help="each round stops posting after this [s]")
    parser.add_argument("--stores", default="sqlite,postgresql",
                        help="comma-separated: sqlite, postgresql")
    parser.add_argument("--workers", type=int, default=_cores(),
                        help="worker processes of torquewatch serve (default: usable cores)")
    parser.add_argument("--pg-fsync", choices=("on", "off"), default="on",
                        help="PostgreSQL fsync (on: durable like the SQLite default)")
    args = parser.parse_args(argv)
    if not 1 <= args.machines <= 200 or not 0 <= args.health_clients <= 50:
        parser.error("--machines must be in 1..200 and --health-clients in 0..50")
    if not 1 <= args.batches <= 1000 or not 1 <= args.batch_size <= 100_000:
        parser.error("--batches must be in 1..1000 and --batch-size in 1..100000")

    load0 = os.getloadavg()[0]
    n = args.batches * args.batch_size
    cols = synthesize(n, seed=2024)
    bodies = batch_bodies(cols, args.batch_size)
    print(f"{args.machines} ingest clients x {args.batches} batches of {args.batch_size} "
          f"samples (2 axes, {len(bodies[0]) / 1e3:.0f} kB of JSON each), "
          f"{args.health_clients} health clients ("
          f"{'back to back' if args.health_interval <= 0 else f'every {args.health_interval:g} s'}"
          f"); torquewatch serve --workers {args.workers}; "
          f"{_cores()} usable cores", flush=True)
    summary: dict[str, list[dict[str, object]]] = {}
    with tempfile.TemporaryDirectory(prefix="bench_service_") as tmp_text:
        tmp = Path(tmp_text)
        stores = [s.strip() for s in args.stores.split(",") if s.strip()]
        for store in stores:
            try:
                if store == "sqlite":
                    data = tmp / "data-sqlite"
                    summary["sqlite"] = bench_store("sqlite", ["--data", str(data)], bodies,
                                                    args, tmp)
                elif store == "postgresql":
                    cluster = postgres(fsync=args.pg_fsync == "on")
                    if cluster is not None:
                        url, db_dir = cluster
                        summary["postgresql"] = bench_store(
                            "postgresql", ["--database", url], bodies, args, tmp, db_dir)
                else:
                    parser.error(f"--stores: unknown store {store!r} (sqlite, postgresql)")
            except RuntimeError as exc:  # a server that did not start: the other stores run
                print(f"  {store}: no figures: {exc}", flush=True)
        walls, cpus = bench_analyze(cols, args.machines, tmp, args.repeats)
    analyze_rate = args.machines * n / statistics.median(walls)
    analyze_cpu = statistics.median(cpus) / (args.machines * n)
    print(f"  analyze on the same samples ({args.machines} recordings of {n:,} samples, "
          f"{_cores()} processes; median of {len(walls)}): {statistics.median(walls):.2f} s ="
          f" {analyze_rate:,.0f} samples/s; CPU {analyze_cpu * 1e6:.1f} us per sample")
    print(f"  load average (1 min) at the start {load0:.1f}, at the end {os.getloadavg()[0]:.1f}"
          f" on {_cores()} cores (the machine may be shared)")
    print()
    used = min(args.workers, _cores())  # cores the server's workers can use
    print(f"medians of {args.repeats} round(s); latencies p50 / p99 [ms]; CPU per sample [us]"
          f" of ingestion (server and database processes, less the health reads; analyze: its"
          f" processes); 'CPU bound': the rate "
          f"if the processes had their cores to themselves, {used} / CPU per sample (an upper "
          f"bound: waits for locks and fsync not counted)")
    print("store        samples/s  /analyze  machine health  fleet health  health, idle"
          "  CPU/sample  /analyze  CPU bound")
    for store, rounds in summary.items():
        rate = _median(rounds, "rate")
        ms = {k: _median(rounds, k) * 1e3 for k in ("health_p50", "health_p99", "fleet_p50",
                                                    "fleet_p99", "idle_p50", "idle_p99")}
        cpu = _median(rounds, "cpu_ingest_per_sample")
        print(f"{store:<11} {rate:>10,.0f}  {rate / analyze_rate:>8.2f}  "
              f"{ms['health_p50']:>6.1f} / {ms['health_p99']:<5.1f}"
              f"  {ms['fleet_p50']:>5.1f} / {ms['fleet_p99']:<5.1f}"
              f"  {ms['idle_p50']:>5.1f} / {ms['idle_p99']:<5.1f}"
              f"  {cpu * 1e6:>10.1f}  {analyze_cpu / cpu:>8.2f}  {used / cpu:>9,.0f}")
    print(f"{'analyze':<11} {analyze_rate:>10,.0f}  {1.0:>8.2f}  {'':>14}  {'':>12}  {'':>12}"
          f"  {analyze_cpu * 1e6:>10.1f}  {1.0:>8.2f}  {_cores() / analyze_cpu:>9,.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
