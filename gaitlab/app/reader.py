"""Read runs straight from the database in the API's shapes, without HTTP to ourselves."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from api.generations import generations_out
from api.reads import read_run, read_trajectory
from body.exceptions import GaitlabError
from db.engine import read_session

__all__ = ["RunMissing", "RunReader"]


class RunMissing(GaitlabError, LookupError):
    """No run of that id in this database."""


class RunReader:
    """A run, its generations and its champion's trajectory, as GET /runs/... returns them.

    The reproduction and the report read their own database through this instead of an
    in-process HTTP client: the same reads as the API (api.reads), one read transaction
    each.
    """

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self.sessions = sessions

    def run(self, run_id: int) -> dict[str, Any]:
        with read_session(self.sessions) as session:
            detail = read_run(session=session, run_id=run_id)
        if detail is None:
            raise RunMissing(f"no run {run_id}")
        return detail.model_dump(mode="json")

    def generations(self, run_id: int, since: int | None = None) -> list[dict[str, Any]]:
        with read_session(self.sessions) as session:
            rows = generations_out(session=session, run_id=run_id, since=since, limit=10**6)
            return [r.model_dump(mode="json") for r in rows]

    def trajectory(self, run_id: int) -> dict[str, Any] | None:
        with read_session(self.sessions) as session:
            trajectory = read_trajectory(session=session, run_id=run_id)
        return None if trajectory is None else trajectory.model_dump(mode="json")

    def close(self) -> None:
        """Nothing to release: each read has its own session."""
