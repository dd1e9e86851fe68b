"""The REST endpoints under /v1 (and ``GET /healthz``, without key).

Roles: reading needs read; ingestion, acknowledgement, clearing and uploads need write;
machine registration and deletion and key management need admin. Errors: 401 / 403
(key), 404 (unknown machine, alarm, job or key), 409 (existing id, alarm not active),
413 (body over the limit), 422 (bad input, naming the field and index).
"""

from __future__ import annotations

import json
import re
import shutil
import time
import uuid
from typing import Any

import numpy as np
import sqlalchemy as sa
from fastapi import (
    APIRouter,
    Depends,
    File,
    Form,
    HTTPException,
    Query,
    Request,
    Response,
    UploadFile,
)
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ValidationError

from ._json import json_clean
from .deps import Resources, require, resources
from .keys import create_key, list_keys, revoke_key
from .machine_config import machine_config_from_mapping
from .schemas import (
    MACHINE_ID,
    Accepted,
    ClearIn,
    EstimateSeries,
    EstimatesIn,
    FleetHealth,
    Healthz,
    JobOut,
    KeyIn,
    KeyOut,
    MachineHealth,
    MachineIn,
    MachineOut,
    SamplesIn,
)
from .store import alarms, estimates, jobs, machines, now
from .stream import (
    BatchError,
    decode_estimates,
    downsample_minmax,
    initial_health,
    stream_window,
)

router = APIRouter()
v1 = APIRouter(prefix="/v1")

_read = Depends(require("read"))
_write = Depends(require("write"))
_admin = Depends(require("admin"))
_res = Depends(resources)


def unprocessable(loc: tuple, msg: str) -> HTTPException:
    """A 422 in FastAPI's validation-error shape."""
    return HTTPException(422, [{"loc": list(loc), "msg": msg, "type": "value_error"}])


@router.get("/healthz", response_model=Healthz, tags=["service"])
def healthz(res: Resources = _res) -> dict[str, object]:
    """Liveness: the service answers and its store is reachable (no key needed)."""
    return {"status": "ok", "schema_version": res.store.schema_version()}


# -- keys ---------------------------------------------------------------------------------
@v1.post("/keys", status_code=201, response_model=KeyOut, tags=["keys"])
def post_key(body: KeyIn, _: str = _admin, res: Resources = _res) -> dict:
    """Create an API key (the answer holds the key, once; it is stored hashed)."""
    try:
        name, key = create_key(res.store, body.role, body.name)
    except ValueError as exc:
        raise HTTPException(409, str(exc)) from None
    (rec,) = [k for k in list_keys(res.store) if k["name"] == name]
    return {**rec, "key": key}


@v1.get("/keys", response_model=list[KeyOut], tags=["keys"])
def get_keys(_: str = _admin, res: Resources = _res) -> list[dict]:
    """Every key's name, role, created and revoked time (never the keys)."""
    return list_keys(res.store)


@v1.delete("/keys/{name}", status_code=204, tags=["keys"])
def delete_key(name: str, _: str = _admin, res: Resources = _res) -> Response:
    """Revoke a key (it stops working at once)."""
    try:
        revoke_key(res.store, name)
    except KeyError as exc:
        raise HTTPException(404, exc.args[0]) from None
    res.key_cache.clear()
    return Response(status_code=204)


# -- machines -----------------------------------------------------------------------------
def _machine_out(row) -> dict[str, object]:  # noqa: ANN001
    return {"id": row.id, "config": json.loads(row.config), "created": row.created,
            "mode": row.mode, "t_last": row.t_last, "n_samples": int(row.n_samples),
            "labels": [] if row.labels is None else json.loads(row.labels)}


def _check_machine_id(machine: str) -> None:
    if not re.match(MACHINE_ID, machine):
        raise HTTPException(404, f"machine {machine!r} is not registered")


