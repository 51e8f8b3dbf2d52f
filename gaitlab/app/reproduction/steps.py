"""Running one step of a part: a gaitlab run, a baseline or a sync run, checkpointed."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gaitlab.app.reproduction.drive import CheckpointError, _check_kept, _drive_or_resume
from gaitlab.app.reproduction.measure import _champion_pair, _run_record
from gaitlab.app.reproduction.parts import Part, Step
from gaitlab.app.reproduction.plan import Scale, _config, _run_config, _sync_config, experiments
from gaitlab.app.reproduction.results import ResultsError
from gaitlab.app.reproduction.text import fmt, minutes

if TYPE_CHECKING:
    from sqlalchemy.orm import Session, sessionmaker

    from core.settings import Settings
    from dispatch.backends import Dispatcher
    from gaitlab.app.reader import RunReader

__all__: list[str] = []


@dataclass
class Context:
    """What every step of a reproduction runs with."""

    scale: Scale
    seeds: list[int]
    results: dict[str, Any]  # results.json as loaded: the parts done before
    state: dict[str, Any]  # the checkpoint
    sessions: sessionmaker[Session]
    settings: Settings
    client: RunReader
    runs_pool: Dispatcher
    sine_pool: Dispatcher
    checkpoint: Path
    save: Callable[[], None]
    log: Callable[[str], None]


def _first_run(results: Mapping[str, Any], key: str, seed: int) -> Mapping[str, Any] | None:
    runs = (results["experiments"].get(key) or {}).get("runs") or []
    return next((r for r in runs if r["config"]["seed"] == seed), None)


def crab_champion(ctx: Context, part: Part) -> dict[str, Any]:
    """The sync runs' fixed pair: the first seed's crab-walk champion, from this database."""
    record = _first_run(ctx.results, "crab-walk", ctx.seeds[0])
    pair = None if record is None else _champion_pair(ctx.sessions, int(record["run_id"]))
    if record is None or pair is None:
        raise ResultsError(
            f"part {part.name} fixes the crab-walk champion of part walks-crab, which is not in "
            f"{ctx.settings.database}: run --part walks-crab with this database first"
        )
    return {**pair, "run_id": int(record["run_id"])}


def _drive_step(ctx: Context, step: Step, preset: str, config: Any) -> dict[str, Any]:
    """Drive (or resume) the run of `step`, or keep the one the checkpoint has."""
    kept = ctx.state["steps"].get(step.id)
    if kept is not None:
        _check_kept(ctx.client, kept, config, step.id, ctx.checkpoint)
        return dict(kept)
    ctx.log(f"[reproduce] {step.id}: running")
    run_id, status, wall = _drive_or_resume(
        ctx.sessions,
        ctx.settings,
        ctx.runs_pool,
        preset,
        config,
        ctx.state,
        step.id,
        ctx.save,
        ctx.log,
    )
    record = _run_record(ctx.client, run_id, status, wall, config)
    data = record.to_dict()
    ctx.state["steps"][step.id] = data
    ctx.state["pending"] = None
    ctx.save()
    ctx.log(
        f"[reproduce] {step.id}: run {run_id} {status}, {record.evaluations} evaluations, "
        f"best {fmt(record.best_fitness)}, {minutes(wall)}"
    )
    return data


def _baseline_step(ctx: Context, step: Step) -> dict[str, Any]:
    from gaitlab.app.baselines import run_baseline

    kept = ctx.state["steps"].get(step.id)
    if kept is not None:
        return dict(kept)
    exp = next(e for e in experiments(ctx.scale) if e.key == step.key)
    config = _run_config(ctx.scale, exp, step.seed)
    if step.method == "reference_open":
        config = _config(
            ctx.scale,
            exp.preset,
            {**exp.overrides, "arena.wall_height": 0.0},
            step.seed,
            f"reproduce-{exp.key}-open",
        )
    if step.method.startswith("reference"):
        budget, pool = 1, ctx.sine_pool
    else:
        run = _first_run(ctx.results, step.key, step.seed)
        if run is None:
            raise CheckpointError(f"{step.id}: no {step.key} run of seed {step.seed} to match")
        budget = max(int(run["evaluations"]), 1)
        pool = ctx.runs_pool if step.method == "random" else ctx.sine_pool
    outcome = run_baseline(
        step.method.removesuffix("_open"), config, budget, step.seed, dispatcher=pool
    )
    data = outcome.to_dict()
    ctx.state["steps"][step.id] = data
    ctx.save()
    ctx.log(
        f"[reproduce] {step.id}: {outcome.evaluations} evaluations, best "
        f"{fmt(outcome.best_fitness)}, {minutes(outcome.seconds)}"
    )
    return data


def run_step(ctx: Context, part: Part, step: Step, program: str | None) -> dict[str, Any]:
    """The record of `step`: from the checkpoint, or run now and saved there."""
    if step.kind == "baseline":
        return _baseline_step(ctx, step)
    if step.kind == "sync":
        assert part.sync is not None and program is not None
        config = _sync_config(ctx.scale, program, step.key, step.seed, part.sync)
        return _drive_step(ctx, step, "sync", config)
    exp = next(e for e in experiments(ctx.scale) if e.key == step.key)
    data = _drive_step(ctx, step, exp.preset, _run_config(ctx.scale, exp, step.seed))
    return data if "title" in data else {**data, "title": exp.title}
