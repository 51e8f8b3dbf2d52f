"""Artifacts of a run rendered on demand (the champion's video), cached for the API."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from db._sql import dialect_insert, now_or
from db.models import Artifact, ArtifactStatus, Run

__all__ = ["get_artifact", "put_artifact"]


def get_artifact(*, session: Session, run_id: int, kind: str) -> Artifact | None:
    return session.get(Artifact, (run_id, kind))


def put_artifact(
    *,
    session: Session,
    run_id: int,
    kind: str,
    status: ArtifactStatus,
    data: bytes | None = None,
    media_type: str | None = None,
    error: str | None = None,
    now: datetime | None = None,
) -> Artifact | None:
    """Create or replace the (run, kind) artifact; None if there is no such run."""
    if session.get(Run, run_id) is None:
        return None
    values = {
        "status": ArtifactStatus(status),
        "data": data,
        "media_type": media_type,
        "error": error,
        "updated_at": now_or(now),
    }
    stmt = dialect_insert(session, Artifact).values(run_id=run_id, kind=kind, **values)
    session.execute(
        stmt.on_conflict_do_update(index_elements=[Artifact.run_id, Artifact.kind], set_=values)
    )
    return session.scalar(
        select(Artifact)
        .where(Artifact.run_id == run_id, Artifact.kind == kind)
        .execution_options(populate_existing=True)
    )
