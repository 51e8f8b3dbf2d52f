"""The two faces of a backend: the coordinator's batches and the API's single jobs."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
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
    """Submits batch jobs and reports each one's outcome exactly once (the coordinator).

    A job withdrawn (`cancel`, `forget_all`) is never reported: if it was still queued it
    never starts; if it had started it is stopped where the backend can stop it (RQ), or
    left to finish unread (a local pool's running child).
    """

    def submit(self, job_id: str, payload: dict[str, Any]) -> None: ...

    def submit_many(self, jobs: Sequence[tuple[str, dict[str, Any]]]) -> None:
        """Submit (job id, payload) pairs at once, in order (RQ: one round trip for all)."""
        ...

    def collect(self, timeout: float) -> list[Outcome]:
        """The outcomes reported since the last call, waiting up to `timeout` for some (RQ:
        polls are `timeout` apart at least, so what ends meanwhile comes as one lot)."""
        ...

    def pending(self) -> int: ...

    def workers(self) -> int:
        """How many workers serve these jobs (at least 1): what a batch plan is cut for."""
        ...

    def running(self) -> dict[str, float]:
        """Seconds each unreported job has been running, since this dispatcher first saw
        it started (queued jobs are absent): what a straggler is judged by."""
        ...

    def mark_straggler(self, job_id: str, *, limit_seconds: float) -> None:
        """Note that the job has run past `limit_seconds` (a straggler), where the fleet view
        sees it."""
        ...

    def cancel(self, job_ids: Iterable[str]) -> None:
        """Withdraw these jobs (ids not submitted here, or already reported, are ignored)."""
        ...

    def configure(self, dispatch: Any) -> None: ...

    def forget_all(self) -> None:
        """Withdraw every job not reported yet: the coordinator stops driving its run."""
        ...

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
