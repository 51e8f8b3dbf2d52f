"""`gaitlab run`: one experiment end to end on this machine, with a progress bar."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Annotated, Any

import typer

from core.config import ConfigError, ExperimentConfig, parse_override
from core.settings import load_settings
from evolution.records import Pair

__all__ = ["register", "run"]


def _config(preset: str, sets: list[str], seed: int | None, name: str | None) -> Any:
    from core.presets import build_preset

    overrides: dict[str, Any] = dict(parse_override(s) for s in sets)
    if seed is not None:
        overrides["seed"] = seed
    if name is not None:
        overrides["name"] = name
    return build_preset(preset, overrides)


def run(
    preset: Annotated[str, typer.Argument(help="demo, one-leg, two-legs, crab-walk, ...")] = "demo",
    sets: Annotated[
        list[str] | None,
        typer.Option("--set", "-s", help="override, e.g. --set programs.population=80"),
    ] = None,
    seed: Annotated[int | None, typer.Option(help="random seed (same seed, same run)")] = None,
    name: Annotated[str | None, typer.Option(help="a name for the run")] = None,
    backend: Annotated[str, typer.Option(help="local (process pool) or rq (REDIS_URL)")] = "local",
    resume: Annotated[
        int | None, typer.Option(help="continue run ID from its last generation")
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="folder for the champion's files (default var/runs/ID)")
    ] = None,
    render: Annotated[bool, typer.Option(help="render the champion's video and plots")] = True,
) -> None:
    """Run an experiment preset here, to the end, and show its champion.

    The run is stored in DATABASE_URL (default SQLite in $GAITLAB_HOME, ./var) and its
    pairs are evaluated by a local process pool, one process per core (GAITLAB_LOCAL_WORKERS
    to change). Ctrl-C stops it; `--resume ID` continues it exactly where it stopped.

    Example: gaitlab run crab-walk --set programs.population=80 --set generations=30 --seed 7
    """
    from db import queries
    from gaitlab.cli.progressbar import RunProgressBar
    from gaitlab.wiring.database import open_database
    from gaitlab.wiring.dispatcher import make_dispatcher
    from gaitlab.wiring.driving import create_run, drive_run, owner_id
    from gaitlab.wiring.exceptions import RunHeld, WiringError

    settings = load_settings()
    settings.home.mkdir(parents=True, exist_ok=True)
    sessions = open_database(settings.database)
    if resume is None:
        try:
            config = _config(preset, sets or [], seed, name)
        except ConfigError as error:  # every refused override, each named
            typer.echo(f"error: {error}", err=True)
            raise typer.Exit(2) from None
        run_id = create_run(sessions, config, preset)
    else:
        run_id = resume
        with sessions.begin() as session:
            row = queries.get_run(session=session, run_id=run_id)
            if row is None:
                typer.echo(f"error: no run {run_id} in {settings.database}", err=True)
                raise typer.Exit(2)
            config = ExperimentConfig.model_validate(row.config)
            if row.status in ("finished", "cancelled", "failed"):
                reason = f" ({row.reason})" if row.reason else ""
                typer.echo(
                    f"error: run {run_id} is {row.status}{reason}; nothing to resume", err=True
                )
                raise typer.Exit(2)
            if row.status == "paused":
                queries.request_status_change(session=session, run_id=run_id, action="resume")
    try:
        dispatcher = make_dispatcher(backend, settings, config.dispatch)
    except WiringError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    stopping = {"flag": False}

    def _stop(signum: int, frame: object) -> None:
        stopping["flag"] = True

    previous = signal.signal(signal.SIGINT, _stop)
    try:
        with RunProgressBar(config) as progress:
            status = drive_run(
                sessions,
                settings,
                dispatcher,
                run_id,
                owner=owner_id("run"),
                on_progress=progress.update,
                stop=lambda: stopping["flag"],
            )
    except RunHeld as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    finally:
        signal.signal(signal.SIGINT, previous)
        dispatcher.close()
    if status == "stopped":
        typer.echo(f"run {run_id} stopped; continue it with: gaitlab run --resume {run_id}")
        raise typer.Exit(130)
    _summary(sessions, run_id, config, status, out or settings.home / "runs" / str(run_id), render)
    if status != "finished":
        raise typer.Exit(1)


def _summary(sessions: Any, run_id: int, config: Any, status: str, out: Path, render: bool) -> None:
    from rich.console import Console
    from rich.table import Table

    from db import queries

    console = Console()
    with sessions.begin() as session:
        run_row = queries.get_run(session=session, run_id=run_id)
        champion = queries.get_champion(session=session, run_id=run_id)
        reason = run_row.reason if run_row is not None else None
        evaluations = run_row.evaluations_done if run_row is not None else 0
        hits = run_row.cache_hits if run_row is not None else 0
    console.print(f"run {run_id} [bold]{status}[/]" + (f": {reason}" if reason else ""))
    if champion is None:
        return
    out.mkdir(parents=True, exist_ok=True)
    result = champion.result or {}
    table = Table(title=f"champion of run {run_id} (generation {champion.generation})")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_row("fitness (lower is better)", f"{champion.fitness:.4f}")
    for key in ("distance", "mean_height"):
        if key in result:
            table.add_row(key.replace("_", " ") + " (m)", f"{float(result[key]):.3f}")
    for term, value in (result.get("terms") or {}).items():
        table.add_row(f"term: {term}", f"{float(value):.4f}")
    table.add_row("evaluations (cache hits)", f"{evaluations} ({hits})")
    console.print(table)
    sync = champion.sync or {}
    lisp = _champion_lisp(run_id, champion)
    (out / "champion.lisp").write_text(lisp)
    (out / "champion.json").write_text(
        json.dumps(
            {
                "run": run_id,
                "generation": champion.generation,
                "fitness": champion.fitness,
                "programs": champion.programs,
                "function_set": champion.function_set,
                "sync": sync,
                "result": result,
            },
            indent=2,
        )
    )
    console.print(lisp)
    files = [out / "champion.lisp", out / "champion.json"]
    if render:
        files += _render(config, champion, out, console)
    console.print("files: " + ", ".join(str(f) for f in files))


def _champion_lisp(run_id: int, champion: Any) -> str:
    """The champion as the API's LISP export: programs and their (sync ...) form."""
    from evolution.export import export_lisp
    from evolution.lisp import parse_tree

    pair = Pair.from_champion(champion)
    trees = [parse_tree(text, pair.function_set) for text in pair.programs]
    note = f"run {run_id} champion, generation {champion.generation}, "
    note += f"fitness {champion.fitness:.6g}"
    return export_lisp(trees, list(pair.reversed), list(pair.phases), comments=[note])


def _render(config: ExperimentConfig, champion: Any, out: Path, console: Any) -> list[Path]:
    """Re-run the champion in a fresh world and render it (the sim is deterministic)."""
    from core.records import EvaluationSetup
    from sim.recording import plot_episode, record_episode, write_video

    with console.status("rendering the champion's video"):
        targets = EvaluationSetup.from_config(config).targets(Pair.from_champion(champion))
        episode = record_episode(
            targets, robot=config.robot, arena=config.arena, task=config.task, sim=config.sim
        )
        video = out / "champion.mp4"
        plot = out / "champion.png"
        write_video(episode, video, robot=config.robot, task=config.task, arena=config.arena)
        plot_episode(
            episode, plot, task=config.task, arena=config.arena, title=f"champion of {config.name}"
        )
    return [video, plot]


def register(app: typer.Typer) -> None:
    app.command("run")(run)