@v1.post("/machines", status_code=201, response_model=MachineOut, tags=["machines"])
def create_machine(body: MachineIn, _: str = _admin, res: Resources = _res) -> dict:
    """Register a machine with its machine config (409 if the id exists)."""
    try:
        config = machine_config_from_mapping(body.config, where="config")
        stream_window(config)  # what a stream cannot do is refused at registration
    except (ValueError, TypeError) as exc:
        raise unprocessable(("body", "config"), str(exc)) from None
    created = now()
    with res.store.write() as conn:
        exists = conn.execute(sa.select(machines.c.id).where(machines.c.id == body.id)).first()
        if exists is not None:
            raise HTTPException(409, f"machine {body.id!r} exists already")
        conn.execute(machines.insert().values(
            id=body.id, config=json.dumps(json_clean(body.config), allow_nan=False),
            # a version never used before, also by a deleted machine of the same id (a
            # state cached by another worker process must never match a new machine)
            created=created, mode=None, n_samples=0, version=time.time_ns(),
            health=initial_health(config)))
        row = conn.execute(sa.select(machines).where(machines.c.id == body.id)).one()
    return _machine_out(row)


@v1.get("/machines", response_model=list[MachineOut], tags=["machines"])
def list_machines(_: str = _read, res: Resources = _res) -> list[dict]:
    """Every registered machine."""
    with res.store.read() as conn:
        rows = conn.execute(sa.select(machines).order_by(machines.c.id)).all()
    return [_machine_out(r) for r in rows]


@v1.get("/machines/{machine}", response_model=MachineOut, tags=["machines"])
def get_machine(machine: str, _: str = _read, res: Resources = _res) -> dict:
    """One machine."""
    with res.store.read() as conn:
        row = conn.execute(sa.select(machines).where(machines.c.id == machine)).first()
    if row is None:
        raise HTTPException(404, f"machine {machine!r} is not registered")
    return _machine_out(row)


@v1.delete("/machines/{machine}", status_code=204, tags=["machines"])
def delete_machine(machine: str, _: str = _admin, res: Resources = _res) -> Response:
    """Delete a machine with its estimates and alarms."""
    with res.store.write() as conn:
        conn.execute(estimates.delete().where(estimates.c.machine == machine))
        conn.execute(alarms.delete().where(alarms.c.machine == machine))
        n = conn.execute(machines.delete().where(machines.c.id == machine)).rowcount
    res.service.forget(machine)
    if n == 0:
        raise HTTPException(404, f"machine {machine!r} is not registered")
    return Response(status_code=204)


# -- ingestion ----------------------------------------------------------------------------
def _ingest(res: Resources, machine: str, fn) -> dict:  # noqa: ANN001
    _check_machine_id(machine)
    try:
        return fn()
    except BatchError as exc:
        raise unprocessable(exc.loc, exc.msg) from None
    except (ArithmeticError, np.linalg.LinAlgError) as exc:
        raise unprocessable(("body",), f"the batch cannot be processed: {exc}") from None


def _json_body(model: type[BaseModel]) -> dict[str, object]:
    """OpenAPI of a JSON request body that the endpoint parses itself (see _parse)."""
    return {"requestBody": {"required": True, "content": {"application/json": {
        "schema": {"$ref": f"#/components/schemas/{model.__name__}"}}}}}


#: Bodies parsed by the endpoints themselves (their schemas go into the OpenAPI
#: components, see api.main).
SELF_PARSED: tuple[type[BaseModel], ...] = (SamplesIn, EstimatesIn)


async def _parse(request: Request, model: type[BaseModel]) -> BaseModel:
    """The body validated by pydantic's own JSON parser: on a 1000-sample 2-axis batch
    0.6 ms against 4.2 ms for json.loads and validation (measured), the largest cost of
    an ingestion request. Errors: 422 in FastAPI's shape (loc from "body")."""
    raw = await request.body()
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        detail = [{"loc": ["body", *e["loc"]], "msg": e["msg"], "type": e["type"]}
                  for e in exc.errors(include_url=False)]
        raise HTTPException(422, detail) from None


@v1.post("/machines/{machine}/samples", response_model=Accepted, tags=["ingestion"],
         openapi_extra=_json_body(SamplesIn))
async def post_samples(machine: str, request: Request, _: str = _write,
                       res: Resources = _res) -> dict:
    """Samples t, q, f per axis, in time order: identified and monitored incrementally."""
    body = await _parse(request, SamplesIn)
    t = np.asarray(body.t, dtype=np.float64)
    axes = {a: {"q": ax.q, "f": ax.f, "v": ax.v, "q_ref": ax.q_ref}
            for a, ax in body.axes.items()}
    return await run_in_threadpool(
        _ingest, res, machine, lambda: res.service.ingest_samples(machine, t, axes))


@v1.post("/machines/{machine}/estimates", response_model=Accepted, tags=["ingestion"],
         openapi_extra=_json_body(EstimatesIn))
