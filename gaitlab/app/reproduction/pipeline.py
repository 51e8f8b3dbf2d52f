"""The reproduction from start to README, and the redraw of a finished one from the database."""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core.config import ExperimentConfig
from gaitlab.app.report import write_report
from gaitlab.app.reproduction.drive import (
    CHECKPOINT,
    _check_kept,
    _drive_or_resume,
    _load_checkpoint,
    _save,
)
from gaitlab.app.reproduction.judge import _findings, _targets
from gaitlab.app.reproduction.measure import (
    _champion_pair,
    _gif,
    _measure_runs,
    _run_record,
    measure_episode_seconds,
)
from gaitlab.app.reproduction.plan import (
    SCALES,
    Experiment,
    Scale,
    _config,
    _scale_ratio,
    _sync_config,
    estimate,
    experiments,
)
from gaitlab.app.reproduction.records import RunRecord
from gaitlab.app.reproduction.render import (
    _baseline_figure,
    _fmt,
    _minutes,
    _sync_figure,
    render_readme,
)

if TYPE_CHECKING:
    from sqlalchemy.orm import Session, sessionmaker

    from core.settings import Settings
    from dispatch.backends import Dispatcher
    from gaitlab.app.reader import RunReader

__all__ = ["redraw", "reproduce"]


def _draw(
    results: dict[str, Any],
    sessions: sessionmaker[Session],
    client: RunReader,
    configs: Mapping[str, ExperimentConfig],
    out: Path,
    *,
    gif: bool,
    gif_fps: float,
    log: Callable[[str], None],
) -> None:
    """Every figure of the reproduction: per-run figures and GIFs from the database, the
    baseline comparisons and the sync figure from the records."""
    figures = out / "figures"
    gif_keys = {e.key for e in experiments(SCALES[results["scale"]["name"]]) if e.gif}
    for key, record in results["runs"].items():
        run_id = record["run_id"]
        paths = write_report(
            client.run(run_id),
            client.generations(run_id),
            client.trajectory(run_id),
            figures / key,
        )
        record["figures"] = [str(p) for p in paths]
        pair = _champion_pair(sessions, run_id)
        if gif and key in gif_keys and pair is not None:
            log(f"[reproduce] {key}: rendering the champion's GIF")
            path = figures / key / f"run-{run_id}-champion.gif"
            record["figures"].append(str(_gif(configs[key], pair, path, gif_fps)))
        if key in results["baselines"]:
            path = _baseline_figure(
                key,
                RunRecord.from_dict(record),
                results["baselines"][key],
                figures / key / "baselines.png",
            )
            record["figures"].append(str(path))
    sync = results.get("sync")
    if sync:
        records = {m: [RunRecord.from_dict(r) for r in rs] for m, rs in sync["runs"].items()}
        sync["figure"] = str(_sync_figure(records, sync["original"], figures / "sync.png"))


def _finish(results: dict[str, Any], out: Path, configs: Mapping[str, ExperimentConfig]) -> None:
    """Judge the findings and targets, then write results.json and the README."""
    crab = configs["crab-walk"]
    band = (crab.task.posture_low, crab.task.posture_high)
    results["band"] = list(band)
    results["block_size"] = crab.robot.block_size
    results["desk"] = {
        "half_size": crab.arena.half_size,
        "wall_height": crab.arena.wall_height,
        "target": list(crab.task.target),
    }
    results["duration"] = crab.sim.duration
    results["findings"] = [v.to_dict() for v in _findings(results, band)]
    results["targets"] = [v.to_dict() for v in _targets(results, band)]
    _save(out / "results.json", results)
    (out / "README.md").write_text(render_readme(results, out))


def _configs_of(results: Mapping[str, Any], client: RunReader) -> dict[str, ExperimentConfig]:
    """Each run's config as the database stored it (what a redraw measures against)."""
    return {
        key: ExperimentConfig.model_validate(client.run(record["run_id"])["config"])
        for key, record in results["runs"].items()
    }


