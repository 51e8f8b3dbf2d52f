"""`gaitlab eval`: run one episode in the simulator, print it, render it."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from body.exceptions import GaitlabError

__all__ = ["parse_sync_spec", "register"]

_EVAL_HELP = """Evaluate one gait in a fresh simulated world and report its fitness.

Examples:

  gaitlab eval --task crab-walk --gait reference --json

  gaitlab eval --task lizard-walk --video walk.mp4 --plot walk.png

  gaitlab eval --task crab-walk --program champion.lisp --sync "+:0,+:1/2,-:1/4,-:3/4"
"""


class UsageError(GaitlabError):
    """Bad input from the command line: reported in one line, exit status 2."""


def parse_sync_spec(spec: str) -> tuple[list[bool], list[float]]:
    """The sync grammar of evolution.sync (the one parser), as a one-line usage error.

    "dir:phase" x 4 (legs FL,FR,BL,BR), e.g. "+:0,+:1/2,-:1/4,-:3/4"; "-" means reversed,
    phases are fractions or decimals in [0, 1).
    """
    from evolution.exceptions import SyncSpecError
    from evolution.sync import parse_sync_spec as parse

    try:
        reversed_, phases = parse(spec)
    except SyncSpecError as error:
        raise UsageError(f"bad --sync {spec!r}: {error}") from None
    return list(reversed_), list(phases)


def _import_pybullet_quietly() -> None:
    """PyBullet prints a build-time banner on stderr at import; an error must be one line."""
    if "pybullet" in sys.modules:
        return
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            import pybullet  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def _program_pair(program: Path, sync: str | None, function_set: str | None) -> Any:
    """The pair of a program file with --sync, or with the file's own (sync ...)."""
    from evolution.config import ProgramsConfig
    from evolution.lisp import format_tree, read_program_file
    from evolution.records import Pair

    given = None if sync is None else parse_sync_spec(sync)  # --sync wins over the file's form
    try:
        text = program.read_text()
    except OSError as exc:
        raise UsageError(f"cannot read program file {program}: {exc.strerror}") from None
    # One function set for parsing and evaluating: --function-set, else the default; a file
    # whose header declares another set is refused by the parser with a clear message.
    chosen = function_set or ProgramsConfig().function_set
    try:
        parsed = read_program_file(text, function_set=chosen)
    except (ValueError, KeyError) as exc:  # syntax, unknown function set, bad tree
        message = exc.args[0] if exc.args else str(exc)
        raise UsageError(f"bad program file {program}: {message}") from None
    if given is not None:
        reversed_, phases = given
    elif parsed.sync is not None:
        reversed_, phases = list(parsed.sync[0]), list(parsed.sync[1])
    else:
        raise UsageError(
            f'{program} has no (sync ...) form: give --sync (e.g. "+:0,+:1/2,-:1/4,-:3/4")'
        )
    programs = tuple(format_tree(tree) for tree in parsed.programs)
    return Pair(programs, parsed.function_set, tuple(reversed_), tuple(phases))


def eval_command(
    task: Annotated[
        str, typer.Option(help="task preset: one-leg, two-legs, crab-walk, lizard-walk")
    ] = "crab-walk",
    robot: Annotated[str | None, typer.Option(help="crab or lizard (default: the task's)")] = None,
    gait: Annotated[
        str, typer.Option(help="reference (the robot's hand-written gait), rest or zero")
    ] = "reference",
    targets: Annotated[
        Path | None, typer.Option(help="raw target array, steps x 12 (.npy)")
    ] = None,
    program: Annotated[
        Path | None, typer.Option(help="LISP file: one program per leg segment")
    ] = None,
    sync: Annotated[
        str | None,
        typer.Option(help='with --program: "dir:phase" x 4, e.g. "+:0,+:1/2,-:1/4,-:3/4"'),
    ] = None,
    period: Annotated[float, typer.Option(help="gait period T for --program, s")] = 1.0,
    function_set: Annotated[str | None, typer.Option(help="function set of --program")] = None,
    duration: Annotated[float | None, typer.Option(help="episode length, s (default 10)")] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="print the EpisodeResult as JSON")
    ] = False,
    video: Annotated[Path | None, typer.Option(help="write an MP4 of the episode")] = None,
    gif: Annotated[Path | None, typer.Option(help="write an animated GIF of the episode")] = None,
    plot: Annotated[
        Path | None, typer.Option(help="write trajectory + distance plots (PNG)")
    ] = None,
    fps: Annotated[float, typer.Option(help="video frames per second")] = 30.0,
    width: Annotated[int, typer.Option(help="video width, px (even)")] = 480,
    height: Annotated[int, typer.Option(help="video height, px (even)")] = 360,
) -> None:
    try:
        _evaluate(**locals())
    except UsageError as exc:
        _fail(str(exc))


