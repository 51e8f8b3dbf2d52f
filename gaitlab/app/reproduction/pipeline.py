"""The reproduction part by part, each part's results written as soon as it finishes, and
the redraw of the figures and README from what docs/results holds."""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from core.config import ExperimentConfig
from gaitlab.app.reproduction import figures, verdicts
from gaitlab.app.reproduction.against import AGAINST, load_against
from gaitlab.app.reproduction.drive import CHECKPOINT, KEPT, _load_checkpoint, _save
from gaitlab.app.reproduction.measure import (
    _champion_pair,
    _gif,
    _measure_run,
    _sync_record,
    measure_episode_seconds,
)
from gaitlab.app.reproduction.parts import (
    MODELS,
    Part,
    estimate,
    part_seeds,
    resolve_parts,
    steps,
)
from gaitlab.app.reproduction.plan import SCALES, _run_config, experiments
from gaitlab.app.reproduction.render import render_readme
from gaitlab.app.reproduction.results import (
    RESULTS,
    ResultsError,
    all_parts,
    check_key,
    load_results,
    new_results,
)
from gaitlab.app.reproduction.steps import Context, crab_champion, run_step, sync_program
from gaitlab.app.reproduction.text import minutes
from gaitlab.app.reproduction.tips import measure_tips
from gaitlab.app.reproduction.walks import draw_walks

if TYPE_CHECKING:
    from core.settings import Settings

__all__ = ["readme_of", "redraw", "reproduce"]


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")


def _gif_maker(scale_name: str, enabled: bool) -> Callable[[Mapping[str, Any], Path], Path] | None:
    """Renders a champion's GIF from its figure source (config and champion), or None."""
    if not enabled:
        return None
    fps = SCALES[scale_name].gif_fps

    def make(source: Mapping[str, Any], path: Path) -> Path:
        config = ExperimentConfig.model_validate(source["config"])
        return _gif(config, source["champion"], path, fps)

    return make


def _finish(results: dict[str, Any], out: Path) -> None:
    """Judge the findings, targets and ablation; draw the crab over the generations;
    write results.json and the README (beside the other scale's, if set against one)."""
    band = verdicts.judge_results(results)
    if any(name.startswith("ablation-") for name in results["parts"]):
        figures.draw_ablation(out, results["ablation"], band)
    draw_walks(out, results)
    if all(p.name in results["parts"] for p in all_parts(results)):
        results.pop("legacy", None)  # every part has run under this plan
    other = load_against(results, out)
    _save(out / RESULTS, results)
    (out / "README.md").write_text(render_readme(results, out, other))


def readme_of(out: Path) -> str:
    """The README of `out`'s results.json, judged by today's criteria; nothing is written
    and no database is needed (results written before parts keep their figures)."""
    results = load_results(Path(out) / RESULTS)
    verdicts.judge_results(results)
    return render_readme(results, Path(out), load_against(results, Path(out)))


def _merge(
    ctx: Context, part: Part, records: Mapping[str, dict[str, Any]], out: Path, gif: bool
) -> None:
    """Measure a finished part's records, draw its figures, and put them into the results."""
    results = ctx.results
    by_step = {s.id: s for s in steps(ctx.scale, part, ctx.seeds)}
    if part.kind == "runs":
        exps = {e.key: e for e in experiments(ctx.scale)}
        for key in part.keys:
            entry: dict[str, Any] = {"title": exps[key].title, "part": part.name, "runs": []}
            sources = []
            for step_id, record in records.items():
                if by_step[step_id].key != key:
                    continue
                config = _run_config(ctx.scale, exps[key], by_step[step_id].seed)
                if KEPT in record and "measured" in record[KEPT]:
                    data, source = record[KEPT]["measured"], record[KEPT]["source"]
                else:  # a step saved before steps kept their measures: its database
                    data, source = _measure_run(
                        ctx.sessions, ctx.client, record, config, exps[key].title
                    )
                entry["runs"].append(data)
                sources.append(source)
            maker = _gif_maker(ctx.scale.name, gif and exps[key].gif)
            figures.draw_experiment(out, key, entry, sources, gif=maker, tips=measure_tips)
            figures.write_sources(out, key, sources)  # with the leg tips drawn, if measured
            results["experiments"][key] = entry
    elif part.kind == "baselines":
        key = part.keys[0]
        base: dict[str, Any] = {}
        for step_id, record in records.items():
            method = by_step[step_id].method
            if method.startswith("reference"):
                base[method] = record
            else:
                base.setdefault(method, []).append(record)
        figures.draw_baselines(out, key, results["experiments"][key]["runs"], base)
        results["baselines"][key] = base
    else:
        assert part.sync is not None
        pair = crab_champion(ctx, part)
        runs: dict[str, list[dict[str, Any]]] = {m: [] for m in MODELS}
        for step_id, record in records.items():
            if KEPT in record and "sync" in record[KEPT]:
                kept = record[KEPT]["sync"]
            else:  # a step saved before steps kept their measures: its database
                kept = _sync_record(ctx.client, ctx.sessions, record, pair["fitness"], pair["sync"])
            runs[by_step[step_id].key].append(kept)
        sync = {
            "budget": part.sync.budget,
            "original": pair["fitness"],
            "original_sync": {k: pair["sync"].get(k) for k in ("reversed", "phases", "spec")},
            "program_run": pair["run_id"],
            "program": sync_program(pair),
            "seeds": part_seeds(part, ctx.seeds),
            "runs": runs,
        }
        figures.draw_sync(out, sync)
        results["sync"][str(part.sync.budget)] = sync


