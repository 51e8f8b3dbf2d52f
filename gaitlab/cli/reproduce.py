"""`gaitlab baseline` and `gaitlab reproduce`: the baselines and the thesis reproduction."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from core.config import ConfigError, parse_override

__all__ = ["register"]


def baseline(
    method: Annotated[str, typer.Argument(help="random, cma or reference")],
    task: Annotated[str, typer.Option(help="crab-walk, lizard-walk, one-leg, two-legs")] = (
        "crab-walk"
    ),
    evaluations: Annotated[int, typer.Option(min=1, help="evaluation budget")] = 100,
    seed: Annotated[int, typer.Option(help="random seed")] = 1,
    sets: Annotated[
        list[str] | None,
        typer.Option("--set", "-s", help="config override, e.g. --set sim.duration=2"),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the result as JSON")] = False,
) -> None:
    """Run one baseline on a task's fitness, through a local process pool.

    random: random programs and sync genomes as the engine draws generation 0;
    cma: CMA-ES over a bounded sine gait (amplitude, offset, phase per joint, one period);
    reference: the hand-written gait of sim.reference (one evaluation).

    Example: gaitlab baseline cma --task crab-walk --evaluations 500 --seed 3
    """
    from core.presets import build_preset
    from core.settings import load_settings
    from gaitlab.app.baselines import BASELINES, run_baseline

    if method not in BASELINES:
        typer.echo(f"error: unknown baseline {method!r}; use {', '.join(BASELINES)}", err=True)
        raise typer.Exit(2)
    try:
        overrides: dict[str, Any] = dict(parse_override(s) for s in sets or [])
        config = build_preset(task, {**overrides, "seed": seed})
    except ConfigError as error:  # every refused override, each named
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    settings = load_settings()
    result = run_baseline(method, config, evaluations, seed, workers=settings.local_workers)
    data = result.to_dict()
    if as_json:
        typer.echo(json.dumps(data, indent=2, default=str))
        return
    typer.echo(
        f"{method} on {task}: {data['evaluations']} evaluations, best fitness "
        f"{data['best_fitness']:.4f}, distance {data['distance'] or 0:.3f} m "
        f"in {config.sim.duration:g} s ({data['seconds']:.1f} s wall)"
    )


def reproduce_command(
    scale: Annotated[
        str,
        typer.Option(
            help="tiny (tests), small (2 cores, parts of 0-2 h), medium (the crab at five "
            "times small's generations, parts of 6-12 h), paper"
        ),
    ] = ("small"),
    out: Annotated[Path, typer.Option(help="folder for README.md, results.json, figures")] = (
        Path("docs/results")
    ),
    seeds: Annotated[
        int,
        typer.Option(
            min=1,
            help="seeds of the walks, the ablation, baselines and sync (sync: at least its "
            "plan's count: 10 for sync-240 at scale small)",
        ),
    ] = 5,
    seed: Annotated[int, typer.Option(help="the first seed (the single-seed experiments')")] = 1,
    part: Annotated[
        list[str] | None,
        typer.Option(
            "--part",
            help="run only this part (repeatable; also walks, baselines, sync, ablation, all); "
            "--estimate lists them",
        ),
    ] = None,
    parts_list: Annotated[
        str | None, typer.Option("--parts", help="parts to run, comma-separated")
    ] = None,
    gif: Annotated[bool, typer.Option(help="render the champions' GIFs")] = True,
    resume: Annotated[
        bool,
        typer.Option(
            help="keep the steps saved in OUT/checkpoint.json by an interrupted reproduction "
            "and resume its unfinished run from the database"
        ),
    ] = False,
    estimate_only: Annotated[
        bool,
        typer.Option("--estimate", help="print each part's planned episodes and time, run nothing"),
    ] = False,
) -> None:
    """Reproduce the thesis experiments through the real system and write the results.

    The reproduction runs in parts (--part NAME; all of them without it); a part already in
    OUT/results.json is skipped, and each part's results, figures and README land in OUT as
    soon as it finishes. Every run is a normal run in DATABASE_URL (default SQLite in
    $GAITLAB_HOME), driven by the coordinator with a local process pool; the baselines get
    the same budgets. Progress is saved after every step in OUT/checkpoint.json: after a
    crash, rerun with --resume. `gaitlab report --reproduction OUT` redraws every figure.

    Example: gaitlab reproduce --scale small --out docs/results --seeds 5 --part walks-crab
    """
    from gaitlab.app.reproduction import (
        SCALES,
        CheckpointError,
        ResultsError,
        estimate,
        measure_episode_seconds,
        reproduce,
        resolve_parts,
    )

    if scale not in SCALES:
        typer.echo(f"error: unknown scale {scale!r}; use {', '.join(SCALES)}", err=True)
        raise typer.Exit(2)
    requested = [*(part or []), *([parts_list] if parts_list else [])] or None
    try:
        chosen = resolve_parts(SCALES[scale], requested)
    except ValueError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    if estimate_only:
        import os

        from core.settings import load_settings
        from gaitlab.app.reproduction.text import minutes

        workers = load_settings().local_workers or os.cpu_count() or 1
        plan = estimate(
            SCALES[scale],
            seeds,
            seed,
            episode_seconds=measure_episode_seconds(),
            workers=workers,
            only=[p.name for p in chosen],
        )
        for name, info in plan["parts"].items():
            typer.echo(
                f"part {name:18s} {info['episodes']:>8d} episodes  {minutes(info['seconds']):>9s}"
            )
            for row, n in info["rows"]:
                typer.echo(f"    {row:40s} {n:>8d}")
        typer.echo(
            f"total {plan['episodes']} episodes of {plan['duration']:g} s at "
            f"{plan['episode_seconds']:.2f} s per 10 s episode on {plan['workers']} workers: "
            f"about {plan['seconds'] / 3600:.1f} h (plus pool start-up and GIF rendering)"
        )
        return
    command = f"gaitlab reproduce --scale {scale} --out {out} --seeds {seeds}"
    if seed != 1:
        command += f" --seed {seed}"
    try:
        reproduce(
            scale,
            out,
            parts=[p.name for p in chosen],
            seeds=seeds,
            seed=seed,
            gif=gif,
            resume=resume,
            command=command,
            log=lambda line: typer.echo(line),
        )
    except (CheckpointError, ResultsError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None


def register(app: typer.Typer) -> None:
    app.command("baseline")(baseline)
    app.command("reproduce")(reproduce_command)
