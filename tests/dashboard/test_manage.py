"""Finding, labelling, re-running, deleting, downloading and comparing runs in the page,
over a database seeded with the 5 seeds of one experiment (a real server, real Chromium)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest

from db.engine import make_engine, make_sessionmaker, write_session
from db.migrate import upgrade
from tests.api.seed import Seeder, tiny_config
from tests.dashboard.browser import server
from tests.scheduler.fleet import ROOT, env_for

pytestmark = pytest.mark.slow  # a real server and Chromium

DOCS = ROOT / "docs" / "screenshots"


@pytest.fixture
def seeded(tmp_path: Path, gaitlab_env: dict[str, str]) -> Any:
    url = f"sqlite:///{(tmp_path / 'manage.db').as_posix()}"
    upgrade(url)
    engine = make_engine(url)
    seeder = Seeder(make_sessionmaker(engine))
    seeds = []
    for seed in range(1, 6):
        # Each seed its own curve (tests.api.series), and runs stopped at different points.
        run_id = seeder.run(tiny_config(seed=seed, generations=12, name=f"crab seed {seed}"))
        assert seeder.claim() == run_id
        for g in range(6 + seed):
            seeder.generation(run_id, g)
        seeder.finish(run_id)
        seeds.append(run_id)
    cancelled = seeder.run(tiny_config(seed=9, name="cancelled early"))
    from db import queries

    with write_session(seeder.sessions) as session:
        queries.request_status_change(session=session, run_id=cancelled, action="cancel")
    engine.dispose()
    with server(env_for(gaitlab_env, DATABASE_URL=url), tmp_path, "serve-manage") as api:
        yield api, seeds, cancelled


def _shoot(page: Any, name: str, screenshots: Path) -> None:
    page.mouse.move(0, page.viewport_size["height"] - 1)
    path = screenshots / name
    page.screenshot(path=str(path), full_page=True)
    DOCS.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(path, DOCS / name)


def test_the_compare_page_overlays_the_seeds_with_their_band(
    seeded: Any, page: Any, console: Any, screenshots: Path
) -> None:
    api, seeds, _ = seeded
    page.goto(f"{api}/#/runs/{seeds[0]}")
    page.locator("#compare-seeds").click()
    page.wait_for_selector("#compare-best_f canvas")
    chart = page.locator("#compare-best_f")
    assert chart.get_attribute("data-runs") == "5" and chart.get_attribute("data-band") == "true"
    # The min-max band is drawn with a height: the seeds' curves differ (they used to
    # coincide, and the band was a line).
    page.wait_for_function(
        "document.querySelector('#compare-best_f')?.dataset.bandPx !== undefined"
    )
    for metric in ("best_f", "mean_f", "tree_size_mean"):
        band = float(page.locator(f"#compare-{metric}").get_attribute("data-band-px"))
        assert band > 5, metric
    assert "5 runs" in page.locator("#compare-summary").inner_text()
    assert "Same config but for the seed" in page.locator("#compare-summary").inner_text()
    differing = page.locator("#compare-config tr.differs")
    assert sorted(differing.evaluate_all("rows => rows.map(r => r.dataset.key)")) == [
        "name",
        "seed",
    ]
    assert page.locator("#compare-champions thead th").count() == 6
    _shoot(page, "compare.png", screenshots)
    page.locator("#compare-all-keys").check()
    assert page.locator("#compare-config tbody tr").count() > 20
    href = page.locator("#compare-axis").get_attribute("href")
    assert href == f"#/compare?experiment={seeds[0]}&axis=evaluations"
    page.goto(f"{api}/{href}")
    page.wait_for_selector("#compare-best_f canvas")
    assert page.locator("#compare-best_f").get_attribute("data-runs") == "5"
    assert console.unexpected("/champion/video") == []


def test_runs_are_found_labelled_downloaded_run_again_and_deleted(
    seeded: Any, page: Any, console: Any, screenshots: Path
) -> None:
    api, seeds, cancelled = seeded
    page.on("dialog", lambda dialog: dialog.accept())
    # Labels: tags and a note, saved with PATCH, then found by tag.
    page.goto(f"{api}/#/runs/{seeds[2]}")
    page.locator("#run-tags").fill("baseline crab")
    page.locator("#run-note").fill("the seed to show")
    page.locator("#save-labels").click()
    page.get_by_text("Saved: baseline, crab.").wait_for()
    # Honest displays: compute time is labelled, and no Download buttons without a champion.
    assert "of compute" in page.locator("#run-simulated").inner_text()
    # The data, as files.
    with page.expect_download() as download:
        page.locator("[data-download='generations.csv']").click()
    assert download.value.suggested_filename == f"run-{seeds[2]}-generations.csv"
    page.goto(f"{api}/#/runs?tag=baseline")
    page.wait_for_selector(f"tr[data-run='{seeds[2]}']")
    assert page.locator("table.runs tbody tr").count() == 1
    page.goto(f"{api}/#/runs?name=seed%204")
    page.wait_for_selector(f"tr[data-run='{seeds[3]}']")
    assert page.locator("table.runs tbody tr").count() == 1
    # A cancelled run without champion promises none and offers no downloads.
    page.goto(f"{api}/#/runs/{cancelled}")
    page.get_by_text("No champion: the run was cancelled").wait_for()
    assert not page.locator(".champion-grid").is_visible()
    assert not page.get_by_text("Download LISP").is_visible()
    assert not page.get_by_text("Loading the trajectory").is_visible()
    # Run again: the form holds the run's settings.
    page.goto(f"{api}/#/runs/{seeds[1]}")
    page.locator("#run-again").click()
    page.wait_for_function("document.querySelector('#field-seed')?.value === '2'")
    overrides = page.locator("#field-overrides").input_value()
    assert "evolution.programs.population=6" in overrides and "sim.duration=0.5" in overrides
    assert page.locator("#field-name").input_value() == "crab seed 2 (again)"
    _shoot(page, "run-again.png", screenshots)
    page.get_by_role("button", name="Start run").click()
    page.wait_for_function("/^#\\/runs\\/\\d+$/.test(location.hash)")
    created = int(page.evaluate("location.hash").rsplit("/", 1)[1])
    assert created > max(*seeds, cancelled)
    # Delete many from the list, one from its page.
    page.goto(f"{api}/#/runs")
    page.wait_for_selector(f"tr[data-run='{seeds[4]}']")
    page.locator(f"tr[data-run='{seeds[4]}'] input.pick").check()
    page.locator(f"tr[data-run='{seeds[3]}'] input.pick").check()
    _shoot(page, "runs-select.png", screenshots)
    page.locator("#delete-selected").click()
    page.get_by_text("Deleted 2").wait_for()
    page.wait_for_selector(f"tr[data-run='{seeds[4]}']", state="detached")
    page.goto(f"{api}/#/runs/{created}")
    page.wait_for_function("document.querySelector('#delete-run')?.disabled === false")
    page.locator("#delete-run").click()
    page.wait_for_function("location.hash === '#/runs'")
    page.wait_for_selector(f"tr[data-run='{seeds[0]}']")
    assert page.locator(f"tr[data-run='{created}']").count() == 0
    # A champion's video not rendered yet is a 404 the page expects (it offers to render).
    assert console.unexpected("/champion/video") == []
