"""db.reachability: which errors mean the database is away now, on SQLite and PostgreSQL."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import psycopg
import pytest
from sqlalchemy import create_engine, exc, text

from db.reachability import unreachable


@pytest.mark.parametrize(
    ("message", "away"),
    [
        ("database is locked", True),
        ("database or disk is full", True),
        ("attempt to write a readonly database", True),
        ("unable to open database file", True),
        ("disk I/O error", True),
        ("no such table: runs", False),
        ('near "SELEC": syntax error', False),
    ],
)
def test_sqlite_operational_errors_by_message(message: str, away: bool) -> None:
    error = exc.OperationalError("SELECT 1", {}, sqlite3.OperationalError(message))
    assert unreachable(error) is away


def test_postgres_connection_errors_and_pool_errors() -> None:
    assert unreachable(exc.OperationalError("x", {}, psycopg.OperationalError("refused")))
    assert unreachable(exc.InterfaceError("x", {}, psycopg.InterfaceError("closed")))
    assert unreachable(exc.TimeoutError("QueuePool limit reached"))
    assert not unreachable(exc.IntegrityError("x", {}, psycopg.IntegrityError("dup")))
    assert not unreachable(exc.ProgrammingError("x", {}, psycopg.ProgrammingError("syntax")))
    assert not unreachable(ValueError("a bug"))


def test_a_real_lock_is_unreachable_a_real_missing_table_is_not(tmp_path: Path) -> None:
    path = tmp_path / "locked.db"
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("CREATE TABLE t (x)")
    holder.execute("BEGIN EXCLUSIVE")
    engine = create_engine(f"sqlite:///{path}", connect_args={"timeout": 0.05})
    try:
        with pytest.raises(exc.OperationalError) as locked, engine.begin() as connection:
            connection.execute(text("INSERT INTO t VALUES (1)"))
        assert unreachable(locked.value)
        holder.execute("ROLLBACK")
        with pytest.raises(exc.OperationalError) as missing, engine.begin() as connection:
            connection.execute(text("SELECT * FROM nowhere"))
        assert not unreachable(missing.value)
    finally:
        engine.dispose()
        holder.close()