def _baselines(
    exp: Experiment,
    scale: Scale,
    seed: int,
    config: ExperimentConfig,
    state: dict[str, Any],
    pools: tuple[Dispatcher, Dispatcher],
    save: Callable[[], None],
    log: Callable[[str], None],
) -> None:
    """The baselines of `exp` not yet in the checkpoint, on its run's evaluation budget."""
    from gaitlab.app.baselines import run_baseline

    runs_pool, sine_pool = pools
    budget = max(state["runs"][exp.key]["evaluations"], 1)
    done = state["baselines"].setdefault(exp.key, {})
    open_floor = _config(
        scale,
        exp.preset,
        {**exp.overrides, "arena.wall_height": 0.0},
        seed,
        f"reproduce-{exp.key}-open",
    )
    for method, n, cfg, pool in (
        ("reference", 1, config, sine_pool),
        ("reference_open", 1, open_floor, sine_pool),
        ("random", budget, config, runs_pool),
        ("cma", budget, config, sine_pool),
    ):
        if method in done:
            continue
        name = method.removesuffix("_open")
        outcome = run_baseline(name, cfg, n, seed, dispatcher=pool)
        done[method] = outcome.to_dict()
        save()
        log(
            f"[reproduce] {exp.key} {method}: {outcome.evaluations} evaluations, "
            f"best {_fmt(outcome.best_fitness)}, {_minutes(outcome.seconds)}"
        )


