"""RQ job functions: decode a JSON payload, build targets, run the episode, return JSON."""

from __future__ import annotations

import json
import os
import socket
import time
from functools import lru_cache
from typing import Any

from evolution.config import GaitConfig
from evolution.targets import pair_targets
from sim.config import ArenaConfig, RobotConfig, SimConfig, TaskConfig
from sim.runner import run_episode

__all__ = ["episode_item", "evaluate_batch", "evaluate_pair", "worker_id"]

_Setup = tuple[RobotConfig, ArenaConfig, TaskConfig, SimConfig, GaitConfig]


@lru_cache(maxsize=32)
def _setup(text: str) -> _Setup:
    # Validated once per distinct setup: a run sends the same one with every job.
    data = json.loads(text)
    return (
        RobotConfig.model_validate(data["robot"]),
        ArenaConfig.model_validate(data.get("arena", {})),
        TaskConfig.model_validate(data["task"]),
        SimConfig.model_validate(data["sim"]),
        GaitConfig.model_validate(data.get("gait", {})),
    )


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


def evaluate_pair(item: dict[str, Any], setup: _Setup) -> dict[str, Any]:
    """One pair in a fresh PyBullet world; an unstable simulation is a result, not an error."""
    _robot, _arena, _task, sim, gait = setup
    start = time.perf_counter()
    targets = pair_targets(
        item["programs"],
        item["reversed"],
        item["phases"],
        steps=sim.steps,
        dt=sim.control_dt,
        period=gait.period,
        function_set=item["function_set"],
    )
    return episode_item(item["id"], targets, setup, start)


def episode_item(
    item_id: str, targets: Any, setup: _Setup, start: float | None = None
) -> dict[str, Any]:
    """Run one target array and shape it as a result item (`seconds` counted from start)."""
    robot, arena, task, sim, _gait = setup
    start = time.perf_counter() if start is None else start
    result = run_episode(targets, robot=robot, arena=arena, task=task, sim=sim).to_dict()
    return {
        "id": item_id,
        "status": result.pop("status"),
        "fitness": float(result.pop("fitness")),
        "measurements": result,
        "seconds": time.perf_counter() - start,
    }


def evaluate_batch(payload: dict[str, Any]) -> dict[str, Any]:
    """The RQ job: evaluate every pair of the batch, each in its own fresh world."""
    setup = _setup(json.dumps(payload["setup"], sort_keys=True))
    start = time.perf_counter()
    results = [evaluate_pair(item, setup) for item in payload["items"]]
    return {
        "worker": worker_id(),
        "results": results,
        "seconds": time.perf_counter() - start,
    }
