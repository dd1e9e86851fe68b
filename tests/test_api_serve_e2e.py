"""End to end: a real ``torquewatch serve`` process on 127.0.0.1, SIGKILL and restart.

Keys from the CLI and the API, a machine registered, a simulated run with a break of y Coulomb
friction streamed, the alarm seen in health and acknowledged, the server killed with
SIGKILL right after acknowledged batches, restarted: everything acknowledged is there,
and the rest of the run streamed on gives the health of an uninterrupted run, to the bit;
on the SQLite default store and on PostgreSQL (tests/_pg.py).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from api.machine_config import machine_config_from_mapping
from api.stream import MachineState
from tests._service_data import BREAK_CONFIG, batches, cached_break_recording

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args: str) -> str:
    out = subprocess.run([sys.executable, "-m", "api", *args], cwd=ROOT, capture_output=True,
                         text=True, timeout=60, check=True)
    return out.stdout


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    def __init__(self, data: Path, store: list[str] | None = None) -> None:
        self.data, self.port = data, _free_port()
        self.store = ["--data", str(data)] if store is None else store
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "api", "serve", "--host", "127.0.0.1", "--port",
             str(self.port), *self.store], cwd=ROOT,
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        end = time.monotonic() + 60.0
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise AssertionError(self.proc.stderr.read().decode())
            try:
                if httpx.get(self.url + "/healthz", timeout=1.0).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.1)
        raise AssertionError("server did not start within 60 s")

    def kill(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(30)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)


@pytest.fixture(params=["sqlite", "postgresql"])
def server(request, tmp_path):
    """A serve process on the SQLite default store, and on PostgreSQL (a throwaway
    cluster of tests/_pg.py; skipped with the reason where none can be started)."""
    store = None
    if request.param == "postgresql":
        from tests._pg import fresh_database, postgres_url

        url, reason = postgres_url()
        if url is None:
            pytest.skip(reason)
        store = ["--database", fresh_database(url, "e2e_sigkill")]
    srv = Server(tmp_path / "data", store)
    yield srv
    srv.stop()


@pytest.mark.slow
def test_serve_stream_alarm_ack_sigkill_restart_continue(server, tmp_path) -> None:
    from plant.recording import read_recording

    samples = read_recording(cached_break_recording(tmp_path))
    admin = _cli("keys", "create", "--role", "admin", *server.store).strip()
    server.start()
    ha = {"Authorization": f"Bearer {admin}"}
    c = httpx.Client(base_url=server.url, timeout=30.0)
    r = c.post("/v1/keys", json={"role": "write", "name": "ingest"}, headers=ha)
    assert r.status_code == 201
    hw = {"Authorization": f"Bearer {r.json()['key']}"}
    assert c.post("/v1/machines", json={"id": "table-1", "config": BREAK_CONFIG},
                  headers=ha).status_code == 201
    bodies = list(batches(samples, 2000))
    cut = 45  # [batches of 2 s]: after the break at 63 s and its detection
    for body in bodies[:cut]:
        r = c.post("/v1/machines/table-1/samples", json=body, headers=hw)
        assert r.status_code == 200, r.text
    health = c.get("/v1/machines/table-1/health", headers=hw).json()
    assert health["health"]["y"]["status"] == "break"
    (alarm,) = health["alarms"]
    assert (alarm["axis"], alarm["parameter"], alarm["kind"]) == ("y", "coulomb", "break")
    r = c.post(f"/v1/alarms/{alarm['uid']}/ack", headers=hw)
    assert r.status_code == 200 and r.json()["status"] == "acknowledged"
    before = c.get("/v1/machines/table-1/health", headers=hw).json()
    series = c.get("/v1/machines/table-1/estimates", headers=hw,
                   params={"parameter": "coulomb_y", "max_points": 100_000}).json()
    server.kill()  # right after the acknowledged requests

    server.start()
    assert c.get("/v1/machines/table-1/health", headers=hw).json() == before
    assert c.get("/v1/machines/table-1/estimates", headers=hw, params={
        "parameter": "coulomb_y", "max_points": 100_000}).json() == series
    listed = c.get("/v1/alarms", params={"machine": "table-1"}, headers=hw).json()
    assert [a["status"] for a in listed] == ["acknowledged"]
    # a batch resent after the restart is refused (its samples are in), the next goes on
    r = c.post("/v1/machines/table-1/samples", json=bodies[cut - 1], headers=hw)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "t", 0]
    for body in bodies[cut:]:
        assert c.post("/v1/machines/table-1/samples", json=body,
                      headers=hw).status_code == 200
    after = c.get("/v1/machines/table-1/health", headers=hw).json()

    # the uninterrupted run, in this process
    ref = MachineState(config=machine_config_from_mapping(BREAK_CONFIG))
    for k, body in enumerate(bodies):
        ref.ingest_samples(np.array(body["t"]), body["axes"])
        if k == cut - 1:
            ref.monitor.acknowledge(alarm["id"], ref.t_last)
    want = ref.health({}, "table-1")
    assert json.dumps(after["health"]) == json.dumps(want["health"])
    assert json.dumps(after["alarms"]) == json.dumps(want["alarms"])
    assert after["t_last"] == samples.t[-1]
    assert after["health"]["y"]["status"] == "break"
    if server.store[0] == "--data":
        assert os.path.exists(server.data / "torquewatch.db")
    else:
        assert not server.data.exists()  # everything is in PostgreSQL
