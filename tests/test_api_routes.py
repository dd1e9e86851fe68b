"""The REST endpoints with FastAPI's TestClient (api.routes, api.main, api.deps)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient

from api.keys import create_key
from api.main import create_app
from api.store import estimates, machines
from tests._service_data import (
    STEP_CONFIG,
    step_estimates,
    synthetic_recording,
)


def _keys(app) -> dict[str, dict[str, str]]:
    store = app.state.resources.store
    return {role: {"Authorization": f"Bearer {create_key(store, role)[1]}"}
            for role in ("read", "write", "admin")}


@pytest.fixture
def env(tmp_path):
    app = create_app(data_dir=tmp_path, run_jobs=False, max_body_bytes=200_000)
    keys = _keys(app)
    with TestClient(app) as client:
        yield client, keys, app


def _feed_step(client, h, machine: str = "drive-1") -> None:
    assert client.post("/v1/machines", json={"id": machine, "config": STEP_CONFIG},
                       headers=h["admin"]).status_code == 201
    t, est = step_estimates()
    var = {"coulomb_x": np.full(t.size, 0.05 ** 2), "viscous_x": np.full(t.size, 0.2 ** 2)}
    for k in range(0, t.size, 400):
        sl = slice(k, k + 400)
        r = client.post(f"/v1/machines/{machine}/estimates", headers=h["write"], json={
            "t": t[sl].tolist(), "estimates": {p: v[sl].tolist() for p, v in est.items()},
            "variance": {p: v[sl].tolist() for p, v in var.items()}})
        assert r.status_code == 200, r.text
        assert r.json() == {"accepted": t[sl].size, "t_last": float(t[sl][-1])}


def test_keys_and_roles(env) -> None:
    client, h, _ = env
    assert client.get("/healthz").json() == {"status": "ok", "schema_version": 1}
    assert client.get("/v1/machines").status_code == 401
    assert client.get("/v1/machines", headers={"Authorization": "Bearer nope"}).status_code == 401
    assert client.get("/v1/machines", headers=h["read"]).json() == []
    body = {"id": "m1", "config": {}}
    assert client.post("/v1/machines", json=body, headers=h["read"]).status_code == 403
    assert client.post("/v1/machines", json=body, headers=h["write"]).status_code == 403
    assert client.post("/v1/machines", json=body, headers=h["admin"]).status_code == 201
    samples = {"t": [0.0, 0.001], "axes": {"x": {"q": [0, 0], "f": [0, 0]}}}
    assert client.post("/v1/machines/m1/samples", json=samples,
                       headers=h["read"]).status_code == 403
    assert client.post("/v1/machines/m1/samples", json=samples,
                       headers=h["admin"]).status_code == 200  # admin includes write


def test_machines_crud(env) -> None:
    client, h, _ = env
    cfg = {"identification": {"window": 2.0}, "model": {"axes": ["x", "y"]}}
    r = client.post("/v1/machines", json={"id": "table-1", "config": cfg}, headers=h["admin"])
    assert r.status_code == 201
    assert r.json()["config"] == cfg and r.json()["n_samples"] == 0
    r = client.post("/v1/machines", json={"id": "table-1", "config": {}}, headers=h["admin"])
    assert r.status_code == 409
    assert [m["id"] for m in client.get("/v1/machines", headers=h["read"]).json()] == ["table-1"]
    assert client.get("/v1/machines/table-1", headers=h["read"]).json()["config"] == cfg
    assert client.get("/v1/machines/nope", headers=h["read"]).status_code == 404
    health = client.get("/v1/machines/table-1/health", headers=h["read"]).json()
    assert health["machine"] == "table-1" and health["t_last"] is None
    assert {a: v["status"] for a, v in health["health"].items()} == {
        "x": "not_enough_baseline", "y": "not_enough_baseline"}
    fleet = client.get("/v1/health", headers=h["read"]).json()
    need = health["health"]["x"]["baseline_needed"]
    assert need > 0
    assert fleet == {"machines": 1, "entries": [
        {"machine": "table-1", "axis": a, "status": "not_enough_baseline", "t_last": None,
         "open_alarms": [], "stale": False, "t_trusted": None, "baseline_needed": need,
         "reason": "no samples yet"} for a in ("x", "y")]}
    r = client.post("/v1/machines", json={"id": "bad", "config": {"identification": {
        "window": -1.0}}}, headers=h["admin"])
    assert r.status_code == 422 and "window" in r.json()["detail"][0]["msg"]
    r = client.post("/v1/machines", json={"id": "has space", "config": {}}, headers=h["admin"])
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "id"]
    assert client.delete("/v1/machines/table-1", headers=h["write"]).status_code == 403
    assert client.delete("/v1/machines/table-1", headers=h["admin"]).status_code == 204
    assert client.get("/v1/machines/table-1", headers=h["read"]).status_code == 404
    assert client.delete("/v1/machines/table-1", headers=h["admin"]).status_code == 404


def _raw(client, path, headers, text: str):
    return client.post(path, content=text, headers={**headers,
                                                    "Content-Type": "application/json"})


def test_bad_batches_are_422_naming_field_and_index_and_write_nothing(env) -> None:
    client, h, app = env
    client.post("/v1/machines", json={"id": "m", "config": {"model": {"axes": ["x", "y"]}}},
                headers=h["admin"])
    t = (np.arange(200) * 0.001).tolist()
    ax = {"q": [0.0] * 200, "f": [0.0] * 200}
    ok = {"t": t, "axes": {"x": ax, "y": ax}}
    url = "/v1/machines/m/samples"
    assert client.post(url, json=ok, headers=h["write"]).json() == {"accepted": 200,
                                                                    "t_last": t[-1]}
    store = app.state.resources.store

    def snapshot():
        with store.read() as conn:
            row = conn.execute(sa.select(machines.c.version, machines.c.n_samples,
                                         machines.c.stream_state)).one()
            n = conn.execute(sa.select(sa.func.count()).select_from(estimates)).scalar()
        return tuple(row), n

    before = snapshot()
    t2 = [x + 0.2 for x in t]

    def loc(body=None, text=None):
        r = (client.post(url, json=body, headers=h["write"]) if text is None
             else _raw(client, url, h["write"], text))
        assert r.status_code == 422, r.text
        return r.json()["detail"][0]["loc"]

    nan_q = json.dumps({"t": t2, "axes": {"x": ax, "y": ax}}).replace(
        '"q": [0.0, 0.0, 0.0', '"q": [0.0, 0.0, NaN', 1)
    assert loc(text=nan_q) == ["body", "axes", "x", "q", 2]
    inf_t = json.dumps({"t": t2, "axes": {"x": ax, "y": ax}}).replace(
        json.dumps(t2[:4])[:-1], json.dumps(t2[:3])[:-1] + ", Infinity", 1)
    assert loc(text=inf_t) == ["body", "t", 3]
    assert loc({"t": t2, "axes": {"x": {**ax, "f": ax["f"][:-1]}, "y": ax}}) == [
        "body", "axes", "x", "f"]
    assert loc({"t": t2[:5] + t2[4:5] + t2[6:], "axes": {"x": ax, "y": ax}}) == ["body", "t", 5]
    assert loc({"t": t, "axes": {"x": ax, "y": ax}}) == ["body", "t", 0]  # not after t_last
    assert loc({"t": t2, "axes": {"x": ax, "y": ax, "z": ax}}) == ["body", "axes", "z"]
    assert loc({"t": t2, "axes": {"x": {**ax, "w": [1.0]}, "y": ax}}) == [
        "body", "axes", "x", "w"]
    assert loc({"t": t2, "axes": {"x": ax, "y": ax}, "extra": 1}) == ["body", "extra"]
    assert loc({"axes": {"x": ax, "y": ax}}) == ["body", "t"]
    assert loc(text="{not json") == ["body"]
    assert snapshot() == before
    assert client.post("/v1/machines/nope/samples", json=ok,
                       headers=h["write"]).status_code == 404
    big = {"t": list(range(50_000)), "axes": {}}  # ~340 kB
    r = client.post(url, json=big, headers=h["write"])
    assert r.status_code == 413 and "200000" in r.json()["detail"]


@pytest.mark.slow
def test_alarm_lifecycle_ack_and_clear(env) -> None:
    client, h, _ = env
    _feed_step(client, h)
    health = client.get("/v1/machines/drive-1/health", headers=h["read"]).json()
    assert health["health"]["x"]["status"] == "break" and health["t_last"] == pytest.approx(239.9)
    (alarm,) = health["alarms"]
    assert (alarm["parameter"], alarm["kind"], alarm["status"]) == ("coulomb", "break", "open")
    assert 149.0 <= alarm["onset"] <= 151.0 and alarm["part"]
    uid = alarm["uid"]
    assert uid == "drive-1:" + alarm["id"]
    listed = client.get("/v1/alarms", params={"machine": "drive-1", "status": "open"},
                        headers=h["read"]).json()
    assert [a["uid"] for a in listed] == [uid]
    assert client.get("/v1/alarms", params={"since": 1e6}, headers=h["read"]).json() == []
    assert client.post(f"/v1/alarms/{uid}/ack", headers=h["read"]).status_code == 403
    r = client.post(f"/v1/alarms/{uid}/ack", headers=h["write"])
    assert r.status_code == 200 and r.json()["status"] == "acknowledged"
    assert r.json()["acknowledged_at"] == pytest.approx(239.9)
    health = client.get("/v1/machines/drive-1/health", headers=h["read"]).json()
    assert health["health"]["x"]["status"] == "break"
    assert health["alarms"][0]["status"] == "acknowledged"
    assert client.post(f"/v1/alarms/{uid}/clear", json={}, headers=h["write"]).status_code == 422
    r = client.post(f"/v1/alarms/{uid}/clear", json={"reason": "carriage replaced"},
                    headers=h["write"])
    assert r.status_code == 200 and r.json()["status"] == "cleared"
    assert r.json()["cleared_reason"] == "carriage replaced"
    health = client.get("/v1/machines/drive-1/health", headers=h["read"]).json()
    assert health["health"]["x"]["status"] == "healthy" and health["alarms"] == []
    assert client.get(f"/v1/alarms/{uid}", headers=h["read"]).json()["status"] == "cleared"
    assert client.post(f"/v1/alarms/{uid}/ack", headers=h["write"]).status_code == 409
    assert client.post("/v1/alarms/drive-1:nope/ack", headers=h["write"]).status_code == 404
    assert client.post("/v1/alarms/nope/clear", json={"reason": "x"},
                       headers=h["write"]).status_code == 404
    fleet = client.get("/v1/health", headers=h["read"]).json()
    assert fleet["machines"] == 1
    x = health["health"]["x"]
    assert x["t_trusted"] == pytest.approx(239.9) and x["stale"] is False
    assert fleet["entries"] == [{"machine": "drive-1", "axis": "x", "status": "healthy",
                                 "t_last": pytest.approx(239.9), "open_alarms": [],
                                 "stale": False, "t_trusted": x["t_trusted"],
                                 "baseline_needed": x["baseline_needed"],
                                 "reason": x.get("reason")}]


@pytest.mark.slow
def test_estimate_series_is_downsampled_on_the_server(env) -> None:
    client, h, _ = env
    _feed_step(client, h)
    url = "/v1/machines/drive-1/estimates"
    full = client.get(url, params={"parameter": "coulomb_x", "max_points": 100_000},
                      headers=h["read"]).json()
    assert full["n_total"] == 2400 and full["method"] == "none" and len(full["t"]) == 2400
    t, est = step_estimates()
    np.testing.assert_array_equal(full["value"], est["coulomb_x"])
    np.testing.assert_allclose(full["std"], 0.05)
    small = client.get(url, params={"parameter": "coulomb_x", "max_points": 100},
                       headers=h["read"]).json()
    assert small["method"] == "minmax" and len(small["t"]) <= 100
    assert max(small["value"]) == est["coulomb_x"].max()
    assert min(small["value"]) == est["coulomb_x"].min()
    part = client.get(url, params={"parameter": "viscous_x", "since": 10.0, "until": 20.0},
                      headers=h["read"]).json()
    assert part["n_total"] == 101 and part["t"][0] == pytest.approx(10.0)
    r = client.get(url, params={"parameter": "nope"}, headers=h["read"])
    assert r.status_code == 422 and "coulomb_x" in r.json()["detail"][0]["msg"]
    assert client.get(url, params={"parameter": "coulomb_x", "max_points": 1},
                      headers=h["read"]).status_code == 422
    assert client.get("/v1/machines/nope/estimates", params={"parameter": "coulomb_x"},
                      headers=h["read"]).status_code == 404


def _wait_job(client, h, job: str, timeout: float = 60.0) -> dict:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        doc = client.get(f"/v1/runs/{job}", headers=h["read"]).json()
        if doc["status"] in ("done", "failed"):
            return doc
        time.sleep(0.1)
    raise AssertionError(f"job {job} did not finish: {doc}")


@pytest.mark.slow
def test_runs_upload_is_analyze_and_survives_a_restart(tmp_path) -> None:
    from api.analysis import analyze
    from api.machine_config import machine_config_from_mapping

    rec = synthetic_recording(tmp_path / "run.csv", duration=30.0)
    config = {"identification": {"window": 1.0}}
    data = tmp_path / "data"
    # a server that does not run jobs accepts the upload, then stops
    app = create_app(data_dir=data, run_jobs=False)
    h = _keys(app)
    with TestClient(app) as client:
        client.post("/v1/machines", json={"id": "axis-1", "config": config}, headers=h["admin"])
        with open(rec, "rb") as fh:
            r = client.post("/v1/runs", data={"machine": "axis-1"},
                            files={"file": ("run.csv", fh, "text/csv")}, headers=h["write"])
        assert r.status_code == 202 and r.json()["status"] == "queued"
        job = r.json()["id"]
        r = client.post("/v1/runs", data={"machine": "nope"},
                        files={"file": ("run.csv", b"t,q_x\n", "text/csv")}, headers=h["write"])
        assert r.status_code == 404
        assert client.get("/v1/runs/nope", headers=h["read"]).status_code == 404
    app.state.resources.store.dispose()
    # the next server runs it
    app = create_app(data_dir=data, recover_jobs=True)
    with TestClient(app) as client:
        doc = _wait_job(client, h, job)
        assert doc["status"] == "done" and doc["progress"] == 1.0, doc["error"]
        want = analyze([rec], machine_config=machine_config_from_mapping(config), workers=1)
        want_doc = json.loads(json.dumps(want.to_json_dict(), default=str))
        assert doc["result"]["health"] == want_doc["health"]
        assert doc["result"]["alarms"] == want_doc["alarms"]
        assert doc["result"]["runs"][0]["theta"] == want_doc["runs"][0]["theta"]
        # a recording that does not parse: the job fails with the reader's message
        r = client.post("/v1/runs", data={"machine": "axis-1"}, headers=h["write"],
                        files={"file": ("broken.csv", b"t,q_x,f_x\n0,1,2\n0.001,abc,3\n",
                                        "text/csv")})
        doc = _wait_job(client, h, r.json()["id"])
        assert doc["status"] == "failed" and "broken.csv" in doc["error"]
        assert doc["result"] is None


def test_upload_over_its_limit_is_413(tmp_path) -> None:
    app = create_app(data_dir=tmp_path, run_jobs=False, max_upload_bytes=5_000)
    h = _keys(app)
    with TestClient(app) as client:
        client.post("/v1/machines", json={"id": "m", "config": {}}, headers=h["admin"])
        r = client.post("/v1/runs", data={"machine": "m"}, headers=h["write"],
                        files={"file": ("big.csv", b"t,q_x,f_x\n" + b"0,0,0\n" * 2000)})
        assert r.status_code == 413 and "5000" in r.json()["detail"]
        assert list(tmp_path.glob("uploads/*/*")) == []  # nothing written
        r = client.post("/v1/runs", data={"machine": "m"}, headers=h["write"],
                        files={"file": ("small.csv", b"t,q_x,f_x\n0,0,0\n")})
        assert r.status_code == 202