def reproduce(
    scale_name: str = "tiny",
    out: Path = Path("docs/results"),
    *,
    seeds: int = 5,
    seed: int = 1,
    settings: Settings | None = None,
    gif: bool = True,
    resume: bool = False,
    command: str | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run the whole reproduction; write out/results.json, out/README.md and the figures.

    After every run and baseline the progress is saved in out/checkpoint.json; with
    `resume`, the steps done there are kept and an interrupted run is resumed from its
    last generation in the database."""
    from core.settings import load_settings
    from dispatch.backends import LocalDispatcher
    from gaitlab.app.baselines import SINE_JOB_FUNCTION
    from gaitlab.app.reader import RunReader
    from gaitlab.wiring.database import open_database

    scale = SCALES[scale_name]
    settings = settings or load_settings()
    settings.home.mkdir(parents=True, exist_ok=True)
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    sessions = open_database(settings.database)
    workers = settings.local_workers or os.cpu_count() or 1
    started = time.monotonic()
    checkpoint = out / CHECKPOINT
    state = _load_checkpoint(
        checkpoint, {"scale": scale.name, "seed": seed, "seeds": seeds}, resume
    )
    elapsed = float(state.get("wall_seconds") or 0.0)

    def save() -> None:
        state["wall_seconds"] = elapsed + time.monotonic() - started
        _save(checkpoint, state)

    per_episode = measure_episode_seconds()
    plan = estimate(scale, seeds, seed, episode_seconds=per_episode, workers=workers)
    stored = state.get("estimate")
    if stored and [list(r) for r in stored["rows"]] == [list(r) for r in plan["rows"]]:
        plan = stored  # the estimate made before the first step, not after the crash
    state["estimate"] = plan
    done_steps = len(state["runs"]) + sum(len(v) for v in state["baselines"].values())
    done_steps += sum(len(v) for v in state["sync_runs"].values())
    log(
        f"[reproduce] scale {scale.name}: {plan['episodes']} episodes, estimated "
        f"{_minutes(plan['seconds'])} on {workers} workers ({per_episode:.2f} s per 10 s "
        "episode measured)" + (f"; resuming with {done_steps} steps done" if done_steps else "")
    )

    runs_pool = LocalDispatcher(settings.local_workers, max_attempts=3)
    sine_pool = LocalDispatcher(
        settings.local_workers, max_attempts=3, job_function=SINE_JOB_FUNCTION
    )
    client = RunReader(sessions)
    configs: dict[str, ExperimentConfig] = {}
    # The checkpoint's records are the results' records: one dict, saved after each step.
    results: dict[str, Any] = {"runs": state["runs"], "baselines": state["baselines"]}
    try:
        for exp in experiments(scale):
            config = _config(scale, exp.preset, exp.overrides, seed, f"reproduce-{exp.key}")
            configs[exp.key] = config
            if exp.key in state["runs"]:
                _check_kept(client, state["runs"][exp.key], config, exp.key, checkpoint)
            else:
                log(f"[reproduce] {exp.key}: running")
                run_id, status, wall = _drive_or_resume(
                    sessions, settings, runs_pool, exp.preset, config, state, exp.key, save, log
                )
                record = _run_record(client, run_id, status, wall, config)
                state["runs"][exp.key] = replace(record, title=exp.title).to_dict()
                state["pending"] = None
                save()
                log(
                    f"[reproduce] {exp.key}: run {run_id} {status}, {record.evaluations} "
                    f"evaluations, best {_fmt(record.best_fitness)}, {_minutes(wall)}"
                )
            if exp.baselines:
                _baselines(exp, scale, seed, config, state, (runs_pool, sine_pool), save, log)
        # sync: the fixed program is this reproduction's crab-walk champion.
        pair = _champion_pair(sessions, state["runs"]["crab-walk"]["run_id"])
        if pair is not None:
            program = f"; function-set {pair['function_set']}\n" + "\n".join(pair["programs"])
            for model in ("steady", "generational"):
                for s in range(seed, seed + seeds):
                    config = _sync_config(scale, program, model, s)
                    step = f"sync-{model}-s{s}"
                    kept = [r for r in state["sync_runs"][model] if r["config"]["seed"] == s]
                    if kept:
                        _check_kept(client, kept[0], config, step, checkpoint)
                        continue
                    run_id, status, wall = _drive_or_resume(
                        sessions, settings, runs_pool, "sync", config, state, step, save, log
                    )
                    record = _run_record(client, run_id, status, wall, config)
                    state["sync_runs"][model].append(record.to_dict())
                    state["pending"] = None
                    save()
                    final = record.curve[-1].best_s if record.curve else None
                    log(
                        f"[reproduce] sync {model} seed {s}: run {run_id}, "
                        f"{record.evaluations} evaluations, final {_fmt(final)}"
                    )
            results["sync"] = {
                "original": pair["fitness"],
                "seeds": list(range(seed, seed + seeds)),
                "runs": state["sync_runs"],
            }
        else:
            results["sync"] = None
        results.update(
            scale={"name": scale.name, "description": scale.description},
            scale_ratio=_scale_ratio(scale, configs),
            estimate={k: v for k, v in plan.items() if k != "rows"} | {"rows": plan["rows"]},
            machine=f"{platform.machine()}, {workers} workers",
            command=command
            or f"gaitlab reproduce --scale {scale.name} --out {out} --seeds {seeds}",
            database=settings.database,
            out=str(out),
        )
        _measure_runs(results, sessions, client, configs)
        _draw(results, sessions, client, configs, out, gif=gif, gif_fps=scale.gif_fps, log=log)
    finally:
        client.close()
        runs_pool.close()
        sine_pool.close()
    results["wall_seconds"] = elapsed + time.monotonic() - started
    results["finished_at"] = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    _finish(results, out, configs)
    checkpoint.unlink(missing_ok=True)
    log(f"[reproduce] wrote {out / 'README.md'} in {_minutes(results['wall_seconds'])}")
    return results


def redraw(
    out: Path = Path("docs/results"),
    *,
    settings: Settings | None = None,
    gif: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Redraw every figure of a finished reproduction from the database, then refill
    results.json and README.md (the baselines, which are not runs, come from results.json)."""
    from core.settings import load_settings
    from gaitlab.app.reader import RunMissing, RunReader
    from gaitlab.wiring.database import open_database

    out = Path(out)
    source = out / "results.json"
    if not source.exists():
        raise FileNotFoundError(
            f"{source} does not exist: run `gaitlab reproduce --out {out}` first"
        )
    results: dict[str, Any] = json.loads(source.read_text())
    settings = settings or load_settings()
    sessions = open_database(settings.database)
    client = RunReader(sessions)
    try:
        try:
            configs = _configs_of(results, client)
        except RunMissing as error:
            raise LookupError(
                f"{source} names runs that are not in {settings.database} ({error}); set "
                "GAITLAB_HOME or GAITLAB_DATABASE_URL to the reproduction's database"
            ) from None
        _measure_runs(results, sessions, client, configs)
        scale = SCALES[results["scale"]["name"]]
        _draw(results, sessions, client, configs, out, gif=gif, gif_fps=scale.gif_fps, log=log)
    finally:
        client.close()
    results["redrawn_at"] = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    results["out"] = str(out)
    _finish(results, out, configs)
    log(f"[report] redrew the figures and wrote {out / 'README.md'}")
    return results
