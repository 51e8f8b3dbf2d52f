"""CLI to manage runs over the API: `pause`, `resume`, `cancel`, `delete`, `tag`, `export`."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from gaitlab.app.client import ClientError
from gaitlab.cli.service import ApiOption, JsonOption, LocalOption, _client, _echo_json, _fail

__all__ = ["register"]

RunArg = Annotated[int, typer.Argument(help="the run's id")]
ReasonOption = Annotated[str | None, typer.Option(help="kept as the run's reason")]


def _change(run_id: int, action: str, reason: str | None, api: str | None, local: bool) -> None:
    try:
        with _client(api, local) as client:
            run = client.change(run_id, action, reason=reason)
    except ClientError as error:
        raise _fail(str(error)) from None
    typer.echo(f"run {run['id']} {run['status']}: {run['name']}")


def pause(
    run_id: RunArg, reason: ReasonOption = None, api: ApiOption = None, local: LocalOption = False
) -> None:
    """Pause a queued or running run; its coordinator stops at the next lease renewal.

    Example: gaitlab pause 7 --reason "freeing the fleet"
    """
    _change(run_id, "pause", reason, api, local)


def resume(
    run_id: RunArg, reason: ReasonOption = None, api: ApiOption = None, local: LocalOption = False
) -> None:
    """Queue a paused run again: a coordinator continues it after its last generation.

    Example: gaitlab resume 7
    """
    _change(run_id, "resume", reason, api, local)


def cancel(
    run_id: RunArg, reason: ReasonOption = None, api: ApiOption = None, local: LocalOption = False
) -> None:
    """Cancel a queued, running or paused run for good; its results stay readable.

    Example: gaitlab cancel 7 --reason "wrong preset"
    """
    _change(run_id, "cancel", reason, api, local)


def delete(
    run_ids: Annotated[list[int], typer.Argument(help="the runs' ids")],
    api: ApiOption = None,
    local: LocalOption = False,
    as_json: JsonOption = False,
) -> None:
    """Delete runs and everything they own; running runs are refused (pause them first).

    Exits 1 when a run could not be deleted (running, or no such run).

    Example: gaitlab delete 12 13 14
    """
    try:
        with _client(api, local) as client:
            result = client.delete(run_ids)
    except ClientError as error:
        raise _fail(str(error)) from None
    if as_json:
        _echo_json(result)
    else:
        if result["deleted"]:
            typer.echo("deleted " + " ".join(str(i) for i in result["deleted"]))
        if result["running"]:
            typer.echo(
                "refused (running; pause or cancel first) "
                + " ".join(str(i) for i in result["running"]),
                err=True,
            )
        if result["missing"]:
            typer.echo("no such run " + " ".join(str(i) for i in result["missing"]), err=True)
    if result["running"] or result["missing"]:
        raise typer.Exit(1)


def tag(
    run_id: RunArg,
    add: Annotated[list[str] | None, typer.Option("--add", "-a", help="a tag to add")] = None,
    remove: Annotated[
        list[str] | None, typer.Option("--remove", "-r", help="a tag to remove")
    ] = None,
    note: Annotated[
        str | None, typer.Option(help='the run\'s note (replaces it; "" removes it)')
    ] = None,
    api: ApiOption = None,
    local: LocalOption = False,
) -> None:
    """Add or remove a run's tags and set its note; with no option, print them.

    Example: gaitlab tag 7 --add seeds --add crab --remove draft --note "baseline, 5 seeds"
    """
    try:
        with _client(api, local) as client:
            run = client.run(run_id)
            tags = None
            if add or remove:
                gone = set(remove or [])
                tags = [t for t in [*run["tags"], *(add or [])] if t not in gone]
            if tags is not None or note is not None:
                run = client.label(run_id, tags=tags, note=note or None, clear_note=note == "")
    except ClientError as error:
        raise _fail(str(error)) from None
    typer.echo(f"run {run['id']} tags: {' '.join(run['tags']) or '-'}")
    if run.get("note"):
        typer.echo(f"note: {run['note']}")


def export(
    run_id: RunArg,
    what: Annotated[str, typer.Option(help="generations or evaluations")] = "generations",
    fmt: Annotated[str, typer.Option("--format", help="csv or jsonl")] = "csv",
    out: Annotated[Path | None, typer.Option(help="write to this file (default: stdout)")] = None,
    api: ApiOption = None,
    local: LocalOption = False,
) -> None:
    """Download a run's generations or evaluations as CSV or JSON lines, streamed.

    Example: gaitlab export 7 --what evaluations --format csv --out run-7-evaluations.csv
    """
    if what not in ("generations", "evaluations"):
        raise _fail(f"unknown --what {what!r}: use generations or evaluations")
    if fmt not in ("csv", "jsonl"):
        raise _fail(f"unknown format {fmt!r}: use csv or jsonl")
    try:
        with _client(api, local) as client:
            if out is None:
                client.download(run_id, what, fmt, sys.stdout.buffer)
                return
            partial = out.with_name(out.name + ".part")
            with partial.open("wb") as handle:
                size = client.download(run_id, what, fmt, handle)
            partial.replace(out)
    except ClientError as error:
        if out is not None:
            out.with_name(out.name + ".part").unlink(missing_ok=True)
        raise _fail(str(error)) from None
    except OSError as error:
        raise _fail(f"cannot write {out}: {error.strerror}") from None
    typer.echo(f"wrote {out} ({size} bytes)")


def register(app: typer.Typer) -> None:
    for command in (pause, resume, cancel, delete, tag, export):
        app.command(command.__name__)(command)
