"""A dispatcher that plays back scripted outcomes, so every branch of the coordinator runs
in a fast test: no processes, no Redis, no physics.

Each submitted job is given a fate by the test's script (a function of the `Job`):
finished (a result computed from the pairs alone, as the physics would), failed (every
attempt, as a dispatcher reports it), lost, duplicated (finished, and reported twice),
late (lost now; its own result arrives after its replacement's), held (queued, no
outcome, ever), hung (started, running ever longer, no outcome ever), or slow (started;
its result, off by `slow_offset`, arrives `slow_seconds` later, even if the job was
withdrawn meanwhile, as a result already on its way would), or wrong (finished at once,
off by `slow_offset`: a physics that is not deterministic). Time is virtual: every
collect advances the clock by `tick` seconds. `order` permutes the outcomes of each
collect; `per_collect` bounds how many one collect returns, so arrival order can be
varied without changing what arrives; `workers` is the fleet size the batches are cut
for. Withdrawn jobs (`cancel`, `forget_all`) are noted and never report, except a slow
one.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, get_args

from core.records import BatchResult, EvaluationResult, EvaluationSetup
from dispatch.backends import Outcome
from evolution.records import Pair

__all__ = [
    "WORKER",
    "Fate",
    "Job",
    "ScriptedDispatcher",
    "batch_result",
    "failure_text",
    "pair_fitness",
]

Fate = Literal["finished", "failed", "lost", "duplicated", "late", "held", "hung", "slow", "wrong"]
FATES: frozenset[str] = frozenset(get_args(Fate))

WORKER = "scripted-worker"


def pair_fitness(item: Mapping[str, Any]) -> float:
    """A pair's fitness as a plain function of the pair (the request id left out, as in
    the cache key): the same pair always scores the same, like a deterministic episode."""
    pair = Pair.from_payload(item).to_payload()
    digest = hashlib.sha256(json.dumps(pair, sort_keys=True).encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2**64 * 100.0


def batch_result(payload: Mapping[str, Any], *, offset: float = 0.0) -> dict[str, Any]:
    """What worker.jobs.evaluate_batch would return for the payload, without physics."""
    EvaluationSetup.from_payload(payload["setup"])  # a malformed setup fails loudly here
    results = []
    for item in payload["items"]:
        fitness = pair_fitness(item) + offset
        measurements = {"distance": fitness / 10.0, "trajectory": [[0.0, 0.0, 0.0, 0.1]]}
        results.append(EvaluationResult(str(item["id"]), fitness, "ok", measurements, 0.25))
    return BatchResult(tuple(results), worker=WORKER, seconds=0.25 * len(results)).to_payload()


def failure_text(request_ids: Sequence[str]) -> str:
    """A traceback as a dispatcher reports a job that failed every attempt."""
    return (
        "Traceback (most recent call last):\n"
        '  File "worker/jobs.py", line 1, in evaluate_batch\n'
        f"RuntimeError: scripted failure of {','.join(request_ids)}\n"
    )


@dataclass(frozen=True)
class Job:
    """A submitted job as the script sees it."""

    index: int  # 0-based, in submission order
    job_id: str
    payload: dict[str, Any]

    @property
    def request_ids(self) -> list[str]:
        return [str(item["id"]) for item in self.payload["items"]]


class ScriptedDispatcher:
    """`dispatch.backends.Dispatcher` whose outcomes a script decides, job by job."""

    def __init__(
        self,
        script: Callable[[Job], Fate] = lambda job: "finished",
        *,
        order: Callable[[list[Outcome]], list[Outcome]] = list,
        per_collect: int | None = None,
        tick: float = 1.0,
        slow_seconds: float = 30.0,
        slow_offset: float = 1000.0,
        workers: int = 1,
    ) -> None:
        self.script = script
        self.fleet = workers
        self.order = order
        self.per_collect = per_collect
        self.tick = tick
        self.slow_seconds = slow_seconds
        self.slow_offset = slow_offset
        self.clock = 0.0  # virtual seconds
        self.jobs: list[Job] = []  # every submission, in order
        self.fates: dict[str, Fate] = {}  # job id -> the fate it was given
        self.delivered: list[Outcome] = []  # every outcome collect returned, in order
        self.configured: list[Any] = []
        self.collects = 0
        self.forgotten = 0
        self.closed = False
        self.cancelled: list[str] = []  # every job withdrawn, in order
        self.stragglers: list[tuple[str, float]] = []  # (job id, limit) marked
        self._ready: list[Outcome] = []
        self._late: dict[tuple[str, ...], list[Outcome]] = {}  # by the request ids
        self._open: set[str] = set()  # submitted, no outcome reported yet
        self._started: dict[str, float] = {}  # hung and slow jobs -> their start (virtual)
        self._slow: dict[str, Outcome] = {}  # slow jobs -> their result still on its way

    # -- the Dispatcher protocol ------------------------------------------------------------
    def submit(self, job_id: str, payload: dict[str, Any]) -> None:
        job = Job(len(self.jobs), job_id, payload)
        self.jobs.append(job)
        fate = self.script(job)
        if fate not in FATES:
            raise ValueError(f"job {job_id}: unknown fate {fate!r}")
        self.fates[job_id] = fate
        self._open.add(job_id)
        finished = Outcome(job_id, "finished", result=batch_result(payload))
        if fate == "wrong":
            wrong = batch_result(payload, offset=self.slow_offset)
            self._ready.append(Outcome(job_id, "finished", result=wrong))
        if fate in ("finished", "duplicated"):
            self._ready.append(finished)
        if fate == "duplicated":
            self._ready.append(finished)
        elif fate == "failed":
            self._ready.append(Outcome(job_id, "failed", error=failure_text(job.request_ids)))
        elif fate in ("lost", "late"):
            self._ready.append(Outcome(job_id, "lost", error="scripted loss"))
        elif fate in ("hung", "slow"):
            self._started[job_id] = self.clock
        if fate == "slow":
            self._slow[job_id] = Outcome(
                job_id, "finished", result=batch_result(payload, offset=self.slow_offset)
            )
        if fate == "late":
            # Its result turns up after all, wrong, once the replacement has reported.
            wrong = Outcome(job_id, "finished", result=batch_result(payload, offset=1000.0))
            self._late.setdefault(tuple(job.request_ids), []).append(wrong)
        elif fate not in ("held", "hung", "slow"):
            for stale in self._late.pop(tuple(job.request_ids), []):
                self._ready.append(stale)

    def submit_many(self, jobs: Sequence[tuple[str, dict[str, Any]]]) -> None:
        for job_id, payload in jobs:
            self.submit(job_id, payload)

    def workers(self) -> int:
        return self.fleet

    def collect(self, timeout: float) -> list[Outcome]:
        self.collects += 1
        self.clock += self.tick
        for job_id, outcome in list(self._slow.items()):
            if self.clock - self._started[job_id] >= self.slow_seconds:
                self._ready.append(outcome)
                del self._slow[job_id]
        if not self._ready:
            time.sleep(timeout)  # as the real backends wait when nothing is ready
            return []
        ready = self.order(list(self._ready))
        count = len(ready) if self.per_collect is None else self.per_collect
        outcomes, self._ready = ready[:count], ready[count:]
        for outcome in outcomes:
            self._open.discard(outcome.job_id)
            self._started.pop(outcome.job_id, None)
        self.delivered.extend(outcomes)
        return outcomes

    def pending(self) -> int:
        return len(self._open)

    def running(self) -> dict[str, float]:
        return {
            job_id: self.clock - start
            for job_id, start in self._started.items()
            if job_id in self._open
        }

    def mark_straggler(self, job_id: str, *, limit_seconds: float) -> None:
        self.stragglers.append((job_id, limit_seconds))

    def cancel(self, job_ids: Iterable[str]) -> None:
        withdrawn = [job_id for job_id in job_ids if job_id in self._open]
        self.cancelled.extend(withdrawn)
        gone = set(withdrawn)
        self._open -= gone
        self._ready = [o for o in self._ready if o.job_id not in gone]
        for late in self._late.values():
            late[:] = [o for o in late if o.job_id not in gone]

    def configure(self, dispatch: Any) -> None:
        self.configured.append(dispatch)

    def forget_all(self) -> None:
        self.forgotten += 1
        self.cancel(sorted(self._open, key=self._submitted))
        self._ready.clear()
        self._late.clear()
        self._open.clear()

    def _submitted(self, job_id: str) -> int:
        return next(job.index for job in self.jobs if job.job_id == job_id)

    def close(self) -> None:
        self.closed = True
        self.forget_all()

    # -- what the tests read back -----------------------------------------------------------
    def submitted_requests(self) -> list[str]:
        """Every request id sent, once per job that carried it."""
        return [request_id for job in self.jobs for request_id in job.request_ids]

    def jobs_with(self, request_id: str) -> list[Job]:
        return [job for job in self.jobs if request_id in job.request_ids]
