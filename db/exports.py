"""A run's generations and evaluations read a page at a time, for streamed downloads."""

from __future__ import annotations

from collections.abc import Iterator

from sqlalchemy import select
from sqlalchemy.orm import Session

from db.models import Evaluation, Generation

__all__ = ["PAGE", "iter_evaluations", "iter_generations"]

# Rows per SELECT: memory stays bounded by a page however long the run.
PAGE = 500


def iter_generations(*, session: Session, run_id: int, page: int = PAGE) -> Iterator[Generation]:
    """The run's generation rows in order, fetched `page` at a time (keyset: generation)."""
    last = -1
    while True:
        stmt = (
            select(Generation)
            .where(Generation.run_id == run_id, Generation.generation > last)
            .order_by(Generation.generation)
            .limit(page)
        )
        rows = list(session.scalars(stmt))
        yield from rows
        if len(rows) < page:
            return
        last = rows[-1].generation
        session.expunge_all()  # read once: keep the identity map to one page


def iter_evaluations(*, session: Session, run_id: int, page: int = PAGE) -> Iterator[Evaluation]:
    """The run's evaluations in id order (generation, then request), `page` at a time."""
    last = ""
    while True:
        stmt = (
            select(Evaluation)
            .where(Evaluation.run_id == run_id, Evaluation.id > last)
            .order_by(Evaluation.id)
            .limit(page)
        )
        rows = list(session.scalars(stmt))
        yield from rows
        if len(rows) < page:
            return
        last = rows[-1].id
        session.expunge_all()
