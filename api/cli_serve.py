"""The ``serve`` and ``keys`` subcommands: run the health service, manage API keys.

``torquewatch serve [--host 127.0.0.1] [--port 8000] [--data DIR] [--database URL]
[--workers N]`` opens (creates or upgrades) the store, queues again the batch jobs a
stopped server left running, and runs the app under uvicorn (N worker processes share
the store; batches of one machine are serialized by the store, different machines
proceed in parallel).

``torquewatch keys create --role read|write|admin [--name NAME] [--data DIR |
--database URL]`` prints the new key alone on one line of stdout (it is stored hashed
and cannot be shown again); ``keys list`` prints name, role, created and revoked;
``keys revoke NAME``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def _store(args: argparse.Namespace):  # noqa: ANN202
    from .store import Store, database_url

    return Store.open(database_url(args.data, args.database))


def _cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from .jobs import requeue_running
    from .main import MAX_BODY_BYTES

    store = _store(args)
    n = requeue_running(store)
    store.dispose()
    if n:
        print(f"torquewatch serve: queued again {n} job(s) left running", file=sys.stderr)
    os.environ["TORQUEWATCH_DATA"] = os.path.abspath(args.data or "torquewatch-data")
    os.environ["TORQUEWATCH_DATABASE"] = args.database or ""
    os.environ["TORQUEWATCH_MAX_BODY"] = str(args.max_body or MAX_BODY_BYTES)
    os.environ["TORQUEWATCH_SQLITE_SYNC"] = args.sqlite_sync
    uvicorn.run("api.main:app_from_env", factory=True, host=args.host, port=args.port,
                workers=args.workers, log_level=args.log_level, **_worker_timeouts(uvicorn))
    return 0


#: Seconds a spawned worker may take to answer uvicorn's health ping [s]. uvicorn's default
#: (5 s) is shorter than a worker's start under load: a spawned worker re-imports the
#: application (``import api`` measured 5 s at load average 8), misses the ping and is
#: killed and restarted ("Child process died").
WORKER_HEALTHCHECK_TIMEOUT = 60


def _worker_timeouts(uvicorn_module) -> dict[str, int]:  # noqa: ANN001
    """Keyword arguments for ``uvicorn.run`` that this uvicorn version supports.

    Examples
    --------
    >>> import uvicorn
    >>> _worker_timeouts(uvicorn)  # uvicorn >= 0.32 has timeout_worker_healthcheck
    {'timeout_worker_healthcheck': 60}
    """
    import inspect

    params = inspect.signature(uvicorn_module.run).parameters
    if "timeout_worker_healthcheck" in params:
        return {"timeout_worker_healthcheck": WORKER_HEALTHCHECK_TIMEOUT}
    return {}


def _cmd_keys(args: argparse.Namespace) -> int:
    from .keys import create_key, list_keys, revoke_key

    store = _store(args)
    try:
        if args.keys_command == "create":
            _, key = create_key(store, args.role, args.name)
            print(key)
        elif args.keys_command == "list":
            for k in list_keys(store):
                created = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(k["created"]))
                revoked = "" if k["revoked"] is None else "revoked " + time.strftime(
                    "%Y-%m-%dT%H:%M:%SZ", time.gmtime(k["revoked"]))
                print(f"{k['name']}\t{k['role']}\t{created}\t{revoked}".rstrip())
        else:
            try:
                revoke_key(store, args.name)
            except KeyError as exc:
                raise ValueError(exc.args[0]) from None
            print(f"revoked {args.name}", file=sys.stderr)
    finally:
        store.dispose()
    return 0


def _store_options(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--data", help="data folder (SQLite file torquewatch.db; default "
                   "./torquewatch-data)")
    g.add_argument("--database", help="database URL, e.g. postgresql://user@host:5432/db")


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register the ``serve`` and ``keys`` subcommands."""
    p = subparsers.add_parser("serve", help="run the REST health service (uvicorn)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--data", help="data folder: SQLite file and uploads (default "
                   "./torquewatch-data)")
    p.add_argument("--database", help="database URL, e.g. postgresql://user@host:5432/db")
    p.add_argument("--workers", type=int, default=1, help="worker processes")
    p.add_argument("--max-body", type=int, default=None, help="largest JSON body [bytes]")
    p.add_argument("--sqlite-sync", choices=("full", "normal"),
                   default=os.environ.get("TORQUEWATCH_SQLITE_SYNC", "full"),
                   help="SQLite: full = every commit synced to disk (survives a power cut; "
                   "default), normal = WAL without a sync per commit (a killed process "
                   "loses nothing; faster); default $TORQUEWATCH_SQLITE_SYNC or full")
    p.add_argument("--log-level", default="warning")
    p.set_defaults(func=_cmd_serve)

    p = subparsers.add_parser("keys", help="create, list or revoke API keys of the service")
    sub = p.add_subparsers(dest="keys_command", required=True)
    c = sub.add_parser("create", help="create a key; prints it alone on one line, once")
    c.add_argument("--role", required=True, choices=("read", "write", "admin"))
    c.add_argument("--name", help="name of the key (default <role>-<random>)")
    _store_options(c)
    c = sub.add_parser("list", help="list keys (never the keys themselves)")
    _store_options(c)
    c = sub.add_parser("revoke", help="revoke a key by name")
    c.add_argument("name")
    _store_options(c)
    p.set_defaults(func=_cmd_keys)


__all__ = ["add_parser"]