def _evaluate(
    *,
    task: str,
    robot: str | None,
    gait: str,
    targets: Path | None,
    program: Path | None,
    sync: str | None,
    period: float,
    function_set: str | None,
    duration: float | None,
    as_json: bool,
    video: Path | None,
    gif: Path | None,
    plot: Path | None,
    fps: float,
    width: int,
    height: int,
) -> None:
    import numpy as np
    from pydantic import ValidationError

    _import_pybullet_quietly()

    from core.records import EvaluationSetup
    from sim.exceptions import TargetsError, UnknownTaskError
    from sim.recording import plot_episode, write_gif, write_video
    from sim.reference import GAITS, reference_targets
    from sim.robot import rest_targets
    from sim.runner import run_episode
    from sim.tasks import DEFAULT_ROBOT_FOR_TASK, task_by_name

    try:
        task_by_name(task)
    except UnknownTaskError as exc:
        raise UsageError(str(exc)) from None
    kind = robot or DEFAULT_ROBOT_FOR_TASK[task]
    if kind not in GAITS:
        raise UsageError(f"unknown robot {kind!r}; known robots: {', '.join(GAITS)}")
    try:  # the same setup a worker's job and POST /evaluate evaluate
        setup = EvaluationSetup.for_task(
            task,
            robot=kind,
            sim=None if duration is None else {"duration": duration},
            period=period,
        )
    except ValidationError as exc:
        raise UsageError(f"bad setting: {exc.errors()[0]['msg']}") from None
    robot_config, task_config, sim = setup.robot, setup.task, setup.sim
    if sum(x is not None for x in (targets, program)) > 1:
        raise UsageError("give at most one of --targets and --program")
    if targets is not None:
        try:
            array = np.load(targets, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise UsageError(f"cannot read targets {targets}: {exc}") from None
    elif program is not None:
        array = setup.targets(_program_pair(program, sync, function_set))
    elif gait == "reference":
        array = reference_targets(kind, sim)
    elif gait == "rest":
        array = np.tile(rest_targets(robot_config), (sim.steps, 1))
    elif gait == "zero":
        array = np.zeros((sim.steps, 12))
    else:
        raise UsageError(f"unknown gait {gait!r}; known gaits: reference, rest, zero")
    record = any(x is not None for x in (video, gif))
    try:
        result = run_episode(array, **setup.episode(), record=record)
    except TargetsError as exc:
        raise UsageError(str(exc)) from None
    # Checked here rather than by typer, so that the error is one line like the others.
    if not 0.1 <= fps <= 240:
        raise UsageError(f"--fps must be in [0.1, 240], got {fps}")
    for name, size in (("--width", width), ("--height", height)):
        if not 16 <= size <= 4096 or size % 2:
            raise UsageError(f"{name} must be even and in [16, 4096], got {size}")
    for path in (video, gif, plot):
        if path is not None and not path.parent.is_dir():
            raise UsageError(f"cannot write {path}: no directory {path.parent}")
    try:
        if video is not None:
            write_video(
                result,
                video,
                robot=robot_config,
                task=task_config,
                fps=fps,
                width=width,
                height=height,
            )
        if gif is not None:
            write_gif(result, gif, robot=robot_config, task=task_config)
        if plot is not None:
            plot_episode(result, plot, task=task_config)
    except OSError as exc:
        raise UsageError(f"cannot write {exc.filename or 'output'}: {exc.strerror}") from None
    if as_json:
        typer.echo(json.dumps(result.to_dict(), allow_nan=False))
        return
    _summary(result.to_dict(), task)


def _summary(result: dict[str, Any], task: str) -> None:
    out = sys.stdout
    out.write(
        f"{result['robot']} {task}: {result['status']}"
        f"{' (' + result['reason'] + ')' if result['reason'] else ''}\n"
    )
    out.write(
        f"  fitness {result['fitness']:.4f}  ("
        + ", ".join(f"{k} {v:.4f}" for k, v in result["terms"].items())
        + ")\n"
    )
    out.write(
        f"  covered {result['distance']:.3f} m along the course, "
        f"{result['distance_straight']:.3f} m straight; mean height "
        f"{result['mean_height']:.4f} m; flipped {result['flipped']}\n"
    )
    out.write(f"  {result['steps']} steps in {result['seconds']:.2f} s\n")


def register(app: typer.Typer) -> None:
    """Add the simulator commands to the gaitlab CLI."""
    app.command("eval", help=_EVAL_HELP)(eval_command)
