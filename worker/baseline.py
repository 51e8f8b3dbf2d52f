"""Job function of the sine-gait baseline: raw parameters → target arrays → run_episode.

A parameter vector is a sine gait of sim.sinegait (per active joint amplitude, offset and
phase, then one shared period).
The payload mirrors worker.jobs.evaluate_batch: {"setup": {...}, "items": [{"id", "params"}]};
an item {"id", "reference": "crab" | "lizard"} runs the hand-written gait of sim.reference.
"""

from __future__ import annotations

import time
from typing import Any

from core.records import BatchResult, EvaluationResult, EvaluationSetup
from sim.sinegait import sine_targets
from worker.jobs import episode_result, worker_id

__all__ = ["evaluate_sine_batch"]


def _evaluate(item: dict[str, Any], setup: EvaluationSetup) -> EvaluationResult:
    start = time.perf_counter()
    if item.get("reference"):
        from sim.reference import reference_targets

        targets = reference_targets(str(item["reference"]), setup.sim)
    else:
        targets = sine_targets(
            item["params"], setup.task.active_legs, steps=setup.sim.steps, dt=setup.sim.control_dt
        )
    return episode_result(str(item["id"]), targets, setup, start)


def evaluate_sine_batch(payload: dict[str, Any]) -> dict[str, Any]:
    """Evaluate every parameter vector of the batch, each in its own fresh world."""
    setup = EvaluationSetup.from_payload(payload["setup"])
    start = time.perf_counter()
    results = tuple(_evaluate(item, setup) for item in payload["items"])
    return BatchResult(results, worker_id(), time.perf_counter() - start).to_payload()
