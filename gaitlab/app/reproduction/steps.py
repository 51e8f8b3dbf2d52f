"""Running one step of a part: a gaitlab run, a baseline or a sync run, checkpointed."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gaitlab.app.reproduction.drive import KEPT, CheckpointError, _check_kept, _drive_or_resume
from gaitlab.app.reproduction.figures import read_sources
from gaitlab.app.reproduction.measure import (
    _champion_pair,
    _measure_run,
    _run_record,
    _sync_record,
)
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
    """The sync runs' fixed pair: the first seed's crab-walk champion, from the figure
    source docs/results keeps of that run (figures/crab-walk), else from this database."""
    record = _first_run(ctx.results, "crab-walk", ctx.seeds[0])
    pair = None
    if record is not None:
        pair = _kept_champion(ctx, int(record["run_id"]))
        if pair is None:
            pair = _champion_pair(ctx.sessions, int(record["run_id"]))
    if record is None or pair is None:
        raise ResultsError(
            f"part {part.name} fixes the crab-walk champion of part walks-crab, which is not in "
            f"{ctx.settings.database}: run --part walks-crab with this database first"
        )
    return {**pair, "run_id": int(record["run_id"])}


def _kept_champion(ctx: Context, run_id: int) -> dict[str, Any] | None:
    """The crab-walk run's champion from the figure source docs/results keeps of it (the
    same data its database holds, and at hand in a session without that database)."""
    try:
        sources = read_sources(ctx.checkpoint.parent, "crab-walk") or []
    except (OSError, ValueError, KeyError):
        return None
    source = next((s for s in sources if s["run"]["id"] == run_id), None)
    if source is None or source.get("champion") is None:
        return None
    return dict(source["champion"])


def _drive_step(
    ctx: Context,
    step: Step,
    preset: str,
    config: Any,
    measure: Callable[[dict[str, Any]], dict[str, Any]],
) -> dict[str, Any]:
    """Drive (or resume) the run of `step`, or keep the one the checkpoint has.

    The record saved carries what `measure` takes of the run from the database at once
    (under KEPT): the step needs no database from then on."""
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
    data[KEPT] = {"config": config.model_dump(mode="json"), **measure(data)}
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


def run_step(
    ctx: Context, part: Part, step: Step, pair: Mapping[str, Any] | None
) -> dict[str, Any]:
    """The record of `step`: from the checkpoint, or run now and saved there; `pair` is a
    sync part's fixed crab-walk champion (crab_champion)."""
    if step.kind == "baseline":
        return _baseline_step(ctx, step)
    if step.kind == "sync":
        assert part.sync is not None and pair is not None
        program = sync_program(pair)
        config = _sync_config(ctx.scale, program, step.key, step.seed, part.sync)

        def sync_measure(record: dict[str, Any]) -> dict[str, Any]:
            sync = _sync_record(ctx.client, ctx.sessions, record, pair["fitness"], pair["sync"])
            return {"sync": sync}

        return _drive_step(ctx, step, "sync", config, sync_measure)
    exp = next(e for e in experiments(ctx.scale) if e.key == step.key)
    config = _run_config(ctx.scale, exp, step.seed)

    def run_measure(record: dict[str, Any]) -> dict[str, Any]:
        data, source = _measure_run(ctx.sessions, ctx.client, record, config, exp.title)
        return {"measured": data, "source": source}

    data = _drive_step(ctx, step, exp.preset, config, run_measure)
    return data if "title" in data else {**data, "title": exp.title}


def sync_program(pair: Mapping[str, Any]) -> str:
    """The program file text of a champion pair (its function set, then its programs)."""
    return f"; function-set {pair['function_set']}\n" + "\n".join(pair["programs"])