def _run_part(ctx: Context, part: Part, out: Path, gif: bool, plan: Mapping[str, Any]) -> None:
    """Every step of `part` (kept from the checkpoint where done), then its results."""
    ctx.log(
        f"[reproduce] part {part.name}: {plan['parts'][part.name]['episodes']} episodes, "
        f"estimated {minutes(plan['parts'][part.name]['seconds'])}"
    )
    pair = crab_champion(ctx, part) if part.kind == "sync" else None
    records = {s.id: run_step(ctx, part, s, pair) for s in steps(ctx.scale, part, ctx.seeds)}
    if part.kind == "baselines":
        wall = sum(float(r.get("seconds") or 0.0) for r in records.values())
    else:
        wall = sum(float(r.get("wall_seconds") or 0.0) for r in records.values())
    _merge(ctx, part, records, out, gif)
    ctx.results["parts"][part.name] = {
        "finished_at": _now(),
        "wall_seconds": wall,
        "estimate": {k: plan["parts"][part.name][k] for k in ("episodes", "seconds")},
    }
    ctx.results["wall_seconds"] = sum(p["wall_seconds"] for p in ctx.results["parts"].values())
    _finish(ctx.results, out)
    for step_id in records:
        ctx.state["steps"].pop(step_id, None)
    ctx.save()
    ctx.log(f"[reproduce] part {part.name} done in {minutes(wall)}: wrote {out / 'README.md'}")


def _check_needs(todo: Sequence[Part], results: Mapping[str, Any]) -> None:
    planned = set()
    for part in todo:
        for need in part.needs:
            if need not in results["parts"] and need not in planned:
                raise ResultsError(
                    f"part {part.name} needs part {need}: run --part {need} first (or both)"
                )
        planned.add(part.name)


