"""The database probe shared by the API's /healthz and `gaitlab health`: one SELECT 1."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import text
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

from core.health import TIMEOUT, Check
from db.engine import make_engine, make_sessionmaker, normalise_url, read_session

__all__ = ["check_database", "check_database_at"]


def check_database(sessions: sessionmaker[Session]) -> Check:
    """The database behind `sessions` answers; the detail is its dialect (sqlite, ...).

    A read-only transaction (deferred on SQLite): the probe never waits for a writer.
    """
    try:
        with read_session(sessions) as session:
            session.execute(text("SELECT 1"))
            name = session.get_bind().dialect.name
    except Exception as error:  # noqa: BLE001 - any failure means "not reachable"
        return Check.failed(error)
    return Check(True, name)


def check_database_at(url: str, *, timeout: float = TIMEOUT) -> Check:
    """The database at `url` answers, probed with an engine of its own, then disposed of."""
    parsed = make_url(normalise_url(url))
    file = parsed.database if parsed.get_backend_name() == "sqlite" else None
    # Connecting would create an empty SQLite file: a probe must not.
    if file and file != ":memory:" and not Path(file).exists():
        return Check(False, "no such file (not migrated yet?)")
    engine = make_engine(url, busy_timeout=timeout)
    try:
        return check_database(make_sessionmaker(engine))
    finally:
        engine.dispose()
