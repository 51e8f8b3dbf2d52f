"""The replay on a server that sets GAITLAB_API_TOKEN: reading a finished run never starts
a render and never pops up the token dialog by itself; the button asks for the token, the
page POSTs, polls GET while the API's process pool renders, and plays the MP4."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from db.engine import make_engine, make_sessionmaker
from db.migrate import upgrade
from tests.api.seed import Seeder
from tests.dashboard.browser import server
from tests.scheduler.fleet import env_for

pytestmark = pytest.mark.slow  # a real server, a real render and Chromium

TOKEN = "video-s3cret"


def test_the_replay_is_rendered_only_when_asked_with_the_token(
    tmp_path: Path, gaitlab_env: dict[str, str], page: Any, console: Any
) -> None:
    url = f"sqlite:///{(tmp_path / 'video.db').as_posix()}"
    upgrade(url)
    engine = make_engine(url)
    run_id = Seeder(make_sessionmaker(engine)).finished_run()
    engine.dispose()
    env = env_for(gaitlab_env, DATABASE_URL=url, GAITLAB_API_TOKEN=TOKEN)
    with server(env, tmp_path, "serve-video") as api:
        posts: list[int] = []
        page.on(
            "response",
            lambda r: (
                posts.append(r.status)
                if r.request.method == "POST" and r.url.endswith("/champion/video")
                else None
            ),
        )
        page.goto(f"{api}/#/runs/{run_id}")
        offer = page.locator(".video-offer")
        offer.wait_for()
        assert "API token" in offer.inner_text()
        assert page.locator("#token-dialog").is_hidden()  # reading asked for nothing
        assert posts == [401]  # tried without prompting; nothing was started
        before = page.evaluate(f"fetch('/runs/{run_id}/champion/video').then((r) => r.status)")
        assert before == 404

        page.get_by_role("button", name="Render the replay video").click()
        page.locator("#token-dialog").wait_for(state="visible")
        page.get_by_label("Token", exact=True).fill(TOKEN)
        page.get_by_role("button", name="Use this token").click()
        page.wait_for_selector(".video-card .rendering")
        page.wait_for_selector("#champion-video", timeout=240_000)
        page.wait_for_function(
            "(() => { const v = document.querySelector('#champion-video');"
            " return !!v && v.readyState >= 1 && v.duration > 0; })()",
            timeout=60_000,
        )
        assert posts[-1] == 202
        assert page.get_by_role("link", name="Download MP4").is_visible()
    # The refused POSTs (401) and the "not rendered yet" GETs (404) are the point here.
    assert console.unexpected("status of 401", "status of 404") == []
