"""RQ job functions: decode a JSON payload, build targets, run the episode, return JSON."""

from __future__ import annotations

import os
import socket
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from core.records import BatchResult, EvaluationResult, EvaluationSetup
from evolution.records import Pair
from sim.runner import run_episode

__all__ = ["episode_result", "evaluate_batch", "evaluate_pair", "worker_id"]


def worker_id() -> str:
    """The RQ worker's name inside a job, else host:pid (local pool, CLI)."""
    try:
        from rq import get_current_job

        job = get_current_job()
    except Exception:  # noqa: BLE001 - no RQ context
        job = None
    if job is not None and job.worker_name:
        return str(job.worker_name)
    return f"{socket.gethostname()}:{os.getpid()}"


def evaluate_pair(item_id: str, pair: Pair, setup: EvaluationSetup) -> EvaluationResult:
    """One pair in a fresh PyBullet world; an unstable simulation is a result, not an error."""
    start = time.perf_counter()
    return episode_result(item_id, setup.targets(pair), setup, start)


def episode_result(
    item_id: str,
    targets: npt.NDArray[np.float64],
    setup: EvaluationSetup,
    start: float | None = None,
) -> EvaluationResult:
    """Run one target array and shape it as a result (`seconds` counted from start)."""
    start = time.perf_counter() if start is None else start
    measured = run_episode(targets, **setup.episode()).to_dict()
    return EvaluationResult(
        id=item_id,
        status=str(measured.pop("status")),
        fitness=float(measured.pop("fitness")),
        measurements=measured,
        seconds=time.perf_counter() - start,
    )


def evaluate_batch(payload: dict[str, Any]) -> dict[str, Any]:
    """The RQ job: evaluate every pair of the batch, each in its own fresh world.

    With `"trajectories": "best"` in the payload (the coordinator's batches), only the
    batch's best evaluations (lowest fitness, ties included) keep their sampled
    trajectories: nothing else can be a champion, and nothing else's are stored. Without
    it, every result is whole (the API's /evaluate, the baselines).
    """
    setup = EvaluationSetup.from_payload(payload["setup"])
    start = time.perf_counter()
    results = tuple(
        evaluate_pair(str(item["id"]), Pair.from_payload(item), setup) for item in payload["items"]
    )
    if payload.get("trajectories", "all") == "best" and results:
        best = min(r.fitness for r in results)
        results = tuple(r if r.fitness == best else r.without_trajectories() for r in results)
    return BatchResult(results, worker_id(), time.perf_counter() - start).to_payload()
