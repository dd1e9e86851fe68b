"""API keys (api.keys) and the ``torquewatch keys`` subcommand."""

from __future__ import annotations

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient

from api.cli import main
from api.keys import ROLES, create_key, hash_key, list_keys, lookup_key, revoke_key, role_allows
from api.main import create_app
from api.store import Store, api_keys, database_url


def test_roles_are_ordered() -> None:
    assert ROLES == ("read", "write", "admin")
    allowed = {(r, n) for r in ROLES for n in ROLES if role_allows(r, n)}
    assert allowed == {("read", "read"), ("write", "read"), ("write", "write"),
                       ("admin", "read"), ("admin", "write"), ("admin", "admin")}


def test_keys_are_stored_hashed_and_revocable(tmp_path) -> None:
    store = Store.open(database_url(tmp_path))
    name, key = create_key(store, "write", "ingest")
    assert name == "ingest" and key.startswith("tw_") and len(key) >= 40
    with store.read() as conn:
        stored = conn.execute(sa.select(api_keys)).one()
    assert stored.hash == hash_key(key) and key not in tuple(str(x) for x in stored)
    assert lookup_key(store, key) == "write"
    assert lookup_key(store, key[:-1]) is None
    with pytest.raises(ValueError, match="exists already"):
        create_key(store, "read", "ingest")
    with pytest.raises(ValueError, match="role must be one of"):
        create_key(store, "root")
    revoke_key(store, "ingest")
    assert lookup_key(store, key) is None
    with pytest.raises(KeyError):
        revoke_key(store, "ingest")
    assert [(k["name"], k["role"], k["revoked"] is not None) for k in list_keys(store)] == [
        ("ingest", "write", True)]


@pytest.mark.slow
def test_keys_cli_prints_the_key_alone_once(tmp_path, capsys) -> None:
    data = str(tmp_path)
    assert main(["keys", "create", "--role", "admin", "--name", "ops", "--data", data]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    key = out.strip()
    assert key.startswith("tw_") and " " not in key
    assert main(["keys", "create", "--role", "read", "--data", data]) == 0
    reader = capsys.readouterr().out.strip()
    assert main(["keys", "list", "--data", data]) == 0
    listing = capsys.readouterr().out
    assert "ops\tadmin" in listing and "read-" in listing and key not in listing
    app = create_app(data_dir=data, run_jobs=False)
    with TestClient(app) as client:
        h = {"Authorization": f"Bearer {key}"}
        assert client.post("/v1/machines", json={"id": "m"}, headers=h).status_code == 201
        hr = {"Authorization": f"Bearer {reader}"}
        assert client.get("/v1/machines", headers=hr).status_code == 200
        assert client.post("/v1/machines", json={"id": "n"}, headers=hr).status_code == 403
        assert main(["keys", "revoke", "ops", "--data", data]) == 0
        assert client.get("/v1/machines", headers=h).status_code == 401
    assert main(["keys", "revoke", "ops", "--data", data]) == 2
    assert "no active key named 'ops'" in capsys.readouterr().err
    assert main(["keys", "create", "--role", "read", "--name", "bad name", "--data", data]) == 2


def test_key_management_endpoints_need_admin(tmp_path) -> None:
    app = create_app(data_dir=tmp_path, run_jobs=False)
    _, admin = create_key(app.state.resources.store, "admin", "root")
    ha = {"Authorization": f"Bearer {admin}"}
    with TestClient(app) as client:
        r = client.post("/v1/keys", json={"role": "write", "name": "ingest"}, headers=ha)
        assert r.status_code == 201 and r.json()["role"] == "write"
        hw = {"Authorization": f"Bearer {r.json()['key']}"}
        assert client.get("/v1/machines", headers=hw).status_code == 200
        assert client.get("/v1/keys", headers=hw).status_code == 403
        assert client.post("/v1/keys", json={"role": "admin"}, headers=hw).status_code == 403
        listed = client.get("/v1/keys", headers=ha).json()
        assert [(k["name"], k["role"], k["key"]) for k in listed] == [
            ("root", "admin", None), ("ingest", "write", None)]
        assert client.post("/v1/keys", json={"role": "read", "name": "ingest"},
                           headers=ha).status_code == 409
        assert client.post("/v1/keys", json={"role": "root"}, headers=ha).status_code == 422
        assert client.delete("/v1/keys/ingest", headers=ha).status_code == 204
        assert client.get("/v1/machines", headers=hw).status_code == 401
        assert client.delete("/v1/keys/ingest", headers=ha).status_code == 404


def test_a_cached_key_stops_working_within_its_ttl(tmp_path) -> None:
    import time

    app = create_app(data_dir=tmp_path, run_jobs=False, key_ttl=0.5)
    store = app.state.resources.store
    _, key = create_key(store, "read", "r")
    h = {"Authorization": f"Bearer {key}"}
    with TestClient(app) as client:
        assert client.get("/v1/machines", headers=h).status_code == 200
        revoke_key(store, "r")  # as the CLI or another worker does: not seen at once
        assert client.get("/v1/machines", headers=h).status_code == 200
        time.sleep(0.6)
        assert client.get("/v1/machines", headers=h).status_code == 401


def test_serve_gives_workers_a_generous_healthcheck_timeout(tmp_path, monkeypatch) -> None:
    """A spawned worker re-imports the app; under load that exceeds uvicorn's 5-s ping."""
    import uvicorn

    calls = []

    def fake_run(app, *, timeout_worker_healthcheck=5, **kw) -> None:  # uvicorn >= 0.32
        calls.append((app, {**kw, "timeout_worker_healthcheck": timeout_worker_healthcheck}))

    monkeypatch.setattr(uvicorn, "run", fake_run)
    for name in ("TORQUEWATCH_DATA", "TORQUEWATCH_DATABASE", "TORQUEWATCH_MAX_BODY",
                 "TORQUEWATCH_SQLITE_SYNC"):
        monkeypatch.delenv(name, raising=False)
    assert main(["serve", "--data", str(tmp_path), "--port", "8765", "--workers", "2"]) == 0
    (app, kw), = calls
    assert app == "api.main:app_from_env" and kw["factory"] is True
    assert kw["workers"] == 2 and kw["port"] == 8765 and kw["host"] == "127.0.0.1"
    assert kw["timeout_worker_healthcheck"] == 60
    assert (tmp_path / "torquewatch.db").exists()
    calls.clear()  # an older uvicorn without the option gets none
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: calls.append((app, kw)))
    assert main(["serve", "--data", str(tmp_path)]) == 0
    assert "timeout_worker_healthcheck" not in calls[0][1]
