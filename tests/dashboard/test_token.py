"""The token prompt, against a second small `gaitlab serve` with GAITLAB_API_TOKEN set (the
local backend, no coordinator: runs stay queued, which is all the prompt needs)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.dashboard.browser import server
from tests.scheduler.fleet import env_for

pytestmark = pytest.mark.slow  # a real server and Chromium

TOKEN = "dashboard-s3cret"


def _status(page: Any, status: str) -> None:
    page.wait_for_function(
        f"document.querySelector('.page-head .badge')?.textContent === '{status}'"
    )


def test_the_page_asks_for_the_token_once_and_keeps_it(
    tmp_path: Path, gaitlab_env: dict[str, str], page: Any, console: Any, screenshots: Path
) -> None:
    env = env_for(
        gaitlab_env,
        DATABASE_URL=f"sqlite:///{(tmp_path / 'token.db').as_posix()}",
        GAITLAB_API_TOKEN=TOKEN,
    )
    with server(env, tmp_path, "serve-token") as api:
        page.on("dialog", lambda dialog: dialog.accept())  # the "cancel for good?" confirm
        page.goto(f"{api}/#/runs")
        page.wait_for_selector("#field-preset option[value=demo]", state="attached")
        page.get_by_label("Name").fill("guarded")
        page.get_by_role("button", name="Start run").click()

        dialog = page.locator("#token-dialog")
        dialog.wait_for(state="visible")
        assert "needs its API token" in page.locator("#token-problem").inner_text()
        page.get_by_label("Token", exact=True).fill("not-the-token")
        page.get_by_role("button", name="Use this token").click()
        page.wait_for_function(
            "document.querySelector('#token-problem')?.textContent.startsWith('Wrong token')"
        )
        assert dialog.is_visible()
        assert "does not match" in page.locator("#token-problem").inner_text()
        page.screenshot(path=str(screenshots / "token-prompt.png"))

        page.get_by_label("Token", exact=True).fill(TOKEN)
        page.get_by_role("button", name="Use this token").click()
        page.wait_for_url("**/#/runs/1")
        assert dialog.is_hidden()
        assert page.evaluate("localStorage.getItem('gaitlab.apiToken')") == TOKEN
        page.get_by_text("API token saved").wait_for()

        # Kept across a reload: the next changes go through without a prompt.
        page.reload()
        badge = page.locator(".page-head .badge")
        _status(page, "queued")
        page.get_by_role("button", name="Pause run 1").click()
        _status(page, "paused")
        page.get_by_role("button", name="Resume run 1").click()
        _status(page, "queued")
        assert dialog.is_hidden()

        # Forgotten, and the prompt refused: nothing changes, and the page says why.
        page.get_by_role("button", name="forget").click()
        page.get_by_role("button", name="Cancel run 1").click()
        dialog.wait_for(state="visible")
        page.locator("#token-dialog").get_by_role("button", name="Cancel").click()
        problem = page.locator("#action-problem")
        problem.wait_for(state="visible")
        assert "No API token given" in problem.inner_text()
        assert badge.inner_text() == "queued"
        # The page refreshes itself every second; the refusal must stay in view through it.
        for _ in range(2):
            with page.expect_response(lambda r: "/runs/1/generations?" in r.url):
                pass  # one more refresh of the page, after the refusal was shown
        assert problem.is_visible() and "No API token given" in problem.inner_text()

        # This server has no Redis: the fleet page says the backend is local.
        page.get_by_role("link", name="Fleet").click()
        page.locator("#fleet-local").wait_for()
        assert "Local backend" in page.locator("#fleet-local").inner_text()
        assert "REDIS_URL is not set" in page.locator("#fleet-local").inner_text()
        page.screenshot(path=str(screenshots / "fleet-local.png"))
    # The 401s are the point of this test; anything else in the console is a bug.
    assert console.unexpected("status of 401") == []
