"""A run of 1000 generations, seeded straight into the database: every chart draws all of
them (the time it took is printed, not asserted), and the page keeps working, saying so,
when the chart library cannot be loaded."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.dashboard.browser import server
from tests.dashboard.seed import seed_long_run
from tests.scheduler.fleet import env_for

pytestmark = pytest.mark.slow  # a real server and Chromium

GENERATIONS = 1000
CHARTS = [
    "chart-fitness-f",
    "chart-fitness-s",
    "chart-links",
    "chart-size",
    "chart-evaluations",
    "chart-seconds",
]


@pytest.fixture
def long_run(tmp_path: Path, gaitlab_env: dict[str, str]) -> Any:
    url = f"sqlite:///{(tmp_path / 'long.db').as_posix()}"
    run_id = seed_long_run(url, GENERATIONS)
    with server(env_for(gaitlab_env, DATABASE_URL=url), tmp_path, "serve-long") as api:
        yield api, run_id


def _rendered(page: Any) -> dict[str, Any]:
    page.wait_for_function(
        "window.gaitlab?.renderLog.some((e) => e.id === 'generation-charts')", timeout=30_000
    )
    return {e["id"]: e for e in page.evaluate("window.gaitlab.renderLog")}


def test_charts_of_a_thousand_generations_draw_every_point(
    long_run: Any, page: Any, console: Any
) -> None:
    api, run_id = long_run
    page.goto(f"{api}/#/runs/{run_id}")
    log = _rendered(page)
    total = log["generation-charts"]
    assert total["points"] == GENERATIONS
    for chart in CHARTS:
        assert log[chart]["points"] == GENERATIONS, chart
        assert page.locator(f"#{chart}").get_attribute("data-points") == str(GENERATIONS)
        assert page.locator(f"#{chart} canvas").count() == 1
    print(f"\n{len(CHARTS)} charts of {GENERATIONS} generations drawn in {total['ms']:.1f} ms")
    assert page.locator("#run-generation .generation").inner_text() == "1000 / 1200"
    page.locator(".topview polyline").wait_for()
    assert console.unexpected() == []


def test_without_the_chart_library_the_page_says_so_and_still_works(
    long_run: Any, page: Any, console: Any, screenshots: Path
) -> None:
    api, run_id = long_run
    page.route("**/vendor/**", lambda route: route.fulfill(status=404, body="not installed"))
    page.goto(f"{api}/#/runs/{run_id}")
    page.get_by_text("Charts are unavailable").wait_for()
    assert page.locator("#run-generation .generation").inner_text() == "1000 / 1200"
    fallback = page.locator("#chart-fitness-f .chart-fallback")
    page.wait_for_function(
        "document.querySelector('#chart-fitness-f .chart-fallback')?.textContent"
        ".includes('Generation 999')"
    )
    assert "best" in fallback.inner_text()
    assert page.locator("canvas").count() == 0
    page.locator("#champion-fitness").wait_for()
    page.locator(".topview polyline").wait_for()
    page.screenshot(path=str(screenshots / "run-without-charts.png"), full_page=True)
    # Only the refused library itself may show up in the console.
    assert [e for e in console.errors if "/vendor/" not in e] == []
    assert not any(e.startswith("pageerror") for e in console.errors)
