"""/docs in a real Chromium with no network beyond the API itself: Swagger UI's assets come
from the server (an installed package), and it renders every operation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.dashboard.browser import server
from tests.scheduler.fleet import env_for

pytestmark = pytest.mark.slow  # a real server and Chromium


def test_the_docs_render_every_operation_offline(
    tmp_path: Path, gaitlab_env: dict[str, str], page: Any, console: Any, screenshots: Path
) -> None:
    env = env_for(gaitlab_env, DATABASE_URL=f"sqlite:///{(tmp_path / 'docs.db').as_posix()}")
    with server(env, tmp_path, "serve-docs") as api:
        outside: list[str] = []

        def only_this_server(route: Any) -> None:
            if route.request.url.startswith(api):
                route.continue_()
            else:  # no CDN, no fonts, nothing from the internet
                outside.append(route.request.url)
                route.abort()

        page.route("**/*", only_this_server)
        page.goto(f"{api}/docs")
        page.locator("#operations-runs-create_run").wait_for()
        operations = page.locator(".opblock").count()
        document = page.evaluate("fetch('/openapi.json').then((r) => r.json())")
        expected = sum(len(ops) for ops in document["paths"].values())
        assert operations == expected >= 15
        for tag, operation in (
            ("runs", "list_runs"),
            ("champions", "get_champion_video"),
            ("champions", "render_champion_video"),
            ("meta", "get_health"),
        ):
            assert page.locator(f"#operations-{tag}-{operation}").count() == 1, operation
        assert "gaitlab" in page.locator(".info .title").inner_text()
        page.screenshot(path=str(screenshots / "docs.png"))
    assert outside == []
    assert console.unexpected() == []
