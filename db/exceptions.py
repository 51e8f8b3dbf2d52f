"""Domain violations raised by db.queries; "not found" is a None, never an exception."""

from __future__ import annotations

from body.exceptions import GaitlabError

__all__ = ["DbError", "GenerationOrderError", "IllegalTransition", "LeaseLost"]


class DbError(GaitlabError):
    """Base class of the errors db.queries raises on purpose."""


class IllegalTransition(DbError):
    """A run status change that the transition table does not allow (routes: HTTP 409)."""

    def __init__(self, run_id: int, status: str, action: str) -> None:
        super().__init__(f"run {run_id}: cannot {action} a run that is {status}")
        self.run_id = run_id
        self.status = status
        self.action = action

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.run_id, self.status, self.action))


class LeaseLost(DbError):
    """The caller no longer holds the run's lease: it must stop working on the run."""

    def __init__(self, run_id: int, owner: str) -> None:
        super().__init__(f"run {run_id}: lease not held by {owner!r}")
        self.run_id = run_id
        self.owner = owner

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.run_id, self.owner))


class GenerationOrderError(DbError, ValueError):
    """A generation committed out of order (a gap): a coordinator bug, not a race."""
