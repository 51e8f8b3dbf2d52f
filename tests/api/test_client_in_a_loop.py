"""The in-process client (the CLI's --local) works where an event loop already runs."""

from __future__ import annotations

import asyncio
from pathlib import Path

from api.app import create_app
from api.settings import ApiSettings
from gaitlab.app.client import GaitlabClient


def test_local_client_inside_a_running_event_loop(database_url: str, tmp_path: Path) -> None:
    settings = ApiSettings(
        GAITLAB_HOME=str(tmp_path / "home"), DATABASE_URL=database_url, REDIS_URL=None
    )
    client = GaitlabClient(app=create_app(settings))

    async def from_a_notebook_cell() -> int:
        return client.request("GET", "/healthz", ok=(200, 503)).status_code

    assert asyncio.run(from_a_notebook_cell()) in (200, 503)
    assert client.request("GET", "/presets").json()
    client.close()
