"""A run's generations and evaluations read a page at a time, for streamed downloads."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, TypeVar

from sqlalchemy import select
from sqlalchemy.orm import InstrumentedAttribute, Session

from db.models import Evaluation, Generation

__all__ = ["PAGE", "iter_evaluations", "iter_generations"]

# Rows per SELECT: memory stays bounded by a page however long the run.
PAGE = 500

_Row = TypeVar("_Row", Generation, Evaluation)


def _pages(
    session: Session,
    model: type[_Row],
    key: InstrumentedAttribute[Any],
    run_id: int,
    start: Any,
    page: int,
) -> Iterator[_Row]:
    """The run's rows in `key` order, one keyset page per SELECT."""
    last = start
    while True:
        stmt = select(model).where(model.run_id == run_id, key > last).order_by(key).limit(page)
        rows = list(session.scalars(stmt))
        yield from rows
        if len(rows) < page:
            return
        last = getattr(rows[-1], key.key)
        session.expunge_all()  # read once: keep the identity map to one page


def iter_generations(*, session: Session, run_id: int, page: int = PAGE) -> Iterator[Generation]:
    """The run's generation rows in order, fetched `page` at a time (keyset: generation)."""
    return _pages(session, Generation, Generation.generation, run_id, -1, page)


def iter_evaluations(*, session: Session, run_id: int, page: int = PAGE) -> Iterator[Evaluation]:
    """The run's evaluations in request id order (generation, then request), `page` at a
    time (keyset: the key's request id within the run)."""
    return _pages(session, Evaluation, Evaluation.request_id, run_id, "", page)
