"""Engines and sessions: SQLite in WAL mode with BEGIN IMMEDIATE writes, or PostgreSQL."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import Connection, make_url
from sqlalchemy.orm import Session, sessionmaker

__all__ = [
    "DEFAULT_URL",
    "POSTGRES_TIMEOUTS",
    "SQLITE_BEGIN",
    "make_engine",
    "make_sessionmaker",
    "normalise_url",
    "read_session",
    "write_session",
]

DEFAULT_URL = "sqlite:///var/gaitlab.db"

# Execution option naming the BEGIN that SQLite emits: "IMMEDIATE" (the default: take the
# write lock up front, so a writer waits in busy_timeout instead of failing with
# "database is locked" when a deferred reader tries to upgrade) or "DEFERRED" (readers:
# under WAL they never wait for, nor block, the writer).
SQLITE_BEGIN = "gaitlab_sqlite_begin"
_BEGIN_MODES = frozenset({"IMMEDIATE", "DEFERRED", "EXCLUSIVE"})


# The one place a PostgreSQL client's network waits are set (docs/deployment.md): libpq's
# connect timeout (s), TCP keepalive on idle connections (a probe after 10 s of silence,
# then every 5 s, 3 unanswered drop it) and tcp_user_timeout (ms) for data sent but never
# acknowledged, so a database host gone from the network fails a query in about 25 s
# instead of leaving it waiting for the kernel's retransmissions (many minutes).
POSTGRES_TIMEOUTS: dict[str, Any] = {
    "connect_timeout": 5,
    "keepalives": 1,
    "keepalives_idle": 10,
    "keepalives_interval": 5,
    "keepalives_count": 3,
    "tcp_user_timeout": 25_000,
}


def _compact_json(value: Any) -> str:
    # No blanks after separators: JSON columns hold a run's config and every evaluation's
    # pair, and PostgreSQL's json type keeps the text as it is given.
    return json.dumps(value, separators=(",", ":"))


def normalise_url(url: str) -> str:
    """postgres:// and postgresql:// go through psycopg 3; anything else is unchanged."""
    for prefix in ("postgres://", "postgresql://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix) :]
    return url


def make_engine(
    url: str = DEFAULT_URL, *, busy_timeout: float = 30.0, echo: bool = False
) -> Engine:
    """An engine for `url`; for a SQLite file, its folder is created."""
    url = normalise_url(url)
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        return _sqlite_engine(url, busy_timeout=busy_timeout, echo=echo)
    return create_engine(
        url,
        pool_pre_ping=True,
        pool_timeout=30,
        echo=echo,
        json_serializer=_compact_json,
        connect_args=dict(POSTGRES_TIMEOUTS),
    )


def _sqlite_engine(url: str, *, busy_timeout: float, echo: bool) -> Engine:
    database = make_url(url).database
    if database and database != ":memory:" and not database.startswith("file:"):
        Path(database).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(
        url, echo=echo, connect_args={"timeout": busy_timeout}, json_serializer=_compact_json
    )
    timeout_ms = int(busy_timeout * 1000)

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # pysqlite's own transaction handling would BEGIN lazily, only before DML; turn it
        # off and emit BEGIN ourselves (SQLAlchemy's documented recipe).
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        try:
            # busy_timeout first: switching to WAL may wait for another process's lock.
            cursor.execute(f"PRAGMA busy_timeout = {timeout_ms}")
            cursor.execute("PRAGMA journal_mode = WAL")
            cursor.execute("PRAGMA synchronous = NORMAL")
            cursor.execute("PRAGMA foreign_keys = ON")
        finally:
            cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Connection) -> None:
        mode = str(connection.get_execution_options().get(SQLITE_BEGIN, "IMMEDIATE")).upper()
        if mode not in _BEGIN_MODES:
            raise ValueError(f"{SQLITE_BEGIN}={mode!r}: expected one of {sorted(_BEGIN_MODES)}")
        connection.exec_driver_sql(f"BEGIN {mode}")

    return engine


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    """Sessions whose objects stay readable after commit (queries return them to callers)."""
    return sessionmaker(bind=engine, expire_on_commit=False)


@contextmanager
def write_session(factory: sessionmaker[Session]) -> Iterator[Session]:
    """One write transaction: commits on exit, rolls back on an exception.

    On SQLite it opens with BEGIN IMMEDIATE, so concurrent writers queue on the lock
    (up to busy_timeout) rather than fail. Use it for anything that may write.
    """
    with factory() as session, session.begin():
        yield session


@contextmanager
def read_session(factory: sessionmaker[Session]) -> Iterator[Session]:
    """One read-only transaction, rolled back on exit; the objects read stay usable.

    On SQLite it opens with a plain (deferred) BEGIN: under WAL it reads a snapshot and
    neither waits for nor blocks writers. On PostgreSQL the transaction is READ ONLY, so a
    write by mistake fails loudly.
    """
    # close() (leaving the with) rolls the transaction back and detaches the objects
    # without expiring them, so what was read stays readable; rollback() would expire it.
    with factory() as session:
        session.connection(
            execution_options={SQLITE_BEGIN: "DEFERRED", "postgresql_readonly": True}
        )
        yield session
