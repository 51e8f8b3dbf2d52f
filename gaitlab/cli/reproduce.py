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
    scale: Annotated[str, typer.Option(help="tiny (tests), small (2 cores, ~1-2 h), paper")] = (
        "small"
    ),
    out: Annotated[Path, typer.Option(help="folder for README.md, results.json, figures")] = (
        Path("docs/results")
    ),
    seeds: Annotated[int, typer.Option(min=1, help="seeds of each sync model")] = 5,
    seed: Annotated[int, typer.Option(help="seed of the other runs (and first sync seed)")] = 1,
    gif: Annotated[bool, typer.Option(help="render the champions' GIFs")] = True,
    resume: Annotated[
        bool,
        typer.Option(
            help="keep the steps saved in OUT/checkpoint.json by an interrupted reproduction "
            "and resume its unfinished run from the database"
        ),
    ] = False,
    estimate_only: Annotated[
        bool, typer.Option("--estimate", help="print the planned episodes and time, run nothing")
    ] = False,
) -> None:
    """Reproduce the thesis experiments through the real system and write the results.

    Every preset runs as a normal run in DATABASE_URL (default SQLite in $GAITLAB_HOME),
    driven by the coordinator with a local process pool; the baselines get the same
    budgets; docs/results/README.md is filled from the measured values. Progress is saved
    after every step in OUT/checkpoint.json: after a crash, rerun with --resume.
    `gaitlab report --reproduction OUT` redraws every figure from the database.

    Example: gaitlab reproduce --scale small --out docs/results --seeds 5
    """
    from gaitlab.app.reproduction import (
        SCALES,
        CheckpointError,
        estimate,
        measure_episode_seconds,
        reproduce,
    )

    if scale not in SCALES:
        typer.echo(f"error: unknown scale {scale!r}; use {', '.join(SCALES)}", err=True)
        raise typer.Exit(2)
    if estimate_only:
        import os

        from core.settings import load_settings

        workers = load_settings().local_workers or os.cpu_count() or 1
        plan = estimate(
            SCALES[scale], seeds, seed, episode_seconds=measure_episode_seconds(), workers=workers
        )
        for name, n in plan["rows"]:
            typer.echo(f"{name:32s} {n:>9d} episodes")
        typer.echo(
            f"total {plan['episodes']} episodes of {plan['duration']:g} s at "
            f"{plan['episode_seconds']:.2f} s per 10 s episode on {plan['workers']} workers: "
            f"about {plan['seconds'] / 60:.0f} min (plus pool start-up and GIF rendering)"
        )
        return
    command = f"gaitlab reproduce --scale {scale} --out {out} --seeds {seeds}"
    if seed != 1:
        command += f" --seed {seed}"
    try:
        reproduce(
            scale,
            out,
            seeds=seeds,
            seed=seed,
            gif=gif,
            resume=resume,
            command=command,
            log=lambda line: typer.echo(line),
        )
    except CheckpointError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None


def register(app: typer.Typer) -> None:
    app.command("baseline")(baseline)
    app.command("reproduce")(reproduce_command)
