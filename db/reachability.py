"""Which database errors mean "the database is not there now" (retry later) rather than a
bug or a refused statement: the one test the coordinator's retries and the API's 503 share."""

from __future__ import annotations

import sqlite3

from sqlalchemy import exc

__all__ = ["SQLITE_TRANSIENT", "unreachable"]

# SQLite's OperationalError covers bad SQL ("no such table") too; these are the messages
# of a database that is there but cannot be had now: another connection's lock outlasted
# busy_timeout, a full disk, a folder or file made read-only, a file that cannot be
# opened (its folder gone or unreadable), an I/O error of the disk beneath it.
SQLITE_TRANSIENT = (
    "database is locked",
    "database table is locked",
    "database or disk is full",
    "readonly database",
    "unable to open database file",
    "disk i/o error",
)


def unreachable(error: BaseException) -> bool:
    """Whether `error` says the database cannot be reached or written now (a server down
    or restarting, a connection cut, a file locked or on a full disk): worth a retry."""
    if isinstance(error, exc.DisconnectionError | exc.TimeoutError):
        return True  # the pool's: a dead connection it could not replace, or none free
    original: BaseException = error
    if isinstance(error, exc.DBAPIError) and error.orig is not None:
        original = error.orig
    if isinstance(error, exc.DBAPIError) and error.connection_invalidated:
        return True
    if isinstance(original, sqlite3.OperationalError):
        message = str(original).lower()
        return any(transient in message for transient in SQLITE_TRANSIENT)
    if isinstance(original, sqlite3.Error):
        return False
    # PostgreSQL (psycopg): an OperationalError is the connection's (refused, cut, the
    # server shutting down or starting up), never a statement's; an InterfaceError is a
    # connection already closed.
    return isinstance(error, exc.OperationalError | exc.InterfaceError) or _psycopg_operational(
        original
    )


def _psycopg_operational(error: BaseException) -> bool:
    try:
        import psycopg
    except ImportError:  # pragma: no cover - psycopg is a dependency
        return False
    return isinstance(error, psycopg.OperationalError | psycopg.InterfaceError)
