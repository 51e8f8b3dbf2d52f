"""The dashboard in a real Chromium against a real fleet: `gaitlab serve`, a coordinator
(`gaitlab scheduler --backend rq`) and two RQ workers on a queue of the test's own.

A tiny run is started from the form (TINY through the free-form overrides), watched live
to its end, its champion opened, its video played, its C export downloaded, and the fleet
page shows the two workers. Validation errors appear beside their fields. Screenshots of
every page (and two at phone width) are saved under test-output/dashboard/.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.dashboard.browser import SCREENSHOTS, process, server
from tests.scheduler.fleet import GAITLAB, TINY, env_for, worker_fleet

pytestmark = [pytest.mark.redis, pytest.mark.slow]

# Records, in the page itself, every generation counter and chart size it shows: the test
# then knows the page advanced on its own (no reload: the marker survives).
WATCH = """() => {
  window.__watch = { generations: [], points: [], rendering: false, marker: 'no reload' };
  const record = () => {
    const g = document.querySelector('#run-generation .generation');
    const c = document.querySelector('#chart-fitness-f');
    const w = window.__watch;
    if (g && w.generations.at(-1) !== g.textContent) w.generations.push(g.textContent);
    if (c && w.points.at(-1) !== Number(c.dataset.points)) w.points.push(Number(c.dataset.points));
    if (document.querySelector('.video-card .rendering')) w.rendering = true;
  };
  new MutationObserver(record).observe(document.body, {subtree: true, childList: true,
    characterData: true, attributes: true});
  record();
}"""


def _shoot(page: Any, path: Path) -> None:
    page.mouse.move(0, page.viewport_size["height"] - 1)  # no hover highlight in the picture
    page.screenshot(path=str(path), full_page=True)


def _open_form(page: Any, api: str) -> None:
    page.goto(f"{api}/#/runs")
    page.wait_for_selector("#field-preset option[value=demo]", state="attached")
    # The first list of runs opens the form by itself when there is none: wait for it,
    # or the click below may close what that opening just opened.
    page.wait_for_selector("table.runs tbody tr")
    details = page.locator("#new-run")
    if details.get_attribute("open") is None:
        page.get_by_text("New run", exact=True).click()
    page.get_by_label("Preset").select_option("demo")


def _validation_errors_show_beside_their_fields(page: Any, api: str) -> None:
    _open_form(page, api)
    population = page.get_by_label("EA-f population")
    population.fill("0")
    page.get_by_role("button", name="Start run").click()
    error = page.locator("#field-programs-population-error")
    error.wait_for(state="visible")
    assert "greater than or equal to 1" in error.inner_text()
    assert population.get_attribute("aria-invalid") == "true"
    _shoot(page, SCREENSHOTS / "validation.png")
    assert page.locator("#field-overrides-error").is_hidden()

    population.fill("24")
    page.get_by_label("Other overrides").fill("programs.nonsense=3")
    page.get_by_role("button", name="Start run").click()
    free = page.locator("#field-overrides-error")
    free.wait_for(state="visible")
    assert "programs.nonsense" in free.inner_text()
    assert error.is_hidden()

    page.get_by_label("Other overrides").fill("this is not an override")
    page.get_by_role("button", name="Start run").click()
    page.wait_for_function(
        "document.querySelector('#field-overrides-error')?.textContent.includes('key=value')"
    )


def _start_tiny_run(page: Any, api: str) -> int:
    _open_form(page, api)
    page.get_by_label("Name").fill("dashboard e2e")
    page.get_by_label("Seed").fill("5")
    page.get_by_label("EA-f population").fill("24")
    lines = "\n".join(f"{key}={json.dumps(value)}" for key, value in TINY.items())
    page.get_by_label("Other overrides").fill(lines)
    page.get_by_role("button", name="Start run").click()
    page.wait_for_url("**/#/runs/*")
    return int(page.url.rsplit("/", 1)[1])


def _watch_the_run(page: Any, run_id: int) -> dict[str, Any]:
    page.wait_for_selector("#run-generation")
    page.evaluate(WATCH)
    total = TINY["generations"]
    page.wait_for_function(
        "document.querySelector('.page-head .badge')?.textContent === 'finished'",
        timeout=300_000,
    )
    page.wait_for_function(
        f"Number(document.querySelector('#chart-fitness-f')?.dataset.points) === {total}"
    )
    watched = page.evaluate("window.__watch")
    assert watched["marker"] == "no reload"
    assert watched["generations"][-1] == f"{total} / {total}"
    shown = [int(g.split(" / ")[0]) for g in watched["generations"]]
    assert shown == sorted(shown) and len(set(shown)) >= 2, watched
    assert watched["points"] == sorted(watched["points"]) and len(set(watched["points"])) >= 2
    assert page.locator("#chart-fitness-f canvas").count() == 1
    return watched


def _the_champion(page: Any, run_id: int, shots: Path) -> None:
    page.locator("#champion-fitness").wait_for()
    assert page.locator(".program pre").count() == 3
    legs = page.locator("table.legs tbody tr")
    assert [legs.nth(i).get_attribute("data-leg") for i in range(4)] == ["FL", "FR", "BL", "BR"]
    page.locator(".topview polyline").wait_for()
    page.wait_for_function("Number(document.querySelector('#chart-distance')?.dataset.points) > 1")
    # The finished run's replay is asked for at once (GET 404: none started; POST: no
    # token on this server), then 202 ("rendering…") until a worker has rendered it, then
    # the MP4 plays in the <video>.
    page.wait_for_selector("#champion-video", timeout=300_000)
    page.wait_for_function(
        "(() => { const v = document.querySelector('#champion-video');"
        " return !!v && v.readyState >= 1 && v.duration > 0; })()",
        timeout=60_000,
    )
    duration = page.evaluate("document.querySelector('#champion-video').duration")
    assert duration > 0
    assert page.evaluate("window.__watch.rendering"), "no 'rendering…' while the API said 202"
    page.evaluate("document.querySelector('#champion-video').play()")
    page.wait_for_function("document.querySelector('#champion-video')?.currentTime > 0")

    with page.expect_download() as info:
        page.get_by_role("link", name="Download C").click()
    download = info.value
    assert download.suggested_filename == f"run-{run_id}-champion.c"
    text = Path(download.path()).read_text()
    assert "void P_targets(double t, double out[12])" in text or "void " in text
    assert "double" in text and "{" in text
    page.evaluate("document.querySelector('#champion-video').pause()")
    _shoot(page, shots / "run.png")


def test_a_run_started_from_the_dashboard_is_followed_to_its_champion(
    tmp_path: Path,
    gaitlab_env: dict[str, str],
    redis_url: str,
    queue_name: str,
    page: Any,
    console: Any,
    screenshots: Path,
) -> None:
    env = env_for(
        gaitlab_env,
        DATABASE_URL=f"sqlite:///{(tmp_path / 'dashboard.db').as_posix()}",
        REDIS_URL=redis_url,
        GAITLAB_QUEUE=queue_name,
        GAITLAB_HEARTBEAT_SECONDS="1",
        GAITLAB_POLL_SECONDS="0.1",
    )
    with (
        server(env, tmp_path) as api,
        worker_fleet(env, tmp_path, 2) as fleet,
        process([GAITLAB, "scheduler", "--backend", "rq"], env, tmp_path / "scheduler.log"),
    ):
        _validation_errors_show_beside_their_fields(page, api)
        run_id = _start_tiny_run(page, api)
        watched = _watch_the_run(page, run_id)
        print(f"generation counter shown: {watched['generations']}")
        _the_champion(page, run_id, screenshots)

        page.goto(f"{api}/#/runs")
        row = page.locator(f"tr[data-run='{run_id}']")
        row.wait_for()
        assert row.get_attribute("data-status") == "finished"
        assert "dashboard e2e" in row.inner_text()
        page.get_by_text("New run", exact=True).click()  # the form, for the picture
        _shoot(page, screenshots / "runs.png")
        page.get_by_label("Show").select_option("running")
        page.wait_for_url("**/#/runs?status=running")
        page.wait_for_selector("text=No running runs.")

        page.get_by_role("link", name="Fleet").click()
        page.wait_for_url("**/#/fleet")
        workers = page.locator("table.workers tbody tr[data-worker]")
        page.wait_for_function(
            "document.querySelectorAll('table.workers tbody tr[data-worker]').length === 2"
        )
        names = sorted(workers.nth(i).get_attribute("data-worker") for i in range(2))
        assert all(name.startswith("test-worker-") for name in names)
        assert "0 jobs waiting" in page.locator("#fleet-status").inner_text()
        _shoot(page, screenshots / "fleet.png")

        page.set_viewport_size({"width": 390, "height": 844})
        page.goto(f"{api}/#/runs/{run_id}")
        page.locator("#champion-fitness").wait_for()
        page.wait_for_selector("#champion-video")
        _shoot(page, screenshots / "run-phone.png")
        page.goto(f"{api}/#/runs")
        page.locator(f"tr[data-run='{run_id}']").wait_for()
        _shoot(page, screenshots / "runs-phone.png")
        assert page.evaluate("document.documentElement.scrollWidth") <= 390
        assert fleet.procs and all(p.poll() is None for p in fleet.procs)
    # The 422s above are asked for, and so is the replay's first GET (404: no render
    # started, so the page POSTs for one); anything else in the console is a bug.
    unexpected = console.unexpected("status of 422")
    assert [e for e in unexpected if not ("status of 404" in e and "champion/video" in e)] == []
