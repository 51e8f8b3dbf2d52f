"""The API client of the CLI's commands: a server's, or (--local) the database's own,
saying which one it reads."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from core.settings import load_settings
from gaitlab.app.client import ClientError, GaitlabClient

__all__ = ["local_database", "open_client"]


def local_database(settings: Any) -> str:
    """Where --local reads, in words: the SQLite file (absolute: the default is relative to
    the folder the command runs in), else the URL without its password. A SQLite file that
    is not there is an error: opening it would create an empty database and list nothing."""
    from sqlalchemy.engine import make_url

    from gaitlab.wiring.health import redacted

    url = make_url(settings.database)
    if url.get_backend_name() != "sqlite" or url.database in (None, "", ":memory:"):
        return redacted(settings.database)
    path = Path(url.database).resolve()
    if not path.is_file():
        given = "DATABASE_URL" if settings.database_url else f"GAITLAB_HOME={settings.home}"
        raise ClientError(
            f"no database at {path} ({given}, from {Path.cwd()}): run it in the folder that "
            "holds the database, or set GAITLAB_HOME or DATABASE_URL"
        )
    return str(path)


def open_client(api: str | None, local: bool = False) -> GaitlabClient:
    """The API's client; `base_url` then says what it reads (the database, for --local)."""
    settings = load_settings()
    if local:
        from api.app import create_app  # the same views as the server, in this process
        from gaitlab.wiring.database import open_database

        where = local_database(settings)
        sessions = open_database(settings.database)
        return GaitlabClient(f"the database {where}", app=create_app(settings, sessions=sessions))
    return GaitlabClient(api or settings.api_url, token=settings.api_token)
