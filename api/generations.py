"""A run's generations as the API serves them: the engine's statistics, and EA-s mean and
worst over the linked genomes, from the generation's stored populations."""

from __future__ import annotations

from sqlalchemy.orm import Session

from api.queries import linked_sync_stats
from api.schemas_pairs import GenerationOut
from api.views import generation_out
from db import queries

__all__ = ["generations_out"]


def generations_out(
    *, session: Session, run_id: int, since: int | None = None, limit: int | None = None
) -> list[GenerationOut]:
    """Generations numbered above `since`, at most `limit`, in order (GET .../generations
    and gaitlab.app's RunReader both serve these)."""
    rows = queries.generations_since(session=session, run_id=run_id, since=since, limit=limit)
    if not rows:
        return []
    linked = linked_sync_stats(
        session=session, run_id=run_id, first=rows[0].generation, last=rows[-1].generation
    )
    return [generation_out(row, linked.get(row.generation)) for row in rows]
