"""Read runs straight from the database in the API's shapes, without HTTP to ourselves."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from api.champions import get_champion_trajectory as trajectory_view
from api.exceptions import NotFound
from api.generations import generations_out
from api.queries import driving_seconds
from api.views import run_detail
from body.exceptions import GaitlabError
from db import queries
from db.engine import read_session

__all__ = ["RunMissing", "RunReader"]


class RunMissing(GaitlabError, LookupError):
    """No run of that id in this database."""


class RunReader:
    """A run, its generations and its champion's trajectory, as GET /runs/... returns them.

    The reproduction and the report read their own database through this instead of an
    in-process HTTP client: the same views as the API, one read transaction each.
    """

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self.sessions = sessions

    def run(self, run_id: int) -> dict[str, Any]:
        with read_session(self.sessions) as session:
            row = queries.get_run(session=session, run_id=run_id)
            if row is None:
                raise RunMissing(f"no run {run_id}")
            driving = driving_seconds(session=session, run_ids=[run_id]).get(run_id, 0.0)
            return run_detail(row, driving).model_dump(mode="json")

    def generations(self, run_id: int, since: int | None = None) -> list[dict[str, Any]]:
        with read_session(self.sessions) as session:
            rows = generations_out(session=session, run_id=run_id, since=since, limit=10**6)
            return [r.model_dump(mode="json") for r in rows]

    def trajectory(self, run_id: int) -> dict[str, Any] | None:
        with read_session(self.sessions) as session:
            try:
                return trajectory_view(run_id, session).model_dump(mode="json")
            except NotFound:
                return None

    def close(self) -> None:
        """Nothing to release: each read has its own session."""