async def post_estimates(machine: str, request: Request, _: str = _write,
                         res: Resources = _res) -> dict:
    """Estimates theta_hat (with variance, excitation) from a drive's adaptive loop."""
    body = await _parse(request, EstimatesIn)
    t = np.asarray(body.t, dtype=np.float64)
    return await run_in_threadpool(_ingest, res, machine, lambda: res.service.ingest_estimates(
        machine, t, body.estimates, body.variance, body.excitation))


# -- health -------------------------------------------------------------------------------
@v1.get("/machines/{machine}/health", response_model=MachineHealth, tags=["health"])
async def machine_health(machine: str, _: str = _read, res: Resources = _res) -> Response:
    """Health per axis and open alarms (the objects of ``torquewatch analyze --json``)."""
    with res.store.read() as conn:
        row = conn.execute(sa.select(machines.c.health, machines.c.t_last).where(
            machines.c.id == machine)).first()
    if row is None:
        raise HTTPException(404, f"machine {machine!r} is not registered")
    head = json.dumps({"machine": machine, "t_last": row.t_last}, allow_nan=False,
                      separators=(",", ":"))
    return Response(head[:-1] + "," + row.health[1:], media_type="application/json")


@v1.get("/health", response_model=FleetHealth, tags=["health"])
async def fleet_health(_: str = _read, res: Resources = _res) -> dict:
    """The fleet at a glance: one entry per machine and axis."""
    with res.store.read() as conn:
        rows = conn.execute(sa.select(machines.c.id, machines.c.health, machines.c.t_last)
                            .order_by(machines.c.id)).all()
    entries = []
    for r in rows:
        doc = json.loads(r.health)
        for axis, h in doc["health"].items():
            entries.append({"machine": r.id, "axis": axis, "status": h.get("status"),
                            "t_last": r.t_last, "open_alarms": h.get("open_alarms", []),
                            "stale": bool(h.get("stale", False)),
                            "t_trusted": h.get("t_trusted"),
                            "baseline_needed": h.get("baseline_needed"),
                            "reason": h.get("reason")})
    return {"machines": len(rows), "entries": entries}


# -- alarms -------------------------------------------------------------------------------
def _alarm_out(row) -> dict[str, Any]:  # noqa: ANN001
    doc = json.loads(row.doc)
    doc["status"] = row.status
    return doc


@v1.get("/alarms", response_model=list[dict[str, Any]], tags=["alarms"])
def list_alarms(machine: str | None = None, axis: str | None = None,
                status: str | None = Query(None, pattern="^(open|acknowledged|cleared|active)$"),
                since: float | None = Query(None, description="detected at or after [s]",
                                            allow_inf_nan=False),
                _: str = _read, res: Resources = _res) -> list[dict]:
    """Alarms, filtered; ``status=active`` means open or acknowledged."""
    q = sa.select(alarms)
    if machine is not None:
        q = q.where(alarms.c.machine == machine)
    if axis is not None:
        q = q.where(alarms.c.axis == axis)
    if status == "active":
        q = q.where(alarms.c.status.in_(("open", "acknowledged")))
    elif status is not None:
        q = q.where(alarms.c.status == status)
    if since is not None:
        q = q.where(alarms.c.detected_at >= since)
    with res.store.read() as conn:
        rows = conn.execute(q.order_by(alarms.c.machine, alarms.c.detected_at)).all()
    return [_alarm_out(r) for r in rows]


@v1.get("/alarms/{uid}", response_model=dict[str, Any], tags=["alarms"])
def get_alarm(uid: str, _: str = _read, res: Resources = _res) -> dict:
    """One alarm (id ``<machine>:<alarm id>``)."""
    with res.store.read() as conn:
        row = conn.execute(sa.select(alarms).where(alarms.c.uid == uid)).first()
    if row is None:
        raise HTTPException(404, f"alarm {uid!r} does not exist")
    return _alarm_out(row)


@v1.post("/alarms/{uid}/ack", response_model=dict[str, Any], tags=["alarms"])
def ack_alarm(uid: str, _: str = _write, res: Resources = _res) -> dict:
    """Acknowledge an active alarm (it stays active and is still updated)."""
    return res.service.acknowledge(uid)


@v1.post("/alarms/{uid}/clear", response_model=dict[str, Any], tags=["alarms"])
def clear_alarm(uid: str, body: ClearIn, _: str = _write, res: Resources = _res) -> dict:
    """Clear an active alarm by hand, with the reason; the axis no longer counts it."""
    return res.service.clear(uid, body.reason)


