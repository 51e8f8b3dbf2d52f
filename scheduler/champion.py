"""The champion's whole result, trajectory included: found in the cache, or simulated again.

Evaluation rows and the cache keep a summary of each result; the champion's row keeps the
whole of it (the API's trajectory, the export). A result that may become the champion is
cached whole as it comes in (scheduler.flight), so at the commit it is normally at hand.
When it is not (the champion came from the cache, filled by another run or before this
scheme, or the write was lost with a crash), the pair is sent once more as a one-item job:
an episode is a pure function of its payload (a fresh DIRECT world per call), so the
result must score the same fitness bit for bit, and anything else fails the run loudly.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from core.keys import cache_key, job_id
from core.records import BatchResult, EvaluationResult
from dispatch.backends import Dispatcher, Outcome
from dispatch.interfaces import last_line
from evolution.records import Champion
from scheduler.exceptions import EvaluationFailed, NotDeterministic
from scheduler.flight import MAX_LOSSES, RunContext
from scheduler.store import RunStore

__all__ = ["WholeResult", "replay_job_id", "whole_result"]

log = logging.getLogger("gaitlab.scheduler")


@dataclass(frozen=True)
class WholeResult:
    """The champion's whole result, and the cache key it replaces there (None: the cache
    had it already)."""

    result: dict[str, Any]
    replaces: str | None = None
    seconds: float = 0.0  # a worker's time for it, when it was simulated again


def replay_job_id(ctx: RunContext, champion: Champion, attempt: int) -> str:
    """Same run, same champion, same attempt ⇒ same job id (a successor adopts it)."""
    return job_id(ctx.token, [f"{champion.request_id}.champion"], attempt)


def whole_result(
    ctx: RunContext,
    champion: Champion,
    *,
    store: RunStore,
    dispatcher: Dispatcher,
    wait: Callable[[], list[Outcome]],
) -> WholeResult:
    """The champion's whole result: from the cache if it holds the trajectory, else from
    one job; `wait()` collects outcomes (renewing the lease meanwhile)."""
    key = cache_key(ctx.setup_hash, champion.pair.to_payload())
    hit = store.cached(keys=[key]).get(key)
    if hit is not None and hit.result is not None and "trajectory" in hit.result:
        return WholeResult(dict(hit.result))
    log.info("run %s: champion %s simulated again", ctx.run_id, champion.request_id)
    item = _replay(ctx, champion, dispatcher, wait)
    return WholeResult(item.cached_result(), key, item.seconds or 0.0)


def _replay(
    ctx: RunContext,
    champion: Champion,
    dispatcher: Dispatcher,
    wait: Callable[[], list[Outcome]],
) -> EvaluationResult:
    item = {"id": champion.request_id, **champion.pair.to_payload()}
    payload = {"setup": ctx.setup_payload, "items": [item]}
    losses = 0
    while True:
        jid = replay_job_id(ctx, champion, 1 + losses * 100)
        dispatcher.submit(jid, payload)
        outcome = _outcomes_of(jid, wait)[0]
        if outcome.kind == "finished":
            assert outcome.result is not None
            result = BatchResult.from_payload(outcome.result).by_id()[champion.request_id]
            if result.fitness.hex() != champion.fitness.hex():
                raise NotDeterministic(
                    f"champion {champion.request_id} scored {result.fitness!r} when simulated "
                    f"again, {champion.fitness!r} before: the physics is not deterministic"
                )
            return result
        if outcome.kind == "lost":
            losses += 1
            if losses > MAX_LOSSES:
                raise EvaluationFailed(f"job {jid} lost {losses} times")
            continue
        raise EvaluationFailed(
            f"champion {champion.request_id} failed when simulated again: "
            f"{last_line(outcome.error or '')}"
        )


def _outcomes_of(jid: str, wait: Callable[[], list[Outcome]]) -> list[Outcome]:
    # Only this job is out: anything else reported is a withdrawn copy's, and dropped.
    while True:
        found = [o for o in wait() if o.job_id == jid]
        if found:
            return found
