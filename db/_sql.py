"""Dialect helpers shared by the query modules: upsert-capable inserts, chunks, row counts."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from datetime import datetime
from typing import Any, TypeVar, cast

from sqlalchemy import CursorResult, Result, select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import Session

from db.models import Run, utcnow

__all__ = ["CHUNK", "chunked", "dialect_insert", "locked_run", "now_or", "rowcount"]

T = TypeVar("T")

# Rows per IN (...) list: far below SQLite's bound-parameter limit, and cheap on PostgreSQL.
CHUNK = 500

# Both dialects' insert() build the same INSERT, plus ON CONFLICT, under one name.
_Insert = postgresql.Insert | sqlite.Insert


def dialect_insert(session: Session, entity: Any) -> _Insert:
    """An INSERT for `entity` that supports on_conflict_do_nothing / _do_update."""
    name = session.get_bind().dialect.name
    if name == "postgresql":
        return postgresql.insert(entity)
    if name == "sqlite":
        return sqlite.insert(entity)
    raise NotImplementedError(f"dialect {name!r}: gaitlab supports sqlite and postgresql")


def chunked(items: Iterable[T], size: int = CHUNK) -> Iterator[Sequence[T]]:
    batch: list[T] = []
    for item in items:
        batch.append(item)
        if len(batch) == size:
            yield batch
            batch = []
    if batch:
        yield batch


def rowcount(result: Result[Any]) -> int:
    """Rows matched by an UPDATE or DELETE."""
    return cast("CursorResult[Any]", result).rowcount


def now_or(now: datetime | None) -> datetime:
    return utcnow() if now is None else now


def locked_run(session: Session, run_id: int) -> Run | None:
    """The run row, locked FOR UPDATE on PostgreSQL and refreshed in the identity map.

    SQLite renders no FOR UPDATE: the write transaction's BEGIN IMMEDIATE already holds
    the database's write lock.
    """
    stmt = (
        select(Run)
        .where(Run.id == run_id)
        .with_for_update()
        .execution_options(populate_existing=True)
    )
    return session.scalar(stmt)
