"""A throwaway PostgreSQL cluster for the store tests (Debian's binaries).

``postgres_url()`` starts one cluster per test session: ``initdb`` into a temporary
folder (run as the ``postgres`` user through ``runuser`` when we are root, since
PostgreSQL refuses to run as root), listening on 127.0.0.1 and a free port, trust
authentication; it is stopped at exit. Returns None (with the reason) where no
PostgreSQL binaries exist under /usr/lib/postgresql/*/bin.
"""

from __future__ import annotations

import atexit
import glob
import os
import shutil
import socket
import subprocess
import tempfile

_STATE: dict[str, object] = {}


def _bin_dir() -> str | None:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    return os.path.dirname(found[-1]) if found else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def postgres_url() -> tuple[str | None, str]:
    """(URL, "") of a running throwaway cluster, or (None, reason)."""
    if "url" in _STATE:
        return _STATE["url"], _STATE["reason"]  # type: ignore[return-value]
    url, reason = _start()
    _STATE["url"], _STATE["reason"] = url, reason
    return url, reason


def _start() -> tuple[str | None, str]:
    bindir = _bin_dir()
    if bindir is None:
        return None, "no PostgreSQL binaries under /usr/lib/postgresql/*/bin " \
                     "(apt-get install postgresql)"
    root = tempfile.mkdtemp(prefix="tw-pg-")
    data = os.path.join(root, "data")
    prefix: list[str] = []
    if os.geteuid() == 0:
        if shutil.which("runuser") is None:
            return None, "running as root without runuser: cannot start PostgreSQL"
        shutil.chown(root, "postgres", "postgres")
        prefix = ["runuser", "-u", "postgres", "--"]
    port = _free_port()
    try:
        subprocess.run([*prefix, f"{bindir}/initdb", "-D", data, "-A", "trust", "-U",
                        "postgres", "--no-sync"], check=True, capture_output=True, timeout=120)
        subprocess.run([*prefix, f"{bindir}/pg_ctl", "-D", data, "-w", "-t", "60", "-l",
                        os.path.join(root, "log"), "-o",
                        f"-h 127.0.0.1 -p {port} -k {root} -c fsync=off", "start"],
                       check=True, capture_output=True, timeout=120)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired, OSError) as exc:
        out = getattr(exc, "stderr", b"") or b""
        return None, f"PostgreSQL could not be started: {exc} {out.decode(errors='replace')}"

    def stop() -> None:
        subprocess.run([*prefix, f"{bindir}/pg_ctl", "-D", data, "-m", "immediate", "stop"],
                       capture_output=True, timeout=60, check=False)
        shutil.rmtree(root, ignore_errors=True)

    atexit.register(stop)
    return f"postgresql://postgres@127.0.0.1:{port}/postgres", ""


def fresh_database(url: str, name: str) -> str:
    """Create database `name` on the cluster of `url` (dropped first); its URL."""
    import psycopg

    with psycopg.connect(url.replace("postgresql://", "postgresql://", 1),
                         autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}"')
        conn.execute(f'CREATE DATABASE "{name}"')
    return url.rsplit("/", 1)[0] + "/" + name
