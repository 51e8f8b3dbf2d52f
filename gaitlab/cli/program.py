"""`gaitlab program`: make a random EA-f individual, convert a program file to LISP/Python/C."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from evolution.exceptions import (
    ProgramSyntaxError,
    SyncSpecError,
    UnknownFunctionSetError,
)
from evolution.export import export_lisp, export_pair
from evolution.functions import DEFAULT_FUNCTION_SET, get_function_set
from evolution.lisp import read_program_file
from evolution.operators import random_program
from evolution.sync import parse_sync_spec

__all__ = ["register"]

# Malformed input (a usage error, as click counts them) exits with 2.
EXIT_BAD_INPUT = 2

program_app = typer.Typer(
    name="program",
    help="EA-f programs: generate one at random, or export a program file.",
    no_args_is_help=True,
    rich_markup_mode=None,
)


class ExportFormat(StrEnum):
    lisp = "lisp"
    python = "python"
    c = "c"


def _fail(message: str) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(EXIT_BAD_INPUT)


@program_app.command(
    "random",
    help=(
        "Print a random EA-f individual (one tree per leg segment, ramped half-and-half) "
        "as a LISP program file.\n\nExample:\n\n  gaitlab program random --seed 7 --depth 4"
    ),
)
def random_command(
    seed: Annotated[int, typer.Option(help="seed of the random generator", min=0)],
    depth: Annotated[int, typer.Option(help="maximum initial depth", min=1, max=10)] = 5,
    min_depth: Annotated[int, typer.Option(help="minimum initial depth", min=1, max=10)] = 2,
    segments: Annotated[int, typer.Option(help="trees (leg segments)", min=1, max=3)] = 3,
    function_set: Annotated[str, typer.Option(help="function set name")] = DEFAULT_FUNCTION_SET,
) -> None:
    try:
        fs = get_function_set(function_set)
    except UnknownFunctionSetError as exc:
        raise _fail(str(exc)) from None
    rng = np.random.default_rng(seed)
    trees = random_program(rng, fs, segments, min(min_depth, depth), depth, (-1.0, 1.0))
    typer.echo(export_lisp(trees), nl=False)


@program_app.command(
    "export",
    help=(
        "Convert a LISP program file (one s-expression per segment, ';' comments, an "
        "optional (sync ...) form) to LISP, a numpy-only Python module or a C function.\n\n"
        "SYNC is four comma-separated dir:phase items for legs FL,FR,BL,BR: dir + or -, "
        "phase a fraction or decimal in [0, 1).\n\nExample:\n\n"
        "  gaitlab program export gait.lisp --format c --main "
        '--sync "+:0,+:1/2,-:1/4,-:3/4" > gait.c'
    ),
)
def export_command(
    file: Annotated[Path, typer.Argument(help="LISP program file ('-' for stdin)")],
    format: Annotated[  # noqa: A002 - the option's name
        ExportFormat, typer.Option("--format", "-f", help="output language")
    ] = ExportFormat.lisp,
    main: Annotated[bool, typer.Option(help="C only: add a main() printing the targets")] = False,
    sync: Annotated[str | None, typer.Option(help="leg sync, e.g. '+:0,+:1/2,-:1/4,-:3/4'")] = None,
    period: Annotated[float, typer.Option(help="gait period T, s", min=0.01)] = 1.0,
    function_set: Annotated[
        str | None, typer.Option(help="function set (default: the file's header)")
    ] = None,
) -> None:
    try:
        text = typer.get_text_stream("stdin").read() if str(file) == "-" else file.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise _fail(f"{file}: cannot read: {exc}") from None
    try:
        parsed = read_program_file(text, function_set=function_set)
    except ProgramSyntaxError as exc:
        raise _fail(f"{file}:{exc.line}:{exc.column}: {exc.reason}") from None
    except UnknownFunctionSetError as exc:
        raise _fail(str(exc)) from None
    reversed_, phases = parsed.sync or ((False,) * 4, (0.0,) * 4)
    if sync is not None:
        try:
            reversed_, phases = parse_sync_spec(sync)
        except SyncSpecError as exc:
            raise _fail(f"--sync column {exc.column}: {exc.reason}") from None
    output = export_pair(format.value, parsed.programs, reversed_, phases, period=period, main=main)
    typer.echo(output, nl=False)


def register(app: typer.Typer) -> None:
    app.add_typer(program_app, name="program")
