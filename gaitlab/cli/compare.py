"""CLI `gaitlab compare`: several runs, or one experiment's seeds, as one PNG figure."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gaitlab.app.client import ClientError
from gaitlab.cli.service import ApiOption, JsonOption, LocalOption, _client, _echo_json, _fail

__all__ = ["register"]


def compare(
    run_ids: Annotated[list[int] | None, typer.Argument(help="the runs' ids")] = None,
    experiment: Annotated[
        int | None,
        typer.Option(help="a run: compare every run of its preset and config (its seeds)"),
    ] = None,
    out: Annotated[Path, typer.Option(help="the PNG to write")] = Path("compare.png"),
    axis: Annotated[str, typer.Option(help="generation or evaluations")] = "generation",
    api: ApiOption = None,
    local: LocalOption = False,
    as_json: JsonOption = False,
) -> None:
    """Overlay runs' fitness, tree-size and evaluation curves, with their mean and min-max
    band, and their champions side by side, in one figure; print what differs.

    Example: gaitlab compare 1 2 3 --out compare.png (or: gaitlab compare --experiment 1)
    """
    from gaitlab.app.compare import write_comparison

    if axis not in ("generation", "evaluations"):
        raise _fail(f"unknown axis {axis!r}: use generation or evaluations")
    if not run_ids and experiment is None:
        raise _fail("give run ids, or --experiment RUN_ID")
    try:
        with _client(api, local) as client:
            comparison = client.compare(run_ids, experiment=experiment)
    except ClientError as error:
        raise _fail(str(error)) from None
    if as_json:
        _echo_json(comparison)
        return
    try:
        write_comparison(comparison, out, axis=axis)
    except OSError as error:
        raise _fail(f"cannot write {out}: {error.strerror}") from None
    ids = " ".join(str(r["id"]) for r in comparison["runs"])
    typer.echo(f"runs {ids}; configs differ in: {', '.join(comparison['differing']) or '-'}")
    typer.echo(f"wrote {out}")


def register(app: typer.Typer) -> None:
    app.command("compare")(compare)
