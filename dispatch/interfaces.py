"""The two faces of a backend: the coordinator's batches and the API's single jobs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Protocol

__all__ = ["Backend", "Dispatcher", "JobState", "Jobs", "Outcome", "last_line"]

Backend = Literal["rq", "local"]


@dataclass(frozen=True)
class Outcome:
    """What became of a submitted job: its result, its final error, or its loss."""

    job_id: str
    kind: Literal["finished", "failed", "lost"]
    result: dict[str, Any] | None = None
    error: str | None = None


@dataclass(frozen=True)
class JobState:
    """A started job as last seen: still running, its result, its error, or unknown here."""

    kind: Literal["running", "finished", "failed", "missing"]
    result: dict[str, Any] | None = None
    error: str | None = None


class Dispatcher(Protocol):
    """Submits batch jobs and reports each one's outcome exactly once (the coordinator)."""

    def submit(self, job_id: str, payload: dict[str, Any]) -> None: ...

    def collect(self, timeout: float) -> list[Outcome]: ...

    def pending(self) -> int: ...

    def configure(self, dispatch: Any) -> None: ...

    def forget_all(self) -> None: ...

    def close(self) -> None: ...


class Jobs(Protocol):
    """Runs one job and waits for it, or starts one by id and is asked about it (the API).

    `run` raises dispatch.exceptions.JobFailed, JobTimeout or QueueUnavailable; `start`
    and `poll` raise QueueUnavailable.
    """

    backend: Backend

    def run(self, function: str, payload: dict[str, Any], timeout: float) -> dict[str, Any]: ...

    def start(
        self, job_id: str, function: str, payload: dict[str, Any], timeout: float
    ) -> None: ...

    def poll(self, job_id: str) -> JobState: ...

    def close(self) -> None: ...


def last_line(text: str) -> str:
    """The last non-blank line of an error text (a traceback's is the exception itself)."""
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1].strip() if lines else "job failed"
