"""Records that cross the process boundary with a pair: the evaluation setup and results."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict

from core.config import ExperimentConfig
from core.keys import cache_key, setup_digest
from evolution.config import GaitConfig
from evolution.records import Pair
from evolution.targets import pair_targets
from sim.config import ArenaConfig, RobotConfig, SimConfig, TaskConfig

__all__ = ["SUMMARY", "TRAJECTORIES", "BatchResult", "EvaluationResult", "EvaluationSetup"]

# The sampled series of an episode's result: kept for champions (the trajectory chart,
# the export), never in the evaluation cache or in evaluation rows.
TRAJECTORIES = ("trajectory", "tip_trajectory")
# What an evaluation row and the cache keep of a result besides its fitness: whether the
# episode was stable and why not, and the three numbers a researcher filters evaluations
# by in an export (distance, body height, a fall). Selection needs the fitness alone; the
# champion's row keeps the whole result (terms, trajectories).
SUMMARY = ("status", "reason", "distance", "mean_height", "flipped")


class EvaluationSetup(BaseModel):
    """Everything besides the pair that decides an evaluation: robot, arena, task, sim, gait.

    Sent with every job as plain JSON; a worker validates it once per distinct setup.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    robot: RobotConfig = RobotConfig()
    arena: ArenaConfig = ArenaConfig()
    task: TaskConfig = TaskConfig()
    sim: SimConfig = SimConfig()
    gait: GaitConfig = GaitConfig()

    @classmethod
    def from_config(cls, config: ExperimentConfig) -> EvaluationSetup:
        return cls(
            robot=config.robot,
            arena=config.arena,
            task=config.task,
            sim=config.sim,
            gait=config.evolution.gait,
        )

    @classmethod
    def from_payload(cls, data: Mapping[str, Any]) -> EvaluationSetup:
        """Validated once per distinct setup: a run sends the same one with every job."""
        return _validated(json.dumps(data, sort_keys=True))

    def to_payload(self) -> dict[str, Any]:
        return self.model_dump(mode="json")

    def digest(self) -> str:
        """The setup's part of every evaluation-cache key."""
        return setup_digest(self.to_payload())

    def cache_key(self, pair: Pair) -> str:
        return cache_key(self.digest(), pair.to_payload())

    @classmethod
    def for_task(
        cls,
        task: str,
        *,
        robot: str | None = None,
        sim: Mapping[str, Any] | None = None,
        period: float | None = None,
    ) -> EvaluationSetup:
        """The setup of one evaluation of a named task (its robot unless `robot` names
        another kind), with `sim`'s settings and the gait `period` over the defaults: what
        `gaitlab eval` and POST /evaluate evaluate, as a run of that task's preset would."""
        from sim.tasks import robot_for_task, task_by_name

        return cls(
            robot=robot_for_task(task, **({"kind": robot} if robot else {})),
            task=task_by_name(task),
            sim=SimConfig(**dict(sim or {})),
            gait=GaitConfig() if period is None else GaitConfig(period=period),
        )

    def targets(self, pair: Pair) -> npt.NDArray[np.float64]:
        """The [steps, 12] joint-target array this setup runs for the pair."""
        return pair_targets(
            pair, steps=self.sim.steps, dt=self.sim.control_dt, period=self.gait.period
        )

    def episode(self) -> dict[str, Any]:
        """The settings of sim.runner.run_episode for this setup (robot, arena, task, sim):
        every evaluation runs `run_episode(targets, **setup.episode())`, a worker's job,
        POST /evaluate's and `gaitlab eval`'s alike."""
        return {"robot": self.robot, "arena": self.arena, "task": self.task, "sim": self.sim}


@lru_cache(maxsize=32)
def _validated(text: str) -> EvaluationSetup:
    return EvaluationSetup.model_validate_json(text)


@dataclass(frozen=True)
class EvaluationResult:
    """One evaluated pair: its fitness, the episode's status and measurements, its time."""

    id: str
    fitness: float
    status: str = "ok"
    measurements: Mapping[str, Any] = field(default_factory=dict)
    seconds: float | None = None

    def to_payload(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "status": self.status,
            "fitness": self.fitness,
            "measurements": dict(self.measurements),
            "seconds": self.seconds,
        }

    @classmethod
    def from_payload(cls, data: Mapping[str, Any]) -> EvaluationResult:
        seconds = data.get("seconds")
        return cls(
            id=str(data["id"]),
            fitness=float(data["fitness"]),
            status=str(data.get("status", "ok")),
            measurements=dict(data.get("measurements") or {}),
            seconds=None if seconds is None else float(seconds),
        )

    def cached_result(self) -> dict[str, Any]:
        """The whole result: the measurements (trajectories included) with the status."""
        return {**self.measurements, "status": self.status}

    def summary(self) -> dict[str, Any]:
        """What an evaluation row and the cache keep: SUMMARY's keys that have a value."""
        whole = self.cached_result()
        return {k: whole[k] for k in SUMMARY if whole.get(k) is not None}

    @property
    def has_trajectory(self) -> bool:
        return "trajectory" in self.measurements

    def without_trajectories(self) -> EvaluationResult:
        """The same result with its sampled series left out (what a batch sends back of all
        but its best evaluations)."""
        kept = {k: v for k, v in self.measurements.items() if k not in TRAJECTORIES}
        return EvaluationResult(self.id, self.fitness, self.status, kept, self.seconds)


@dataclass(frozen=True)
class BatchResult:
    """What one batch job returns: every item's result and who computed it."""

    results: tuple[EvaluationResult, ...]
    worker: str | None = None
    seconds: float | None = None

    def to_payload(self) -> dict[str, Any]:
        return {
            "worker": self.worker,
            "results": [r.to_payload() for r in self.results],
            "seconds": self.seconds,
        }

    @classmethod
    def from_payload(cls, data: Mapping[str, Any]) -> BatchResult:
        return cls(
            results=tuple(EvaluationResult.from_payload(r) for r in data["results"]),
            worker=None if data.get("worker") is None else str(data["worker"]),
            seconds=None if data.get("seconds") is None else float(data["seconds"]),
        )

    def by_id(self) -> dict[str, EvaluationResult]:
        return {r.id: r for r in self.results}
