"""A run that waits in `queued` with no coordinator alive is warned of, on the runs page and
on its own page, until a real `gaitlab scheduler` takes it; a run that waits for a busy
coordinator gets a notice, not the warning (a real server, a real Chromium)."""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest

from db.engine import make_engine, make_sessionmaker, write_session
from db.migrate import upgrade
from db.models import Run, utcnow
from tests.api.seed import Seeder, tiny_config
from tests.dashboard.browser import process, server
from tests.scheduler.fleet import GAITLAB, env_for

pytestmark = pytest.mark.slow  # a real server, coordinator and Chromium

WARNING = "#coordinator-warning"


def _seed(url: str, *, busy: bool) -> tuple[int, int | None]:
    """A run queued two minutes ago, and with `busy` another one a scheduler is driving."""
    upgrade(url)
    engine = make_engine(url)
    seeder = Seeder(make_sessionmaker(engine))
    driven = None
    if busy:
        driven = seeder.run(tiny_config(name="being driven"))
        assert seeder.claim(owner="scheduler:elsewhere:1:abcdef") == driven
    waiting = seeder.run(tiny_config(name="waits for a coordinator"))
    with write_session(seeder.sessions) as session:
        run = session.get(Run, waiting)
        assert run is not None
        run.updated_at = utcnow() - timedelta(minutes=2)
    engine.dispose()
    return waiting, driven


def test_no_coordinator_alive_is_warned_of_until_one_takes_the_run(
    tmp_path: Path, gaitlab_env: dict[str, str], page: Any, console: Any, screenshots: Path
) -> None:
    url = f"sqlite:///{(tmp_path / 'waiting.db').as_posix()}"
    run_id, _ = _seed(url, busy=False)
    env = env_for(
        gaitlab_env,
        DATABASE_URL=url,
        GAITLAB_LOCAL_WORKERS="1",
        GAITLAB_HEARTBEAT_SECONDS="1",
        GAITLAB_POLL_SECONDS="0.1",
    )
    with server(env, tmp_path) as api:
        page.goto(f"{api}/#/runs")
        warning = page.locator(WARNING)
        warning.wait_for()
        text = warning.inner_text()
        assert "No coordinator is alive" in text and f"#{run_id}" in text
        assert "gaitlab scheduler" in text
        page.screenshot(path=str(screenshots / "runs-no-coordinator.png"), full_page=True)
        page.goto(f"{api}/#/runs/{run_id}")
        page.locator(WARNING).wait_for()
        assert "No coordinator is alive to take this run" in page.locator(WARNING).inner_text()
        assert page.locator(".page-head .badge").inner_text() == "queued"

        with process(
            [GAITLAB, "scheduler", "--backend", "local"], env, tmp_path / "scheduler.log"
        ) as scheduler:
            # The coordinator claims the run; the page, polling, drops the warning.
            page.wait_for_function(
                "document.querySelector('.page-head .badge')?.textContent !== 'queued'",
                timeout=120_000,
            )
            page.locator(WARNING).wait_for(state="detached")
            page.goto(f"{api}/#/runs")
            page.wait_for_selector(f"tr[data-run='{run_id}']:not([data-status='queued'])")
            assert page.locator(WARNING).count() == 0
            assert scheduler.poll() is None, (tmp_path / "scheduler.log").read_text()
    assert console.unexpected() == []


def test_a_run_waiting_for_a_busy_coordinator_gets_a_notice_not_the_warning(
    tmp_path: Path, gaitlab_env: dict[str, str], page: Any, console: Any
) -> None:
    url = f"sqlite:///{(tmp_path / 'busy.db').as_posix()}"
    run_id, driven = _seed(url, busy=True)
    with server(env_for(gaitlab_env, DATABASE_URL=url), tmp_path) as api:
        page.goto(f"{api}/#/runs")
        notice = page.locator("#coordinator-busy")
        notice.wait_for()
        assert f"#{run_id}" in notice.inner_text() and f"#{driven}" in notice.inner_text()
        assert page.locator(WARNING).count() == 0
        page.goto(f"{api}/#/runs/{run_id}")
        page.locator("#coordinator-busy").wait_for()
        assert page.locator(WARNING).count() == 0
    assert console.unexpected() == []
