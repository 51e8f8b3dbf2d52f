"""Errors of the coordinator."""

from __future__ import annotations

from body.exceptions import GaitlabError

__all__ = [
    "DatabaseUnreachable",
    "EvaluationFailed",
    "NotDeterministic",
    "RunStopped",
    "SchedulerError",
]


class SchedulerError(GaitlabError):
    """Base of the coordinator's errors."""


class EvaluationFailed(SchedulerError):
    """An evaluation failed on every attempt: the run fails with this reason."""


class NotDeterministic(EvaluationFailed):
    """A pair simulated again scored otherwise: results can no longer be trusted (or
    cached), so the run fails with this reason."""


class RunStopped(SchedulerError):
    """The coordinator was asked to stop driving the run (shutdown)."""


class DatabaseUnreachable(SchedulerError):
    """The database stayed away while the coordinator was stopping: it stops without it,
    its runs' leases left to run out (another coordinator then takes them over)."""
