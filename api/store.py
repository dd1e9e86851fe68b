"""The service's persistent store: SQLAlchemy Core over SQLite (default) or PostgreSQL.

One code path for both databases (SQLAlchemy Core: the SQL is written once as table
expressions; only the connection set-up differs). The default is an SQLite file
``DIR/torquewatch.db`` in WAL mode (readers never wait for the writer) with
``synchronous = FULL`` (a committed batch survives a power cut, not only a killed
process); writes start with ``BEGIN IMMEDIATE`` so a writer never has to upgrade a
read lock. A URL ``postgresql://...`` uses psycopg 3.

Tables (schema version :data:`SCHEMA_VERSION`, kept in ``meta``; created or upgraded by
:meth:`Store.open` at start):

``meta``
    key, value: ``schema_version``.
``api_keys``
    name (unique), role (read / write / admin), sha256 hash of the key (the key itself
    is never stored), created, revoked.
``machines``
    id, config (JSON), mode (``samples`` or ``estimates`` once fed), the streaming
    state (identification stream and monitor, see :mod:`api.stream`), t_last,
    n_samples, the cached health document (JSON text, rewritten in the same
    transaction as the batch that changed it) and a version number that every write
    increments (optimistic concurrency: a write whose version moved in between is
    retried, so batches for one machine are serialized while other machines proceed
    in parallel, in threads or in separate worker processes).
``estimates``
    machine, t [s] and one float64 blob per estimate (t_start, t_end, relative error,
    theta, std, excitation): compact, and a series is decoded in one vectorized step.
``alarms``
    uid (``<machine>:<alarm id>``), machine, axis, parameter, kind, status,
    detected_at, the alarm's JSON document, acknowledgement and manual clear (with
    reason).
``jobs``
    batch analysis jobs: id, machine, status (queued, running, done, failed),
    progress, the uploaded file's path, result (JSON) or error.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import sqlalchemy as sa
from sqlalchemy.engine import Connection, Engine

#: Version of the table layout this code reads and writes.
SCHEMA_VERSION = 1

metadata = sa.MetaData()

meta = sa.Table(
    "meta", metadata,
    sa.Column("key", sa.String(64), primary_key=True),
    sa.Column("value", sa.Text, nullable=False),
)

api_keys = sa.Table(
    "api_keys", metadata,
    sa.Column("name", sa.String(128), primary_key=True),
    sa.Column("role", sa.String(16), nullable=False),
    sa.Column("hash", sa.String(64), nullable=False, unique=True),
    sa.Column("created", sa.Float, nullable=False),
    sa.Column("revoked", sa.Float, nullable=True),
)

machines = sa.Table(
    "machines", metadata,
    sa.Column("id", sa.String(64), primary_key=True),
    sa.Column("config", sa.Text, nullable=False),
    sa.Column("created", sa.Float, nullable=False),
    sa.Column("mode", sa.String(16), nullable=True),
    sa.Column("labels", sa.Text, nullable=True),
    sa.Column("units", sa.Text, nullable=True),
    sa.Column("stream_state", sa.LargeBinary, nullable=True),
    sa.Column("monitor_state", sa.Text, nullable=True),
    sa.Column("t_last", sa.Float, nullable=True),
    sa.Column("n_samples", sa.BigInteger, nullable=False, default=0),
    sa.Column("health", sa.Text, nullable=False),
    sa.Column("version", sa.BigInteger, nullable=False, default=0),
)

estimates = sa.Table(
    "estimates", metadata,
    sa.Column("machine", sa.String(64), sa.ForeignKey("machines.id", ondelete="CASCADE"),
              primary_key=True),
    sa.Column("t", sa.Float, primary_key=True),
    sa.Column("data", sa.LargeBinary, nullable=False),
)

alarms = sa.Table(
    "alarms", metadata,
    sa.Column("uid", sa.String(200), primary_key=True),
    sa.Column("machine", sa.String(64), sa.ForeignKey("machines.id", ondelete="CASCADE"),
              nullable=False, index=True),
    sa.Column("axis", sa.String(64), nullable=False),
    sa.Column("parameter", sa.String(64), nullable=False),
    sa.Column("kind", sa.String(32), nullable=False),
    sa.Column("status", sa.String(16), nullable=False),
    sa.Column("detected_at", sa.Float, nullable=True),
    sa.Column("doc", sa.Text, nullable=False),
    sa.Column("cleared_reason", sa.Text, nullable=True),
    sa.Column("cleared_manually", sa.Boolean, nullable=False, default=False),
)

jobs = sa.Table(
    "jobs", metadata,
    sa.Column("id", sa.String(64), primary_key=True),
    sa.Column("machine", sa.String(64), nullable=False),
    sa.Column("status", sa.String(16), nullable=False),
    sa.Column("progress", sa.Float, nullable=False, default=0.0),
    sa.Column("filename", sa.Text, nullable=False),
    sa.Column("path", sa.Text, nullable=False),
    sa.Column("created", sa.Float, nullable=False),
    sa.Column("updated", sa.Float, nullable=False),
    sa.Column("result", sa.Text, nullable=True),
    sa.Column("error", sa.Text, nullable=True),
)

#: Upgrades from version k to k + 1 (SQL statements); none yet.
_UPGRADES: dict[int, tuple[str, ...]] = {}


class SchemaError(RuntimeError):
    """The database was written by a newer torquewatch (unknown schema version)."""


def database_url(data_dir: str | os.PathLike[str] | None = None,
                 database: str | None = None) -> str:
    """The SQLAlchemy URL for ``--data DIR`` or ``--database URL`` (the URL wins).

    ``postgresql://`` URLs are given the psycopg 3 driver.

    Examples
    --------
    >>> database_url("/tmp/tw")
    'sqlite:////tmp/tw/torquewatch.db'
    >>> database_url(database="postgresql://u@127.0.0.1:5432/tw")
    'postgresql+psycopg://u@127.0.0.1:5432/tw'
    """
    if database:
        if database.startswith("postgresql://") or database.startswith("postgres://"):
            return "postgresql+psycopg://" + database.split("://", 1)[1]
        return database
    folder = Path("torquewatch-data" if data_dir is None else data_dir).resolve()
    return f"sqlite:///{folder / 'torquewatch.db'}"


class Store:
    """Engines and transactions over the service's tables.

    Parameters
    ----------
    url : str
        SQLAlchemy URL (see :func:`database_url`); an SQLite file's folder is created.
    sqlite_synchronous : str
        SQLite only: ``"full"`` (default; a commit is on disk before the answer, it
        survives a power cut) or ``"normal"`` (WAL without a sync per commit: a killed
        process loses nothing, a power cut may lose the last commits; faster where a
        sync is slow).

    Examples
    --------
    >>> import tempfile
    >>> store = Store.open(database_url(tempfile.mkdtemp()))
    >>> store.schema_version()
    1
    >>> with store.write() as conn:
    ...     _ = conn.execute(meta.insert().values(key="hello", value="world"))
    >>> with store.read() as conn:
    ...     conn.execute(sa.select(meta.c.value).where(meta.c.key == "hello")).scalar_one()
    'world'
    """

    def __init__(self, url: str, *, sqlite_synchronous: str = "full") -> None:
        if sqlite_synchronous not in ("full", "normal"):
            msg = f"sqlite_synchronous must be 'full' or 'normal', got {sqlite_synchronous!r}"
            raise ValueError(msg)
        self.url = url
        self.sqlite_synchronous = sqlite_synchronous
        self.is_sqlite = url.startswith("sqlite")
        if self.is_sqlite:
            path = sa.engine.make_url(url).database
            if path and path != ":memory:":
                Path(path).parent.mkdir(parents=True, exist_ok=True)
            self.write_engine = self._sqlite_engine(url, immediate=True,
                                                    sync=sqlite_synchronous)
            self.read_engine = self._sqlite_engine(url, immediate=False,
                                                   sync=sqlite_synchronous)
        else:
            self.write_engine = sa.create_engine(url, pool_pre_ping=True, pool_size=10,
                                                 max_overflow=20)
            self.read_engine = self.write_engine

    @staticmethod
    def _sqlite_engine(url: str, *, immediate: bool, sync: str) -> Engine:
        engine = sa.create_engine(url, connect_args={"check_same_thread": False,
                                                     "timeout": 60.0},
                                  pool_size=20, max_overflow=20)

        @sa.event.listens_for(engine, "connect")
        def _on_connect(dbapi_conn, _record) -> None:  # noqa: ANN001
            # Own transaction control (pysqlite's implicit BEGIN defers the write lock).
            dbapi_conn.isolation_level = None
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute(f"PRAGMA synchronous={sync.upper()}")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA busy_timeout=60000")
            cur.close()

        @sa.event.listens_for(engine, "begin")
        def _on_begin(conn) -> None:  # noqa: ANN001
            conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

        return engine

    @classmethod
    def open(cls, url: str, *, sqlite_synchronous: str = "full") -> Store:
        """Connect, create the tables or upgrade them to :data:`SCHEMA_VERSION`."""
        store = cls(url, sqlite_synchronous=sqlite_synchronous)
        store.migrate()
        return store

    def migrate(self) -> None:
        """Create missing tables, record or upgrade the schema version."""
        with self.write() as conn:
            metadata.create_all(conn, checkfirst=True)
            row = conn.execute(sa.select(meta.c.value).where(
                meta.c.key == "schema_version")).scalar_one_or_none()
            if row is None:
                conn.execute(meta.insert().values(key="schema_version",
                                                  value=str(SCHEMA_VERSION)))
                return
            version = int(row)
            if version > SCHEMA_VERSION:
                msg = (f"{self.url}: schema version {version} is newer than this "
                       f"torquewatch's {SCHEMA_VERSION}; upgrade torquewatch")
                raise SchemaError(msg)
            while version < SCHEMA_VERSION:
                for stmt in _UPGRADES[version]:
                    conn.exec_driver_sql(stmt)
                version += 1
            conn.execute(meta.update().where(meta.c.key == "schema_version").values(
                value=str(SCHEMA_VERSION)))

    def schema_version(self) -> int:
        """The version recorded in the database."""
        with self.read() as conn:
            return int(conn.execute(sa.select(meta.c.value).where(
                meta.c.key == "schema_version")).scalar_one())

    @contextmanager
    def write(self) -> Iterator[Connection]:
        """A write transaction (SQLite: BEGIN IMMEDIATE), committed on success."""
        with self.write_engine.begin() as conn:
            yield conn

    @contextmanager
    def read(self) -> Iterator[Connection]:
        """A read transaction (a consistent snapshot)."""
        with self.read_engine.begin() as conn:
            yield conn

    def dispose(self) -> None:
        """Close every pooled connection."""
        self.write_engine.dispose()
        if self.read_engine is not self.write_engine:
            self.read_engine.dispose()


def now() -> float:
    """Wall-clock time [s since the UNIX epoch]."""
    return time.time()


__all__ = [
    "SCHEMA_VERSION",
    "SchemaError",
    "Store",
    "alarms",
    "api_keys",
    "database_url",
    "estimates",
    "jobs",
    "machines",
    "meta",
    "now",
]
