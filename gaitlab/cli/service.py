"""CLI of the REST API: `serve` it, and `submit`, `runs`, `show`, `champion`, `replay`,
`report` as its clients (against a server, or --local against the database directly)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from core.settings import load_settings
from gaitlab.app.client import ClientError
from gaitlab.cli.clients import open_client as _client

__all__ = ["register"]

ApiOption = Annotated[
    str | None,
    typer.Option("--api", help="the API's URL (default $GAITLAB_API or http://127.0.0.1:8000)"),
]
LocalOption = Annotated[
    bool,
    typer.Option(
        "--local", help="read the local database (DATABASE_URL / GAITLAB_HOME), no server"
    ),
]
JsonOption = Annotated[bool, typer.Option("--json", help="print the API's JSON")]


def _fail(message: str) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(2)


def _echo_json(data: Any) -> None:
    typer.echo(json.dumps(data, indent=2))


def serve(
    host: Annotated[str, typer.Option(help="address to listen on")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port", min=1, max=65535)] = 8000,
    log_level: Annotated[str, typer.Option(help="uvicorn log level")] = "info",
) -> None:
    """Serve the REST API (uvicorn) on DATABASE_URL, migrating the database first.

    Submitted runs wait for a coordinator (`gaitlab scheduler`); with REDIS_URL set the
    champion videos and POST /evaluate are RQ jobs for `gaitlab worker`s, else they run in
    a small process pool inside the server. GAITLAB_API_TOKEN guards POST and DELETE.

    Example: GAITLAB_API_TOKEN=s3cret gaitlab serve --host 0.0.0.0 --port 8000
    """
    import uvicorn

    from db.migrate import upgrade

    settings = load_settings()
    settings.home.mkdir(parents=True, exist_ok=True)
    upgrade(settings.database)
    uvicorn.run("api.app:create_app", factory=True, host=host, port=port, log_level=log_level)


def submit(
    preset: Annotated[str, typer.Argument(help="demo, one-leg, two-legs, crab-walk, ...")],
    sets: Annotated[
        list[str] | None,
        typer.Option("--set", "-s", help="override, e.g. --set programs.population=80"),
    ] = None,
    seed: Annotated[int | None, typer.Option(help="random seed (same seed, same run)")] = None,
    name: Annotated[str | None, typer.Option(help="a name for the run")] = None,
    api: ApiOption = None,
    as_json: JsonOption = False,
) -> None:
    """Submit a run of a preset to the API; a coordinator picks it up.

    Example: gaitlab submit crab-walk --set programs.population=80 --set generations=30 --seed 7
    """
    from core.config import ConfigError, parse_override

    try:
        overrides = dict(parse_override(s) for s in sets or [])
    except ConfigError as error:
        raise _fail(str(error)) from None
    try:
        with _client(api) as client:
            run = client.submit(preset, overrides, seed=seed, name=name)
    except ClientError as error:
        raise _fail(str(error)) from None
    if as_json:
        _echo_json(run)
        return
    budget = run.get("evaluations_budget")
    length = (
        f"{run['generations_total']} generations"
        if budget is None
        else f"{budget} evaluations, at most {run['generations_total']} generations"
    )
    typer.echo(
        f"run {run['id']} {run['status']}: {run['name']} ({length}); "
        f"follow it with: gaitlab show {run['id']}"
    )


def _fitness(value: Any) -> str:
    return "-" if value is None else f"{float(value):.4f}"


def _progress(run: dict[str, Any]) -> str:
    """Where a run is: generations of its total, or, for a run that ends on an evaluation
    budget (evolution.max_evaluations, as the sync runs), evaluations of that budget."""
    budget = run.get("evaluations_budget")
    if budget is None:
        return f"{run['generation']}/{run['generations_total']}"
    return f"{min(run['evaluations_done'], budget)}/{budget} evals"


def runs(
    status: Annotated[str | None, typer.Option(help="queued, running, paused, ...")] = None,
    limit: Annotated[int, typer.Option(help="how many, newest first", min=1, max=200)] = 20,
    offset: Annotated[int, typer.Option(help="skip this many", min=0)] = 0,
    api: ApiOption = None,
    local: LocalOption = False,
    as_json: JsonOption = False,
) -> None:
    """List runs, newest first, with status, progress and best fitness.

    Example: gaitlab runs --status running
    """
    from rich.console import Console
    from rich.table import Table

    try:
        with _client(api, local) as client:
            page = client.runs(status=status, offset=offset, limit=limit)
            source = client.base_url
    except ClientError as error:
        raise _fail(str(error)) from None
    if as_json:
        _echo_json(page)
        return
    # Cache hits cost no simulation: the rate counts only the evaluations simulated.
    table = Table(title=f"runs ({page['total']} in all)")
    columns = ("id", "name", "preset", "status", "generation", "best fitness", "simulated/s")
    for column in columns:
        table.add_column(column)
    for run in page["items"]:
        rate = run.get("simulated_per_second")
        table.add_row(
            str(run["id"]),
            run["name"],
            run.get("preset") or "-",
            run["status"],
            _progress(run),
            _fitness(run.get("best_fitness")),
            "-" if rate is None else f"{rate:.2f}",
        )
    Console().print(table)
    typer.echo(f"read from {source}")  # a plain line: a path must not wrap


def show(
    run_id: Annotated[int, typer.Argument(help="the run's id")],
    api: ApiOption = None,
    local: LocalOption = False,
    as_json: JsonOption = False,
) -> None:
    """Show one run: status, progress, best fitness, evaluations, cache hits, timings.

    Example: gaitlab show 7
    """
    try:
        with _client(api, local) as client:
            run = client.run(run_id)
            source = client.base_url
    except ClientError as error:
        raise _fail(str(error)) from None
    if as_json:
        _echo_json(run)
        return
    t = run["timings"]
    rate = run.get("simulated_per_second")
    simulated = run["evaluations_done"] - run["cache_hits"]
    lines = [
        f"run {run['id']}: {run['name']} ({run.get('preset') or 'custom config'}), "
        f"seed {run['seed']}",
        f"status      {run['status']}" + (f" ({run['reason']})" if run.get("reason") else ""),
        f"generation  {run['generation']} of {run['generations_total']}"
        + (
            ""
            if run.get("evaluations_budget") is None
            else f" (ends at {run['evaluations_budget']} evaluations: {_progress(run)})"
        ),
        f"best        {_fitness(run.get('best_fitness'))} (lower is better)",
        f"evaluations {run['evaluations_done']} ({run['cache_hits']} cache hits, "
        f"{simulated} simulated" + ("" if rate is None else f", {rate:.2f} simulated/s") + ")",
        f"created     {t['created_at']}",
        f"started     {t.get('started_at') or '-'}",
        f"finished    {t.get('finished_at') or '-'}",
    ]
    if t.get("duration_seconds") is not None:
        lines.append(f"duration    {t['duration_seconds']:.1f} s")
    lines.append(f"read from   {source}")
    typer.echo("\n".join(lines))


def champion(
    run_id: Annotated[int, typer.Argument(help="the run's id")],
    fmt: Annotated[str, typer.Option("--format", help="lisp, python, c or json")] = "lisp",
    out: Annotated[Path | None, typer.Option(help="write to this file (default: stdout)")] = None,
    main: Annotated[bool, typer.Option(help="C: add a main() printing the targets")] = False,
    api: ApiOption = None,
    local: LocalOption = False,
) -> None:
    """Export a run's champion as LISP, a Python module, a C file or JSON.

    Example: gaitlab champion 7 --format c --out gait.c && gcc -c -ffp-contract=off gait.c
    """
    if fmt not in ("lisp", "python", "c", "json"):
        raise _fail(f"unknown format {fmt!r}: use lisp, python, c or json")
    try:
        with _client(api, local) as client:
            _, content = client.export(run_id, fmt, main=main)
    except ClientError as error:
        raise _fail(str(error)) from None
    if out is None:
        typer.echo(content.decode(), nl=False)
        return
    try:
        out.write_bytes(content)
    except OSError as error:
        raise _fail(f"cannot write {out}: {error.strerror}") from None
    typer.echo(f"wrote {out}")


def replay(
    run_id: Annotated[int, typer.Argument(help="the run's id")],
    video: Annotated[Path, typer.Option(help="where to save the MP4")],
    timeout: Annotated[float, typer.Option(help="give up after this many s")] = 900.0,
    retry: Annotated[bool, typer.Option(help="render again after a failed render")] = False,
    api: ApiOption = None,
) -> None:
    """Download the champion's video, asking the server to render it first if need be.

    A video not rendered yet is started with POST (GAITLAB_API_TOKEN when the server sets
    one), then polled with GET while a worker renders it.

    Example: gaitlab replay 7 --video champion.mp4
    """
    from rich.console import Console

    deadline = time.monotonic() + timeout
    try:
        with _client(api) as client, Console(stderr=True).status("rendering") as spinner:
            response = client.video(run_id)
            if response.status_code == 404 or (response.status_code == 502 and retry):
                client.render_video(run_id)
                response = client.video(run_id)
            while response.status_code == 202:
                if time.monotonic() > deadline:
                    raise _fail(f"the video was still rendering after {timeout:g} s")
                wait = float(response.headers.get("retry-after", "2"))
                spinner.update(f"the server is rendering the champion of run {run_id}")
                time.sleep(min(max(wait, 0.2), 10.0))
                response = client.video(run_id)
            if response.status_code != 200:
                hint = "" if retry else " (--retry renders it again)"
                raise _fail(f"GET /runs/{run_id}/champion/video: {_describe(response)}{hint}")
    except ClientError as error:
        raise _fail(str(error)) from None
    try:
        video.write_bytes(response.content)
    except OSError as error:
        raise _fail(f"cannot write {video}: {error.strerror}") from None
    typer.echo(f"wrote {video} ({len(response.content)} bytes)")


def _describe(response: Any) -> str:
    try:
        body = response.json()
    except ValueError:
        return str(response.status_code)
    text = f"{response.status_code} {body.get('detail', '')}".strip()
    return f"{text}: {body['error']}" if body.get("error") else text


def report(
    run_id: Annotated[
        int | None, typer.Argument(help="the run's id (leave out with --reproduction)")
    ] = None,
    out: Annotated[Path, typer.Option(help="folder for the PNG figures")] = Path("."),
    reproduction: Annotated[
        Path | None,
        typer.Option(
            help="a reproduction's folder (with results.json): redraw all its figures and "
            "its README.md from the local database"
        ),
    ] = None,
    gif: Annotated[bool, typer.Option(help="with --reproduction: render the GIFs too")] = True,
    against: Annotated[
        Path | None,
        typer.Option(
            help="with --reproduction: another reproduction's folder (e.g. docs/results): "
            "the README judges its findings and targets beside these, from now on"
        ),
    ] = None,
    api: ApiOption = None,
    local: LocalOption = False,
) -> None:
    """Plot a run as PNG figures: fitness, tree size, evaluations, the champion's path.

    Fitness curves (best/mean/worst) of both populations, mean tree size, evaluations and
    cache hits per generation, the champion's top-view trajectory and distance over time.
    With --reproduction DIR, every figure of `gaitlab reproduce` (each run's figures and
    GIF, the baseline comparisons, sync) and DIR/README.md are redrawn from the database;
    --against OTHER sets another scale's verdicts beside them.

    Example: gaitlab report 7 --out figures/ (or: gaitlab report --reproduction
    docs/results-medium --against docs/results)
    """
    from gaitlab.app.report import write_report

    if reproduction is not None:
        from gaitlab.app.reproduction import redraw

        try:
            redraw(reproduction, gif=gif, against=against, log=typer.echo)
        except (FileNotFoundError, LookupError) as error:
            raise _fail(str(error)) from None
        return
    if run_id is None:
        raise _fail("give a RUN_ID, or --reproduction DIR to redraw a reproduction")
    try:
        with _client(api, local) as client:
            run = client.run(run_id)
            generations = client.generations(run_id)
            trajectory = client.trajectory(run_id)
    except ClientError as error:
        raise _fail(str(error)) from None
    try:
        written = write_report(run, generations, trajectory, out)
    except OSError as error:
        raise _fail(f"cannot write into {out}: {error.strerror}") from None
    if not written:
        raise _fail(f"run {run_id} has no completed generation yet: nothing to plot")
    for path in written:
        typer.echo(f"wrote {path}")


def register(app: typer.Typer) -> None:
    app.command("serve")(serve)
    app.command("submit")(submit)
    app.command("runs")(runs)
    app.command("show")(show)
    app.command("champion")(champion)
    app.command("replay")(replay)
    app.command("report")(report)
