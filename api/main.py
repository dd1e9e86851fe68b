"""The FastAPI application of the health service: ``create_app``.

``create_app(data_dir=..., database=...)`` opens (creates or upgrades) the store and
returns the app; ``torquewatch serve`` runs it under uvicorn (:mod:`api.cli_serve`),
through :func:`app_from_env` when there are several worker processes. Request bodies
over ``max_body_bytes`` (uploads: ``max_upload_bytes``) are refused with 413 before
they are read in full.
"""

from __future__ import annotations

import json
import os
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from .dashboard import router as dashboard_router
from .deps import Resources
from .jobs import JobRunner, requeue_running
from .routes import SELF_PARSED, router
from .store import Store, database_url
from .stream import BatchError, Conflict, NotFound, StreamService

#: Default limit of a JSON request body [bytes] (a 1000-sample 2-axis batch is ~100 kB).
MAX_BODY_BYTES = 8 * 1024 * 1024
#: Default limit of an uploaded recording [bytes].
MAX_UPLOAD_BYTES = 1024 * 1024 * 1024


class _TooLarge(Exception):
    pass


class BodyLimit:
    """ASGI middleware: 413 for a body over the limit (Content-Length or counted)."""

    def __init__(self, app, max_body: int, max_upload: int) -> None:  # noqa: ANN001
        self.app = app
        self.max_body = max_body
        self.max_upload = max_upload

    async def __call__(self, scope, receive, send) -> None:  # noqa: ANN001
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.max_upload if scope["path"] == "/v1/runs" else self.max_body
        length = dict(scope["headers"]).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > limit:
            await _send_413(send, limit)
            return
        seen = 0
        started = False

        async def counted():  # noqa: ANN202
            nonlocal seen
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > limit:
                    raise _TooLarge
            return msg

        async def tracked(msg) -> None:  # noqa: ANN001
            nonlocal started
            if msg["type"] == "http.response.start":
                started = True
            await send(msg)

        try:
            await self.app(scope, counted, tracked)
        except _TooLarge:
            if not started:
                await _send_413(send, limit)