# -- estimates series ---------------------------------------------------------------------
@v1.get("/machines/{machine}/estimates", response_model=EstimateSeries, tags=["estimates"])
def estimate_series(
    machine: str,
    parameter: str = Query(..., description="label, e.g. coulomb_x"),
    since: float | None = Query(None, allow_inf_nan=False, description="[s]"),
    until: float | None = Query(None, allow_inf_nan=False, description="[s]"),
    max_points: int = Query(1000, ge=2, le=100_000),
    _: str = _read, res: Resources = _res,
) -> dict:
    """A parameter's estimates in [since, until], min/max-downsampled to max_points."""
    with res.store.read() as conn:
        row = conn.execute(sa.select(machines.c.labels, machines.c.units).where(
            machines.c.id == machine)).first()
        if row is None:
            raise HTTPException(404, f"machine {machine!r} is not registered")
        labels = [] if row.labels is None else json.loads(row.labels)
        units = [] if row.units is None else json.loads(row.units)
        if parameter not in labels:
            raise unprocessable(("query", "parameter"),
                                f"unknown parameter {parameter!r}; this machine has {labels}")
        q = sa.select(estimates.c.data).where(estimates.c.machine == machine)
        if since is not None:
            q = q.where(estimates.c.t >= since)
        if until is not None:
            q = q.where(estimates.c.t <= until)
        blobs = conn.execute(q.order_by(estimates.c.t)).scalars().all()
    j = labels.index(parameter)
    d = decode_estimates(blobs, len(labels))
    t = 0.5 * (d["t_start"] + d["t_end"])
    y = d["theta"][:, j]
    idx = downsample_minmax(t, y, max_points)
    return {"machine": machine, "parameter": parameter,
            "unit": units[j] if j < len(units) else None, "n_total": int(t.size),
            "method": "none" if idx.size == t.size else "minmax",
            "t": t[idx].tolist(), "value": json_clean(y[idx]),
            "std": json_clean(d["std"][idx, j]), "excitation": json_clean(d["excitation"][idx, j])}


# -- runs (batch analysis jobs) -----------------------------------------------------------
def _job_out(row) -> dict[str, Any]:  # noqa: ANN001
    return {"id": row.id, "machine": row.machine, "status": row.status,
            "progress": row.progress, "filename": row.filename, "created": row.created,
            "updated": row.updated, "error": row.error,
            "result": None if row.result is None else json.loads(row.result)}


_SAFE = re.compile(r"[^A-Za-z0-9_.-]")


@v1.post("/runs", status_code=202, response_model=JobOut, tags=["runs"])
def upload_run(machine: str = Form(..., description="machine id"),
               file: UploadFile = File(..., description="recording, CSV or Parquet"),  # noqa: B008
               _: str = _write, res: Resources = _res) -> dict:
    """Upload a recording: analyzed as ``torquewatch analyze`` with the machine's config."""
    with res.store.read() as conn:
        if conn.execute(sa.select(machines.c.id).where(machines.c.id == machine)).first() is None:
            raise HTTPException(404, f"machine {machine!r} is not registered")
    job = uuid.uuid4().hex
    name = _SAFE.sub("_", (file.filename or "recording").rsplit("/", 1)[-1])[-128:] or "rec"
    folder = res.data_dir / "uploads" / job
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    with open(path, "wb") as out:
        shutil.copyfileobj(file.file, out, 1 << 20)
    t = now()
    with res.store.write() as conn:
        conn.execute(jobs.insert().values(id=job, machine=machine, status="queued",
                                          progress=0.0, filename=name, path=str(path),
                                          created=t, updated=t))
        row = conn.execute(sa.select(jobs).where(jobs.c.id == job)).one()
    if res.jobs is not None:
        res.jobs.wake()
    return _job_out(row)


@v1.get("/runs/{job}", response_model=JobOut, tags=["runs"])
def get_run(job: str, _: str = _read, res: Resources = _res) -> dict:
    """Status, progress and, when done, the ``analyze --json`` document."""
    with res.store.read() as conn:
        row = conn.execute(sa.select(jobs).where(jobs.c.id == job)).first()
    if row is None:
        raise HTTPException(404, f"job {job!r} does not exist")
    return _job_out(row)


router.include_router(v1)

__all__ = ["SELF_PARSED", "router", "unprocessable"]
