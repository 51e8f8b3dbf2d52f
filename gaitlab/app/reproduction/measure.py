"""Measuring the reproduction's runs: records, champions' walks, episode cost and GIFs."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core.config import ExperimentConfig
from gaitlab.app.reproduction.plan import RECORD_SETTINGS, setting
from gaitlab.app.reproduction.records import CurvePoint, RunRecord, SyncRunRecord, WalkMeasures

if TYPE_CHECKING:
    from sqlalchemy.orm import Session, sessionmaker

    from gaitlab.app.reader import RunReader

__all__ = [
    "champion_walks",
    "circular_distance",
    "flag_mismatches",
    "heading_change",
    "measure_episode_seconds",
    "phase_distance",
]


def _path_length(points: Sequence[Sequence[float]]) -> float:
    """Length of a sampled `[t, x, y, z]` trajectory in the floor plane."""
    return float(
        sum(
            math.hypot(b[1] - a[1], b[2] - a[2])
            for a, b in zip(points[:-1], points[1:], strict=True)
        )
    )


def heading_change(points: Sequence[Sequence[float]], min_chord: float = 1e-3) -> float | None:
    """Degrees the walk turned, counter-clockwise positive: the heading of the chord over
    the last third of a sampled `[t, x, y, z]` trajectory minus that over the first third
    (chords, not steps, so the gait's sway does not count). None when a chord is shorter
    than `min_chord` m or there are too few samples."""
    n = len(points)
    third = n // 3
    if third < 1:
        return None
    a, b, c, d = points[0], points[third], points[n - 1 - third], points[n - 1]
    first = (b[1] - a[1], b[2] - a[2])
    last = (d[1] - c[1], d[2] - c[2])
    if math.hypot(*first) < min_chord or math.hypot(*last) < min_chord:
        return None
    turn = math.degrees(math.atan2(last[1], last[0]) - math.atan2(first[1], first[0]))
    return (turn + 180.0) % 360.0 - 180.0


def circular_distance(a: float, b: float) -> float:
    """Distance of two phases on the circle of one period: min(|a-b|, 1-|a-b|), in [0, 0.5]."""
    d = abs(float(a) - float(b)) % 1.0
    return min(d, 1.0 - d)


def flag_mismatches(evolved: Sequence[bool], original: Sequence[bool]) -> int:
    """Legs whose direction flag (reversed or not) differs from the original genome's."""
    return sum(1 for x, y in zip(evolved, original, strict=True) if bool(x) != bool(y))


def phase_distance(evolved: Sequence[float], original: Sequence[float]) -> float:
    """Mean circular distance per leg of the phase shifts from the original's, in periods."""
    pairs = list(zip(evolved, original, strict=True))
    return sum(circular_distance(x, y) for x, y in pairs) / len(pairs)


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
        turn_degrees=heading_change(points) if points else None,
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
            **{name: setting(config, name) for name in RECORD_SETTINGS},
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


def champion_walks(
    sessions: sessionmaker[Session], run_id: int, block: float
) -> dict[int, tuple[float | None, float | None]]:
    """Per generation, the distance (m) and mean height (block heights) of the run's
    champion so far: the best evaluation up to that generation, first of equals."""
    from sqlalchemy import select

    from db.models import Evaluation, EvaluationStatus

    columns = (Evaluation.generation, Evaluation.fitness, Evaluation.distance)
    query = (
        select(*columns, Evaluation.mean_height)
        .where(
            Evaluation.run_id == run_id,
            Evaluation.status == EvaluationStatus.DONE,
            Evaluation.fitness.is_not(None),
        )
        .order_by(Evaluation.generation, Evaluation.request_id)
    )
    best: tuple[float, float | None, float | None] | None = None
    out: dict[int, tuple[float | None, float | None]] = {}
    with sessions.begin() as session:
        for generation, fitness, distance, height in session.execute(query):
            if best is None or fitness < best[0]:
                blocks = None if height is None else float(height) / block
                best = (float(fitness), None if distance is None else float(distance), blocks)
            out[int(generation)] = best[1:]
    return out


def _with_walks(
    record: RunRecord, walks: Mapping[int, tuple[float | None, float | None]]
) -> RunRecord:
    """`record` with its curve's champion walks (per generation) from `walks`."""
    curve = tuple(
        replace(p, champion_distance=w[0], champion_height_blocks=w[1])
        if (w := walks.get(p.generation)) is not None
        else p
        for p in record.curve
    )
    return replace(record, curve=curve)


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


def _trajectory_view(result: Mapping[str, Any]) -> dict[str, Any] | None:
    """A champion's stored trajectory in the API's shape (points; distance from the start)."""
    points = [[float(v) for v in p] for p in result.get("trajectory") or []]
    if not points:
        return None
    x0, y0 = points[0][1], points[0][2]
    return {
        "points": points,
        "distance": [[p[0], math.hypot(p[1] - x0, p[2] - y0)] for p in points],
    }


def _measure_run(
    sessions: sessionmaker[Session],
    client: RunReader,
    record: Mapping[str, Any],
    config: ExperimentConfig,
    title: str | None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """A run's record refreshed from the database with its champion's measures, and the
    source of its figures (generations, trajectory, champion, config) for figures/KEY/runs.json."""
    run_id = int(record["run_id"])
    fresh = _run_record(client, run_id, record["status"], record["wall_seconds"], config)
    fresh = _with_walks(fresh, champion_walks(sessions, run_id, config.robot.block_size))
    pair = _champion_pair(sessions, run_id)
    result = pair["result"] if pair else {}
    fresh = replace(fresh, title=title, measures=_walk_measures(result, config.robot.block_size))
    data = fresh.to_dict()
    if record.get("figures") is not None:
        data["figures"] = list(record["figures"])
    run = client.run(run_id)
    source = {
        "run": {"id": run_id, "name": run.get("name"), "preset": run.get("preset")},
        "seed": config.seed,
        "generations": client.generations(run_id),
        "trajectory": _trajectory_view(result),
        "champion": None if pair is None else {k: v for k, v in pair.items() if k != "result"},
        "config": config.model_dump(mode="json"),
    }
    return data, source


def _sync_record(
    client: RunReader,
    sessions: sessionmaker[Session],
    record: Mapping[str, Any],
    original: float,
    original_sync: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """A sync run refreshed: final best EA-s fitness, its gap, and its champion's distance
    from the original sync (direction flags and phases)."""
    run_id = int(record["run_id"])
    config = ExperimentConfig.model_validate(client.run(run_id)["config"])
    run = _run_record(client, run_id, record["status"], record["wall_seconds"], config)
    final = run.curve[-1].best_s if run.curve else None
    gap = None if final is None else float(final) - original
    pair = _champion_pair(sessions, run_id)
    sync = (pair or {}).get("sync") or None
    flags = phases = None
    if sync and original_sync:
        flags = flag_mismatches(sync["reversed"], original_sync["reversed"])
        phases = phase_distance(sync["phases"], original_sync["phases"])
    kept = None if not sync else {"reversed": sync["reversed"], "phases": sync["phases"]}
    return SyncRunRecord(run, final, gap, kept, flags, phases).to_dict()