def reproduce(
    scale_name: str = "tiny",
    out: Path = Path("docs/results"),
    *,
    parts: Sequence[str] | None = None,
    seeds: int = 5,
    seed: int = 1,
    settings: Settings | None = None,
    gif: bool = True,
    resume: bool = False,
    command: str | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run the parts named (all when None) that results.json does not have yet; after
    each, write out/results.json, out/README.md and its figures.

    After every run and baseline the progress is saved in out/checkpoint.json; with
    `resume`, the steps done there are kept and an interrupted run is resumed from its
    last generation in the database."""
    from core.settings import load_settings
    from dispatch.backends import LocalDispatcher
    from gaitlab.app.baselines import SINE_JOB_FUNCTION
    from gaitlab.app.reader import RunReader
    from gaitlab.wiring.database import open_database

    scale = SCALES[scale_name]
    todo = resolve_parts(scale, parts)
    key = {"scale": scale.name, "seed": seed, "seeds": seeds}
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    path = out / RESULTS
    results = load_results(path) if path.exists() else new_results(key, scale.description)
    check_key(results, key, path)
    _check_needs(todo, results)
    settings = settings or load_settings()
    settings.home.mkdir(parents=True, exist_ok=True)
    checkpoint = out / CHECKPOINT
    state = _load_checkpoint(checkpoint, key, resume)
    sessions = open_database(settings.database)
    workers = settings.local_workers or os.cpu_count() or 1
    started, elapsed = time.monotonic(), float(state.get("wall_seconds") or 0.0)

    def save() -> None:
        state["wall_seconds"] = elapsed + time.monotonic() - started
        _save(checkpoint, state)

    per_episode = measure_episode_seconds()
    plan = estimate(scale, seeds, seed, episode_seconds=per_episode, workers=workers)
    results["estimate"] = plan
    results.update(
        command=command or f"gaitlab reproduce --scale {scale.name} --out {out} --seeds {seeds}",
        machine=f"{platform.machine()}, {workers} workers",
        database=settings.database,
        out=str(out),
    )
    left = [p for p in todo if p.name not in results["parts"]]
    log(
        f"[reproduce] scale {scale.name}, parts {', '.join(p.name for p in left) or 'none'}: "
        f"{sum(plan['parts'][p.name]['episodes'] for p in left)} episodes, estimated "
        f"{minutes(sum(plan['parts'][p.name]['seconds'] for p in left))} on {workers} workers "
        f"({per_episode:.2f} s per 10 s episode measured)"
        + (f"; resuming with {len(state['steps'])} steps done" if state["steps"] else "")
    )
    ctx = Context(
        scale=scale,
        seeds=list(results["seeds"]),
        results=results,
        state=state,
        sessions=sessions,
        settings=settings,
        client=RunReader(sessions),
        runs_pool=LocalDispatcher(settings.local_workers, max_attempts=3),
        sine_pool=LocalDispatcher(
            settings.local_workers, max_attempts=3, job_function=SINE_JOB_FUNCTION
        ),
        checkpoint=checkpoint,
        save=save,
        log=log,
    )
    try:
        for part in todo:
            if part.name in results["parts"]:
                log(f"[reproduce] part {part.name}: done already ({path}), skipped")
                continue
            _run_part(ctx, part, out, gif, plan)
    finally:
        ctx.client.close()
        ctx.runs_pool.close()
        ctx.sine_pool.close()
    if not path.exists():
        _finish(results, out)  # nothing ran: the README still says what is planned
    checkpoint.unlink(missing_ok=True)
    return results


def _remeasure(results: dict[str, Any], out: Path, settings: Settings) -> None:
    """Format-1 results have no figure sources: measure every run again from its database."""
    from gaitlab.app.reader import RunMissing, RunReader
    from gaitlab.wiring.database import open_database

    sessions = open_database(settings.database)
    client = RunReader(sessions)
    try:
        for key, entry in results["experiments"].items():
            sources, runs = [], []
            for record in entry["runs"]:
                try:
                    stored = client.run(record["run_id"])["config"]
                except RunMissing as error:
                    raise LookupError(
                        f"{out / RESULTS} names runs that are not in {settings.database} "
                        f"({error}); set GAITLAB_HOME or GAITLAB_DATABASE_URL to the "
                        "reproduction's database"
                    ) from None
                config = ExperimentConfig.model_validate(stored)
                data, source = _measure_run(sessions, client, record, config, entry["title"])
                runs.append(data)
                sources.append(source)
            entry["runs"] = runs
            figures.write_sources(out, key, sources)
        crab = ((results["experiments"].get("crab-walk") or {}).get("runs") or [None])[0]
        pair = None if crab is None else _champion_pair(sessions, int(crab["run_id"]))
        for sync in results["sync"].values():
            if pair is None:
                break
            sync["original_sync"] = {k: pair["sync"].get(k) for k in ("reversed", "phases", "spec")}
            sync["runs"] = {
                model: [
                    _sync_record(client, sessions, r, sync["original"], pair["sync"]) for r in rs
                ]
                for model, rs in sync["runs"].items()
            }
    finally:
        client.close()


def redraw(
    out: Path = Path("docs/results"),
    *,
    settings: Settings | None = None,
    gif: bool = True,
    against: Path | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Redraw every figure and the README from results.json and the figures' sources in
    `out`; results written before parts (no sources) are measured again from the database.
    `against`: another reproduction's folder, whose findings and targets the README sets
    beside these from now on (kept in results.json)."""
    from core.settings import load_settings

    out = Path(out)
    source = out / RESULTS
    if not source.exists():
        raise FileNotFoundError(
            f"{source} does not exist: run `gaitlab reproduce --out {out}` first"
        )
    results = load_results(source)
    if against is not None:
        if not (Path(against) / RESULTS).exists():
            raise FileNotFoundError(
                f"{Path(against) / RESULTS} does not exist: --against "
                "names a reproduction's folder (with results.json)"
            )
        results[AGAINST] = Path(os.path.relpath(Path(against).resolve(), out.resolve())).as_posix()
    if any(figures.read_sources(out, k) is None for k in results["experiments"]):
        _remeasure(results, out, settings or load_settings())
    for key, entry in results["experiments"].items():
        sources = figures.read_sources(out, key)
        if not sources:
            continue  # nothing to draw from: the record keeps its figures
        exp = next((e for e in experiments(SCALES[results["scale"]["name"]]) if e.key == key), None)
        maker = _gif_maker(results["scale"]["name"], gif and (exp is None or exp.gif))
        # Sources written before the leg tips were kept get them measured once (a real
        # episode of the stored champion) and written back: the next redraw needs no physics.
        if figures.draw_experiment(out, key, entry, sources, gif=maker, tips=measure_tips):
            figures.write_sources(out, key, sources)
    for key, base in results["baselines"].items():
        runs = (results["experiments"].get(key) or {}).get("runs") or []
        if runs and base.get("random"):
            figures.draw_baselines(out, key, runs, base)
    for sync in results["sync"].values():
        figures.draw_sync(out, sync)
    results["redrawn_at"] = _now()
    _finish(results, out)
    log(f"[report] redrew the figures and wrote {out / 'README.md'}")
    return results
