"""The fleet as GET /fleet sends it (RQ's view of each worker, and whether it is suspect),
and the coordinators as GET /coordinators sends them (their leases, the runs nobody takes)."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from api import schemas
from db.models import RunStatus

__all__ = ["CoordinatorsOut", "FleetOut", "LeaseOut", "WaitingRunOut", "WorkerOut"]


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


class LeaseOut(BaseModel):
    owner: str = Field(description="the coordinator holding the lease (role:host:pid:suffix)")
    run_id: int = Field(description="the run it drives")
    lease_expires_at: datetime
    serves_queue: bool = Field(
        description="a `gaitlab scheduler`, which claims queued runs; `gaitlab run` and "
        "`gaitlab reproduce` drive only their own run"
    )


class WaitingRunOut(BaseModel):
    id: int
    name: str
    status: RunStatus = Field(description="queued, or running on a lease that expired")
    since: datetime = Field(description="queued since, or the lease expired at")
    seconds: float = Field(description="how long it has waited, s")


class CoordinatorsOut(BaseModel):
    alive: list[LeaseOut] = Field(description="leases not expired: the coordinators alive")
    waiting: list[WaitingRunOut] = Field(
        description="runs no coordinator took for longer than GAITLAB_LEASE_SECONDS "
        "(oldest first, at most 100)"
    )
    grace_seconds: float = Field(description="how long a run may wait before it is listed")
    stalled: bool = Field(
        description="runs wait and no coordinator that serves the queue is alive: start one "
        "(`gaitlab scheduler`)"
    )
    detail: str = Field(description="the same, in one sentence")

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "alive": [],
                    "waiting": [
                        {
                            "id": 7,
                            "name": "crab, small",
                            "status": "queued",
                            "since": "2026-03-01T10:00:00Z",
                            "seconds": 185.0,
                        }
                    ],
                    "grace_seconds": 30.0,
                    "stalled": True,
                    "detail": "No coordinator is alive: run 7 has waited 185 s; start one "
                    "with `gaitlab scheduler`.",
                }
            ]
        }
    )
