"""`gaitlab health`: exit 0 when this host's gaitlab service is healthy (container checks)."""

from __future__ import annotations

from typing import Annotated

import typer

from core.settings import load_settings
from gaitlab.wiring.health import ROLES, check_role, running_role

__all__ = ["health_command", "register"]


def health_command(
    role: Annotated[
        str | None,
        typer.Option(
            help="api, scheduler or worker (default: the gaitlab service running here)",
            envvar="GAITLAB_ROLE",
        ),
    ] = None,
    port: Annotated[
        int | None, typer.Option(help="the API's port (default: its --port, else 8000)")
    ] = None,
    host: Annotated[str, typer.Option(help="the API's address")] = "127.0.0.1",
) -> None:
    """Exit 0 when this host's service is healthy, 1 (with the reason) when not.

    For container healthchecks: the API must answer GET /healthz with 200; a coordinator
    needs its database (and Redis, with REDIS_URL); a worker needs Redis and its own
    registration on the queue. Without --role it checks the gaitlab service it finds
    running on this host, which in a container is the only one.

    Example: gaitlab health --role worker
    """
    found = None
    if role is None:
        found = running_role()
        if found is None:
            typer.echo("failing: no gaitlab serve, scheduler or worker runs here", err=True)
            raise typer.Exit(1)
        role = found[0]
    if role not in ROLES:
        typer.echo(f"error: unknown role {role!r}: use one of {', '.join(ROLES)}", err=True)
        raise typer.Exit(2)
    api_port = port or (found[1] if found and found[1] else 8000)
    checks = check_role(role, load_settings(), host=host, port=api_port)
    ok = all(c.ok for c in checks)
    for check in checks:
        typer.echo(f"{role}: {'ok' if check.ok else 'failing'}: {check.detail}")
    if not ok:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    app.command("health")(health_command)
