"""Property tests over the whole OpenAPI schema (schemathesis): no input gives a 5xx.

Every operation is called with generated inputs (valid and invalid per the schema) and
an admin key, against a store holding a registered samples machine, an estimates
machine with an open alarm, and a job; the check is that the service never answers
with a server error (5xx), whatever the input.
"""

from __future__ import annotations

import os
import tempfile
import zlib

import numpy as np
import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings

from api.keys import create_key
from api.main import create_app
from tests._service_data import STEP_CONFIG, step_estimates

_DIR = tempfile.mkdtemp(prefix="tw-schemathesis-")
APP = create_app(data_dir=_DIR, run_jobs=False, max_body_bytes=1_000_000)
KEY = create_key(APP.state.resources.store, "admin", "fuzz")[1]
AUTH = {"Authorization": f"Bearer {KEY}"}


def _seed() -> dict[str, list[str]]:
    with TestClient(APP) as c:
        c.post("/v1/machines", json={"id": "table-1", "config": {"model": {"axes": ["x"]}}},
               headers=AUTH)
        t = np.arange(3000) * 0.001
        q = 0.1 * np.sin(2 * np.pi * t)
        c.post("/v1/machines/table-1/samples", headers=AUTH,
               json={"t": t.tolist(), "axes": {"x": {"q": q.tolist(), "f": q.tolist()}}})
        c.post("/v1/machines", json={"id": "drive-1", "config": STEP_CONFIG}, headers=AUTH)
        t, est = step_estimates(duration=180.0, t_step=120.0)
        c.post("/v1/machines/drive-1/estimates", headers=AUTH, json={
            "t": t.tolist(), "estimates": {k: v.tolist() for k, v in est.items()}})
        job = c.post("/v1/runs", data={"machine": "drive-1"}, headers=AUTH,
                     files={"file": ("r.csv", b"t,q_x,f_x\n0,0,0\n", "text/csv")}).json()["id"]
        (alarm,) = c.get("/v1/alarms", headers=AUTH).json()
    return {"machine": ["table-1", "drive-1"], "uid": [alarm["uid"]], "job": [job]}


EXISTING = _seed()
#: Examples per operation (TW_FUZZ_EXAMPLES=150: the longer run of the README).
EXAMPLES = int(os.environ.get("TW_FUZZ_EXAMPLES", "15"))
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)
# valid and invalid inputs (per the schema)
schema.config.generation.update(modes=list(schemathesis.GenerationMode))


@pytest.mark.slow
@schema.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
def test_no_input_gives_a_server_error(case) -> None:
    # two cases in three address a seeded machine, alarm or job (random ids are 404s)
    pick = zlib.crc32(repr((case.body, case.query, case.path_parameters)).encode()) % 3
    if case.path_parameters and pick and case.method.upper() != "DELETE":
        for name, ids in EXISTING.items():
            if name in case.path_parameters:
                case.path_parameters[name] = ids[pick % len(ids)]
    response = case.call(headers=AUTH)
    assert response.status_code < 500, (case.method, case.path, response.text[:500])
