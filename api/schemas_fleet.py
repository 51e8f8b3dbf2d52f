"""The fleet as GET /fleet sends it: RQ's view of each worker, and whether it is suspect."""

from __future__ import annotations

from pydantic import Field

from api import schemas

__all__ = ["FleetOut", "WorkerOut"]


class WorkerOut(schemas.WorkerOut):
    suspect: bool = Field(
        False,
        description="its job makes no progress: a coordinator found the job far past its "
        "expected time (and sent a backup of it), or the worker is busy but has stopped "
        "sending heartbeats",
    )
    suspect_reason: str | None = Field(None, description="why it is suspect, in words")
    job_seconds: float | None = Field(None, description="seconds its current job has been running")


class FleetOut(schemas.FleetOut):
    workers: list[WorkerOut]  # type: ignore[assignment]  # with suspects marked
