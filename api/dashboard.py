"""The dashboard: ``GET /`` serves a static page that reads the REST API in the browser.

No build step and no network at run time: ``api/static/`` holds ``index.html``,
``app.js`` (plain JavaScript; the charts are SVG drawn by it, no charting library) and
``style.css``, shipped with the package. The page asks for an API key, keeps it in the
browser tab's session storage and sends it as ``Authorization: Bearer KEY`` to the
``/v1`` endpoints; the page and its files themselves carry no data and need no key (a
browser cannot send a bearer header when it navigates).

The files are served from a fixed list (no path from the request reaches the file
system) with a Content-Security-Policy that allows this origin only.

Examples
--------
>>> from fastapi import FastAPI
>>> from fastapi.testclient import TestClient
>>> app = FastAPI()
>>> app.include_router(router)
>>> client = TestClient(app)
>>> r = client.get("/")
>>> r.status_code, r.headers["content-type"]
(200, 'text/html; charset=utf-8')
>>> client.get("/static/app.js").headers["content-type"]
'text/javascript; charset=utf-8'
>>> client.get("/static/../main.py").status_code
404
"""

from __future__ import annotations

from functools import cache
from importlib import resources

from fastapi import APIRouter, HTTPException
from fastapi.responses import Response

__all__ = ["STATIC_FILES", "router", "static_file"]

#: The files under ``/static/``: name -> media type.
STATIC_FILES: dict[str, str] = {
    "index.html": "text/html; charset=utf-8",
    "app.js": "text/javascript; charset=utf-8",
    "style.css": "text/css; charset=utf-8",
}

# Same origin only: the page loads its own script and style and talks to this service.
_HEADERS = {
    "Content-Security-Policy": (
        "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
        "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
    ),
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    # Revalidate on every load so that an upgraded package serves its own script.
    "Cache-Control": "no-cache",
}

router = APIRouter(tags=["dashboard"])


@cache
def static_file(name: str) -> bytes:
    """The bytes of the packaged static file `name` (one of :data:`STATIC_FILES`).

    Raises
    ------
    KeyError
        If `name` is not one of the dashboard's files.

    Examples
    --------
    >>> static_file("index.html").startswith(b"<!doctype html>")
    True
    """
    if name not in STATIC_FILES:
        raise KeyError(f"static file must be one of {sorted(STATIC_FILES)}, got {name!r}")
    return resources.files(__package__).joinpath("static", name).read_bytes()


def _response(name: str) -> Response:
    return Response(static_file(name), media_type=STATIC_FILES[name], headers=_HEADERS)


@router.get("/", include_in_schema=False)
def dashboard() -> Response:
    """The dashboard page."""
    return _response("index.html")


@router.get("/static/{name}", include_in_schema=False)
def static(name: str) -> Response:
    """A file of the dashboard (404 for any name not in :data:`STATIC_FILES`)."""
    if name not in STATIC_FILES:
        raise HTTPException(404, f"no static file {name!r}")
    return _response(name)