async def _send_413(send, limit: int) -> None:  # noqa: ANN001
    body = json.dumps({"detail": f"request body over the limit of {limit} bytes"}).encode()
    await send({"type": "http.response.start", "status": 413,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


def create_app(
    *,
    data_dir: str | os.PathLike[str] | None = None,
    database: str | None = None,
    store: Store | None = None,
    max_body_bytes: int = MAX_BODY_BYTES,
    max_upload_bytes: int = MAX_UPLOAD_BYTES,
    run_jobs: bool = True,
    recover_jobs: bool = False,
    sqlite_synchronous: str = "full",
    ingest_concurrency: int = 1,
    overlap_commit: bool = False,
    key_ttl: float = 0.0,
) -> FastAPI:
    """The service's application.

    Parameters
    ----------
    data_dir : path, optional
        Data folder: the SQLite file ``torquewatch.db`` (unless `database`) and the
        uploads; default ``./torquewatch-data``.
    database : str, optional
        Database URL (``postgresql://user@host:port/db``); default the SQLite file.
    store : Store, optional
        An open store (tests); overrides `database`.
    max_body_bytes, max_upload_bytes : int
        413 above these [bytes].
    run_jobs : bool
        Run queued batch jobs in a thread of this process.
    recover_jobs : bool
        Queue again jobs left running (only where one process starts the service).
    sqlite_synchronous : str
        ``"full"`` or ``"normal"`` (SQLite only; see :class:`api.store.Store`).
    key_ttl : float
        Seconds a checked key's role is reused without a database read (0: every
        request reads it). ``torquewatch serve`` uses :data:`KEY_TTL`.
    ingest_concurrency : int
        Batches computed at once in this process (they hold the GIL). 1: measured with
        bench/bench_service.py (2 workers, loaded machine), health p50 / p99 6.4 / 85
        and 19.8 / 136 ms against 137.7 / 266 and 24.6 / 307 ms with 2, at the same
        ingestion rate (64 000 and 48 000 against 57 000 and 43 000 samples/s).
    overlap_commit : bool
        Give the computation slot back before a batch's commit, so that the commit's
        wait for the disk overlaps the next computation. Measured (bench_service,
        PostgreSQL with fsync=on, 2 workers, load average 6-9): 52 000 -> 102 000
        samples/s, machine health p50 / p99 16 / 75 -> 75 / 186 ms; off by default
        (the health read is the query a person waits for).

    Examples
    --------
    >>> import tempfile
    >>> from fastapi.testclient import TestClient
    >>> with TestClient(create_app(data_dir=tempfile.mkdtemp(), run_jobs=False)) as client:
    ...     client.get("/healthz").json()["status"]
    'ok'
    """
    folder = Path("torquewatch-data" if data_dir is None else data_dir).resolve()
    if store is None:
        store = Store.open(database_url(folder, database),
                           sqlite_synchronous=sqlite_synchronous)
    else:
        store.migrate()
    if recover_jobs:
        requeue_running(store)
    runner = JobRunner(store) if run_jobs else None
    res = Resources(store=store, service=StreamService(store, concurrency=ingest_concurrency,
                                                overlap_commit=overlap_commit),
                    data_dir=folder, jobs=runner, key_ttl=key_ttl)

    @asynccontextmanager
    async def lifespan(_app: FastAPI):  # noqa: ANN202
        if runner is not None:
            runner.start()
        try:
            yield
        finally:
            if runner is not None:
                runner.stop()

    app = FastAPI(
        title="torquewatch health service",
        version="1",
        description="Fault and wear health of positioning machines from adaptively "
        "estimated friction and disturbance parameters (REST API under /v1; "
        "Authorization: Bearer KEY).",
        lifespan=lifespan,
    )
    app.state.resources = res
    app.include_router(router)
    app.include_router(dashboard_router)

    @app.exception_handler(NotFound)
    async def _not_found(_request: Request, exc: NotFound) -> JSONResponse:
        return JSONResponse({"detail": exc.args[0]}, status_code=404)

    @app.exception_handler(Conflict)
    async def _conflict(_request: Request, exc: Conflict) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=409)

    @app.exception_handler(BatchError)
    async def _batch(_request: Request, exc: BatchError) -> JSONResponse:
        return JSONResponse({"detail": [{"loc": list(exc.loc), "msg": exc.msg,
                                         "type": "value_error"}]}, status_code=422)

    app.add_middleware(BodyLimit, max_body=max_body_bytes, max_upload=max_upload_bytes)
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    return app


def _openapi(app: FastAPI) -> dict[str, object]:
    """The OpenAPI document, with the schemas of the bodies the endpoints parse."""
    if app.openapi_schema is None:
        from fastapi.openapi.utils import get_openapi
        from pydantic.json_schema import models_json_schema

        doc = get_openapi(title=app.title, version=app.version,
                          description=app.description, routes=app.routes)
        _, defs = models_json_schema([(m, "validation") for m in SELF_PARSED],
                                     ref_template="#/components/schemas/{model}")
        doc.setdefault("components", {}).setdefault("schemas", {}).update(defs["$defs"])
        app.openapi_schema = doc
    return app.openapi_schema


#: Seconds a server process reuses a checked key's role (a revocation by the CLI or
#: another worker takes effect within this; through the API at once in that process).
KEY_TTL = 1.0
#: GIL switch interval of a server process [s] (Python's default 5 ms): a health read
#: waiting behind an ingestion computation gets the interpreter after at most this.
SWITCH_INTERVAL = 0.001


def app_from_env() -> FastAPI:
    """The app of one uvicorn worker process: TORQUEWATCH_DATA, TORQUEWATCH_DATABASE,
    TORQUEWATCH_MAX_BODY, TORQUEWATCH_SQLITE_SYNC (set by ``torquewatch serve``),
    TORQUEWATCH_INGEST_CONCURRENCY (default 1), TORQUEWATCH_OVERLAP_COMMIT (1: the
    next computation overlaps a batch's commit; default 0), TORQUEWATCH_KEY_TTL (default
    :data:`KEY_TTL`); sets
    the process's GIL switch interval to :data:`SWITCH_INTERVAL`."""
    import sys

    sys.setswitchinterval(SWITCH_INTERVAL)
    return create_app(
        data_dir=os.environ.get("TORQUEWATCH_DATA"),
        database=os.environ.get("TORQUEWATCH_DATABASE") or None,
        max_body_bytes=int(os.environ.get("TORQUEWATCH_MAX_BODY", MAX_BODY_BYTES)),
        sqlite_synchronous=os.environ.get("TORQUEWATCH_SQLITE_SYNC", "full"),
        ingest_concurrency=int(os.environ.get("TORQUEWATCH_INGEST_CONCURRENCY", "1")),
        overlap_commit=os.environ.get("TORQUEWATCH_OVERLAP_COMMIT", "0") == "1",
        key_ttl=float(os.environ.get("TORQUEWATCH_KEY_TTL", KEY_TTL)),
    )


__all__ = ["KEY_TTL", "MAX_BODY_BYTES", "MAX_UPLOAD_BYTES", "BodyLimit", "app_from_env",
           "create_app"]
