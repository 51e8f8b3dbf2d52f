"""The coordinator's unreported RQ jobs, and what each poll of Redis finds of them."""

from __future__ import annotations

import time
from datetime import UTC, datetime
from typing import TYPE_CHECKING

from dispatch.interfaces import Outcome

if TYPE_CHECKING:
    from collections.abc import Collection

    from redis import Redis
    from rq import Queue
    from rq.job import Job

    from dispatch.connection import JobFields, JobResult

__all__ = ["SCAN_SECONDS", "JobWatch", "exc_text"]

# At most this long (and a quarter of stale_seconds) between two polls that look at every
# unreported job: started ones (stragglers, silent workers), vanished and stranded ones.
# The polls between read only the jobs that RQ's finished and failed registries gained.
SCAN_SECONDS = 5.0


def exc_text(job: Job) -> str:
    return str(getattr(job.latest_result(), "exc_string", None) or "job failed")


class JobWatch:
    """The jobs sent and not reported yet, each outcome reported once.

    A poll costs Redis round trips, not a read of every job. Between scans it takes the
    ids its workers pushed on the dispatcher's list of ends as their jobs ended
    (`ended_key`, dispatch.wake), with their statuses and results, in one script call
    (dispatch.connection.drain_ended). Jobs that push elsewhere or not at all (adopted from
    another coordinator: their meta names its list; or sent with no list) are found as
    before: what RQ's finished and failed registries gained since the last read (their
    scores only grow), and the status fields and results of those jobs alone; that read
    is made only while such jobs are out. A scan (every SCAN_SECONDS) empties the list,
    then reads the queue list once: a job on it (its hash held) is waiting, as it should;
    the status fields (never the payload) of the others tell started, ended, vanished and
    stranded ones apart. So a deep queue costs two commands per scan, not a command per
    queued job, and an end whose push was lost (Redis restarted) waits for the next scan.
    """

    def __init__(
        self,
        connection: Redis,
        queue: Queue,
        *,
        stale_seconds: float,
        ended_key: str | None = None,
    ) -> None:
        self.connection = connection
        self.queue = queue
        self.stale_seconds = stale_seconds
        self.ended_key = ended_key
        self.jobs: dict[str, float] = {}  # job id -> time submitted
        self.silent: set[str] = set()  # jobs out whose ends are not pushed on ended_key
        self.off_queue: dict[str, float] = {}  # queued jobs seen missing from the queue list
        self.seen_started: dict[str, float] = {}  # job id -> when first seen started
        self.next_scan = 0.0  # monotonic time of the next poll that reads every job
        self._cursors: dict[str, float] | None = None  # registry key -> highest score read

    def add(self, ids: list[str], *, silent: Collection[str] = ()) -> None:
        """Jobs out; `silent` among them push their ends on no list of ours."""
        now = time.monotonic()
        for job_id in ids:
            self.jobs[job_id] = now
            self.silent.discard(job_id)
        self.silent.update(silent)

    def drop(self, job_id: str) -> None:
        self.jobs.pop(job_id, None)
        self.silent.discard(job_id)
        self.off_queue.pop(job_id, None)
        self.seen_started.pop(job_id, None)

    def running(self) -> dict[str, float]:
        now = time.monotonic()
        return {job_id: now - first for job_id, first in self.seen_started.items()}

    def poll(self) -> list[Outcome]:
        """What ended (or was lost) since the last poll."""
        from dispatch.connection import job_fields, latest_results

        if not self.jobs:
            return []
        now = time.monotonic()
        waiting: set[str] = set()
        found: dict[str, tuple[JobFields | None, JobResult | None]] = {}
        if now >= self.next_scan:
            self.next_scan = now + min(SCAN_SECONDS, self.stale_seconds / 4)
            self._read_cursors()  # before the jobs: what ends after it, the next poll sees
            if self.ended_key is not None:
                self.connection.delete(self.ended_key)  # what it holds, the scan reads
            waiting = self._on_queue()
            ids = [i for i in self.jobs if i not in waiting]
            for job_id in waiting:
                self.off_queue.pop(job_id, None)
            scan = True
        else:
            found = self._drained()
            ids = []
            if self.silent or self.ended_key is None:
                ids = [i for i in self._recently_ended() if i not in found]
            scan = False
        fields = job_fields(self.connection, ids)
        ended = [
            i for i, f in zip(ids, fields, strict=True) if f is not None and f.status == "finished"
        ]
        results = dict(zip(ended, latest_results(self.connection, ended), strict=True))
        for job_id, job in zip(ids, fields, strict=True):
            found[job_id] = (job, results.get(job_id))
        outcomes: list[Outcome] = []
        stranded: list[str] = []
        for job_id, (job, result) in found.items():
            outcome = self._outcome(job_id, job, result)
            if outcome is not None:
                self.drop(job_id)
                outcomes.append(outcome)
            elif job is not None and job.status == "queued":
                stranded.append(job_id)
            else:
                self.off_queue.pop(job_id, None)
        if scan and stranded:
            outcomes.extend(self._stranded(stranded))
        return outcomes

    def _drained(self) -> dict[str, tuple[JobFields | None, JobResult | None]]:
        """Our unreported jobs whose ends the workers pushed since the last poll, each with
        its status and result (the last push of a job pushed twice)."""
        from dispatch.connection import drain_ended

        if self.ended_key is None:
            return {}
        return {
            job_id: (job, result)
            for job_id, job, result in drain_ended(self.connection, self.ended_key)
            if job_id in self.jobs
        }

    def _on_queue(self) -> set[str]:
        """Our jobs on the queue list whose hashes Redis still holds: waiting, as they
        should. One script call over the list (every run's jobs, ours among them); a job
        whose hash is gone (deleted, or lost while its id stayed on the list) is not
        taken as waiting, and its fields are read."""
        from dispatch.connection import held_on_queue

        held = held_on_queue(self.connection, self.queue.key)
        return {job_id for job_id in self.jobs if job_id in held}

    def _registries(self) -> tuple[str, ...]:
        return (self.queue.finished_job_registry.key, self.queue.failed_job_registry.key)

    def _read_cursors(self) -> None:
        # A registry scores an entry by when it expires (its end + a TTL fixed per job
        # kind), so the entries added later score higher, up to the workers' clocks: what
        # a clock skew hides from the polls between, the next scan finds.
        keys = self._registries()
        with self.connection.pipeline(transaction=False) as pipe:
            for key in keys:
                pipe.zrevrange(key, 0, 0, withscores=True)
            tops = pipe.execute()
        self._cursors = {
            key: float(top[0][1]) if top else float("-inf")
            for key, top in zip(keys, tops, strict=True)
        }

    def _recently_ended(self) -> list[str]:
        """Our unreported jobs that RQ's finished and failed registries gained since the
        last read (scores are whole seconds: the last one is read again)."""
        if self._cursors is None:
            self._read_cursors()
            return []
        keys = list(self._cursors)
        with self.connection.pipeline(transaction=False) as pipe:
            for key in keys:
                pipe.zrangebyscore(key, self._cursors[key], "+inf", withscores=True)
            replies = pipe.execute()
        found: dict[str, None] = {}
        for key, entries in zip(keys, replies, strict=True):
            for member, score in entries:
                job_id = member.decode()
                if job_id in self.jobs:
                    found[job_id] = None
                self._cursors[key] = max(self._cursors[key], float(score))
        return list(found)

    def _stale(self, job: JobFields) -> bool:
        beat = job.last_heartbeat or job.started_at
        if beat is None:
            return False
        if beat.tzinfo is None:
            beat = beat.replace(tzinfo=UTC)
        return (datetime.now(UTC) - beat).total_seconds() > self.stale_seconds

    def _outcome(
        self, job_id: str, job: JobFields | None, result: JobResult | None
    ) -> Outcome | None:
        from dispatch.connection import fetch_jobs

        if job is None:
            return Outcome(job_id, "lost", error="job vanished from Redis")
        if job.status == "finished":
            if result is None or not result.successful:
                return Outcome(job_id, "lost", error="result missing")  # expired or lost
            return Outcome(job_id, "finished", result=result.return_value)
        if job.status == "failed":
            found = fetch_jobs(self.connection, [job_id])[0]
            error = "job failed" if found is None else exc_text(found).strip()
            return Outcome(job_id, "failed", error=error)
        if job.status in ("stopped", "canceled"):
            return Outcome(job_id, "lost", error=f"job {job.status}")
        if job.status == "started":
            self.seen_started.setdefault(job_id, time.monotonic())
            if self._stale(job):
                return Outcome(job_id, "lost", error="worker stopped sending heartbeats")
        return None

    def _stranded(self, queued: list[str]) -> list[Outcome]:
        """Queued jobs off the queue list for stale_seconds, reported lost.

        A worker killed between taking a job and starting it leaves the job "queued" in
        RQ's intermediate list, where no other worker looks for it. (The scan read the
        queue list before these jobs' fields: none of them was on it.)
        """
        now = time.monotonic()
        lost = []
        for job_id in queued:
            if now - self.off_queue.setdefault(job_id, now) > self.stale_seconds:
                self.drop(job_id)
                lost.append(
                    Outcome(job_id, "lost", error="job taken off the queue but never started")
                )
        return lost
