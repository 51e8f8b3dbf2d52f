"""The new-run form's submission is idempotent: the server makes the run, its answer is
lost on the way back, the form sends the request again with the same Idempotency-Key,
and the one run it made is what the page opens."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.dashboard.browser import server
from tests.scheduler.fleet import env_for

pytestmark = pytest.mark.slow  # a real server and Chromium


def _open_form(page: Any, api: str) -> None:
    page.goto(f"{api}/#/runs")
    page.wait_for_selector("#field-preset option[value=demo]", state="attached")
    page.wait_for_selector("table.runs tbody tr")  # the list has opened the form, or not
    if page.locator("#new-run").get_attribute("open") is None:
        page.get_by_text("New run", exact=True).click()


def test_a_lost_answer_is_retried_with_the_same_key(
    tmp_path: Path, gaitlab_env: dict[str, str], page: Any, console: Any
) -> None:
    env = env_for(gaitlab_env, DATABASE_URL=f"sqlite:///{(tmp_path / 'submit.db').as_posix()}")
    with server(env, tmp_path, "serve-submit") as api:
        sent: list[str | None] = []

        def lose_the_first_answer(route: Any) -> None:
            if route.request.method != "POST":
                route.continue_()
                return
            sent.append(route.request.headers.get("idempotency-key"))
            if len(sent) == 1:
                route.fetch()  # the server gets it and makes the run...
                route.abort("connectionreset")  # ...and its answer never arrives
            else:
                route.continue_()

        page.route("**/runs", lose_the_first_answer)
        _open_form(page, api)
        page.get_by_label("Name").fill("sent twice, made once")
        page.get_by_role("button", name="Start run").click()
        page.wait_for_url("**/#/runs/1")
        runs = httpx.get(f"{api}/runs", timeout=10).json()
        assert runs["total"] == 1 and runs["items"][0]["name"] == "sent twice, made once"
        assert len(sent) == 2 and sent[0] and sent[0] == sent[1]

        # A new submission is a new key.
        _open_form(page, api)
        page.get_by_label("Name").fill("another")
        page.get_by_role("button", name="Start run").click()
        page.wait_for_url("**/#/runs/2")
        assert len(sent) == 3 and sent[2] and sent[2] != sent[0]
    assert [e for e in console.unexpected() if "ERR_CONNECTION_RESET" not in e] == []
