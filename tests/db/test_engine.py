"""Engine and session set-up: URLs, SQLite pragmas and BEGIN modes, read-only reads, UTC."""

from __future__ import annotations

import importlib
import time
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import pytest
from sqlalchemy import Engine, event, select, text, update
from sqlalchemy.exc import InternalError, OperationalError, StatementError

from db.engine import (
    DEFAULT_URL,
    POSTGRES_TIMEOUTS,
    make_engine,
    make_sessionmaker,
    normalise_url,
    read_session,
    write_session,
)
from db.models import Run
from tests.db.helpers import Db, get_run, new_run


@pytest.mark.parametrize(
    ("given", "expected"),
    [
        ("postgresql://u:p@h:5432/d", "postgresql+psycopg://u:p@h:5432/d"),
        ("postgres://u@h/d", "postgresql+psycopg://u@h/d"),
        ("postgresql+psycopg://u@h/d", "postgresql+psycopg://u@h/d"),
        ("sqlite:///var/gaitlab.db", "sqlite:///var/gaitlab.db"),
    ],
)
def test_normalise_url(given: str, expected: str) -> None:
    assert normalise_url(given) == expected


def test_postgres_urls_use_psycopg_with_pre_ping() -> None:
    engine = make_engine("postgresql://nobody@127.0.0.1:1/nothing")  # no connection yet
    assert engine.dialect.driver == "psycopg"
    assert engine.pool._pre_ping  # type: ignore[attr-defined]
    engine.dispose()


def test_default_url_creates_its_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert DEFAULT_URL == "sqlite:///var/gaitlab.db"
    engine = make_engine()
    assert (tmp_path / "var").is_dir()
    with engine.connect() as connection:
        connection.execute(text("SELECT 1"))
    assert (tmp_path / "var" / "gaitlab.db").is_file()
    engine.dispose()


def test_sqlite_nested_folder_is_created(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'a' / 'b' / 'x.db'}")
    assert (tmp_path / "a" / "b").is_dir()
    engine.dispose()


def test_no_engine_is_created_at_import() -> None:
    for name in ("db.engine", "db.models", "db.queries", "db.migrate"):
        module = importlib.import_module(name)
        assert not [v for v in vars(module).values() if isinstance(v, Engine)], name


def test_sqlite_pragmas(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'p.db'}")
    with engine.connect() as connection:
        pragma = {
            name: connection.exec_driver_sql(f"PRAGMA {name}").scalar()
            for name in ("journal_mode", "busy_timeout", "foreign_keys", "synchronous")
        }
    engine.dispose()
    # synchronous 1 is NORMAL
    assert pragma == {
        "journal_mode": "wal",
        "busy_timeout": 30000,
        "foreign_keys": 1,
        "synchronous": 1,
    }


def _begins(engine: Engine) -> list[str]:
    seen: list[str] = []

    @event.listens_for(engine, "before_cursor_execute")
    def _record(conn, cursor, statement, parameters, context, executemany):  # type: ignore[no-untyped-def]
        if statement.startswith("BEGIN"):
            seen.append(statement)

    return seen


def test_sqlite_write_sessions_begin_immediate_and_reads_deferred(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'b.db'}")
    factory = make_sessionmaker(engine)
    seen = _begins(engine)
    with write_session(factory) as session:
        session.execute(text("SELECT 1"))
    with read_session(factory) as session:
        session.execute(text("SELECT 1"))
    with factory() as session:  # a bare session is treated as a writer: the safe default
        session.execute(text("SELECT 1"))
    engine.dispose()
    assert seen == ["BEGIN IMMEDIATE", "BEGIN DEFERRED", "BEGIN IMMEDIATE"]


def test_sqlite_writers_queue_and_readers_pass(sqlite_db: Db) -> None:
    db = sqlite_db
    run_id = new_run(db)
    impatient = make_sessionmaker(make_engine(db.url, busy_timeout=0.3))
    with write_session(db.factory) as holder:
        holder.connection()  # BEGIN IMMEDIATE takes the write lock before any write
        started = time.monotonic()
        with read_session(impatient) as reader:
            assert reader.get(Run, run_id) is not None
        assert time.monotonic() - started < 0.25  # the reader did not wait for the lock
        with pytest.raises(OperationalError, match="locked"), write_session(impatient) as writer:
            writer.connection()  # a second writer waits busy_timeout, then gives up
    with write_session(impatient) as writer:  # once the holder committed, it gets through
        writer.connection()


@pytest.mark.postgres
def test_postgres_connections_have_bounded_network_waits(postgres_db: Db) -> None:
    """libpq holds the timeouts of POSTGRES_TIMEOUTS on every connection it makes."""
    with postgres_db.read() as session:
        raw = session.connection().connection.dbapi_connection
        assert raw is not None
        dsn = dict(part.split("=", 1) for part in raw.info.dsn.split())
    for name, value in POSTGRES_TIMEOUTS.items():
        assert dsn.get(name) == str(value), (name, dsn)


def test_postgres_read_sessions_are_read_only(postgres_db: Db) -> None:
    db = postgres_db
    run_id = new_run(db)
    with pytest.raises(InternalError, match="read-only"), db.read() as session:
        session.execute(update(Run).values(name="changed"))
    # The pooled connection went back read-write: the next writer is not refused.
    with db.write() as session:
        session.execute(update(Run).where(Run.id == run_id).values(name="changed"))
    assert get_run(db, run_id).name == "changed"


def test_timestamps_come_back_aware_utc(db: Db) -> None:
    plus_two = timezone(timedelta(hours=2))
    local = datetime(2030, 5, 6, 14, 30, 15, 123456, tzinfo=plus_two)
    run_id = new_run(db, now=local)
    with db.read() as session:
        created = session.scalar(select(Run.created_at).where(Run.id == run_id))
    assert created is not None
    assert created.tzinfo is UTC
    assert created == local and created.hour == 12 and created.microsecond == 123456


def test_naive_datetimes_are_refused(db: Db) -> None:
    with pytest.raises(StatementError, match="naive datetime"), db.write() as session:
        naive = datetime(2030, 1, 1)
        session.add(Run(name="x", config={}, generations_total=1, created_at=naive))
        session.flush()
