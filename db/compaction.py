"""Handing back the space a database's deleted runs and replaced row versions left."""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from db.engine import normalise_url

__all__ = ["Compaction", "compact", "database_bytes"]


@dataclass(frozen=True)
class Compaction:
    """A database's bytes before and after a compaction."""

    url: str
    before: int
    after: int
    how: str  # what ran: "VACUUM", "VACUUM FULL"

    @property
    def saved(self) -> int:
        return self.before - self.after


def _sqlite_path(url: str) -> Path | None:
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        return None
    if not parsed.database or parsed.database == ":memory:":
        raise ValueError(f"{url}: an SQLite database in memory has no file to compact")
    return Path(parsed.database)


def database_bytes(url: str) -> int:
    """The database's size: SQLite's file with its WAL, PostgreSQL's pg_database_size."""
    path = _sqlite_path(url)
    if path is not None:
        wal = path.with_name(path.name + "-wal")
        return path.stat().st_size + (wal.stat().st_size if wal.exists() else 0)
    engine = create_engine(normalise_url(url))
    try:
        with engine.connect() as connection:
            return int(
                connection.execute(text("SELECT pg_database_size(current_database())")).scalar_one()
            )
    finally:
        engine.dispose()


def compact(url: str, *, full: bool = False, busy_seconds: float = 60.0) -> Compaction:
    """Hand back the free space of the database at `url`.

    SQLite: the WAL folded into the file, then VACUUM, which rewrites the file without its
    free pages (it waits up to `busy_seconds` for a writer to finish, and holds the write
    lock while it runs). PostgreSQL: VACUUM, which marks dead row versions' space free for
    new rows and runs beside readers and writers; with `full`, VACUUM FULL, which rewrites
    each table to its live rows and hands the rest back to the disk, but locks each table
    while it does (stop the coordinator first).
    """
    path = _sqlite_path(url)
    if path is not None and not path.exists():
        raise FileNotFoundError(
            f"{url}: no database file at {path} (is DATABASE_URL or GAITLAB_HOME the one "
            "gaitlab writes to?)"
        )
    before = database_bytes(url)
    if path is not None:
        connection = sqlite3.connect(path, timeout=busy_seconds, isolation_level=None)
        try:
            connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            connection.execute("VACUUM")
            connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        finally:
            connection.close()
        how = "VACUUM"
    else:
        how = "VACUUM FULL" if full else "VACUUM"
        engine = create_engine(normalise_url(url), isolation_level="AUTOCOMMIT")
        try:
            with engine.connect() as connection:
                connection.execute(text(how))
        finally:
            engine.dispose()
    return Compaction(url, before, database_bytes(url), how)
