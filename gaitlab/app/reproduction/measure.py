"""Measuring the reproduction's runs: records, champions' walks, episode cost and GIFs."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core.config import ExperimentConfig
from gaitlab.app.reproduction.plan import SCALES, experiments
from gaitlab.app.reproduction.records import CurvePoint, RunRecord, SyncRunRecord, WalkMeasures

if TYPE_CHECKING:
    from sqlalchemy.orm import Session, sessionmaker

    from gaitlab.app.reader import RunReader

__all__ = ["measure_episode_seconds"]


def _path_length(points: Sequence[Sequence[float]]) -> float:
    """Length of a sampled `[t, x, y, z]` trajectory in the floor plane."""
    return float(
        sum(
            math.hypot(b[1] - a[1], b[2] - a[2])
            for a, b in zip(points[:-1], points[1:], strict=True)
        )
    )


def _walk_measures(result: Mapping[str, Any], block: float) -> WalkMeasures:
    """The walk of a champion's stored episode result (`{}`: no champion, nothing measured)."""
    points = result.get("trajectory") or []
    path = _path_length(points) if points else None
    straight = result.get("distance_straight")
    height = result.get("mean_height")
    return WalkMeasures(
        distance=result.get("distance"),
        distance_straight=straight,
        path_length=path,
        straightness=(float(straight) / path) if path and straight is not None else None,
        mean_height=height,
        height_blocks=(float(height) / block) if height is not None else None,
        terms=result.get("terms") or {},
        status=result.get("status"),
    )


def _run_record(
    client: RunReader, run_id: int, status: str, wall: float, config: ExperimentConfig
) -> RunRecord:
    """A run as the database has it now; `status` and `wall` are the driver's."""
    run = client.run(run_id)
    generations = client.generations(run_id)
    last = generations[-1]["stats"] if generations else {}
    return RunRecord(
        run_id=run_id,
        status=status,
        wall_seconds=wall,
        evaluations=int(last.get("evaluations_total") or 0),
        evaluations_done=run.get("evaluations_done"),
        cache_hits=run.get("cache_hits"),
        generations=len(generations),
        best_fitness=run.get("best_fitness"),
        config={
            "preset": run.get("preset"),
            "seed": config.seed,
            "programs.population": config.evolution.programs.population,
            "generations": config.evolution.generations,
            "sync.population": config.evolution.sync.population,
            "sync.enabled": config.evolution.sync.enabled,
            "sync.model": config.evolution.sync.model,
            "sim.duration": config.sim.duration,
            "task.posture_weight": config.task.posture_weight,
            "task.drift_weight": config.task.drift_weight,
        },
        curve=tuple(
            CurvePoint(
                generation=g["generation"],
                evaluations_total=g["stats"].get("evaluations_total"),
                best_f=g.get("best_f"),
                best_s=g.get("best_s"),
                champion=g["stats"].get("champion"),
            )
            for g in generations
        ),
    )


def _champion_pair(sessions: sessionmaker[Session], run_id: int) -> dict[str, Any] | None:
    """The run's champion as plain data (programs, sync, fitness, episode result), or None."""
    from db import queries

    with sessions.begin() as session:
        champion = queries.get_champion(session=session, run_id=run_id)
        if champion is None:
            return None
        return {
            "programs": list(champion.programs),
            "function_set": champion.function_set,
            "sync": dict(champion.sync or {}),
            "fitness": float(champion.fitness),
            "result": dict(champion.result or {}),
        }


def _gif(config: ExperimentConfig, pair: Mapping[str, Any], path: Path, fps: float) -> Path:
    """Record the champion's episode again and write it as a GIF at `path`."""
    from types import SimpleNamespace

    from core.records import EvaluationSetup
    from evolution.records import Pair
    from sim.recording import record_episode, write_gif

    champion = Pair.from_champion(SimpleNamespace(**pair))
    targets = EvaluationSetup.from_config(config).targets(champion)
    episode = record_episode(
        targets, robot=config.robot, arena=config.arena, task=config.task, sim=config.sim
    )
    write_gif(episode, path, robot=config.robot, task=config.task, arena=config.arena, fps=fps)
    return path


def measure_episode_seconds() -> float:
    """Seconds of one 10 s crab reference episode here (in-process, one core)."""
    from core.presets import build_preset as _build
    from sim.reference import reference_targets
    from sim.runner import run_episode

    config = _build("crab-walk")
    targets = reference_targets("crab", config.sim)
    best = math.inf
    for _ in range(2):  # the faster of two: the other is warm-up or a neighbour's load
        started = time.perf_counter()
        run_episode(
            targets, robot=config.robot, task=config.task, sim=config.sim, arena=config.arena
        )
        best = min(best, time.perf_counter() - started)
    return best


def _measure_runs(
    results: dict[str, Any],
    sessions: sessionmaker[Session],
    client: RunReader,
    configs: Mapping[str, ExperimentConfig],
) -> None:
    """Refresh every run record (curves, champion measures) from the database."""
    titles = {e.key: e.title for e in experiments(SCALES[results["scale"]["name"]])}
    # Records are updated in place: keys the refresh does not write (a redrawn record's
    # figures) keep their place, and results.json its key order.
    for key, record in results["runs"].items():
        record["title"] = titles.get(key, record["title"])
        fresh = _run_record(
            client, record["run_id"], record["status"], record["wall_seconds"], configs[key]
        )
        pair = _champion_pair(sessions, record["run_id"])
        fresh = replace(
            fresh,
            title=record["title"],
            measures=_walk_measures(pair["result"] if pair else {}, configs[key].robot.block_size),
        )
        record.update(fresh.to_dict())
    sync = results.get("sync")
    if sync:
        for runs in sync["runs"].values():
            for record in runs:
                run = _run_record(
                    client,
                    record["run_id"],
                    record["status"],
                    record["wall_seconds"],
                    ExperimentConfig.model_validate(client.run(record["run_id"])["config"]),
                )
                final = run.curve[-1].best_s if run.curve else None
                gap = None if final is None else float(final) - sync["original"]
                record.update(SyncRunRecord(run, final, gap).to_dict())
        sync["gaps"] = {
            m: [r["gap"] for r in rs if r["gap"] is not None] for m, rs in sync["runs"].items()
        }
        sync["evaluations"] = {
            m: sorted({r["evaluations"] for r in rs}) for m, rs in sync["runs"].items()
        }
