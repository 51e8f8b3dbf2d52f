"""Displays that tell the truth, in a real Chromium against a real server over seeded runs:
EA-s mean and worst without the orphans' penalty (and how many were left out), the rate of
evaluations actually simulated, the replay's real episode length, the top view's walls and
target, and charts of a single generation that show their point."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest

from db.engine import make_engine, make_sessionmaker
from db.migrate import upgrade
from tests.api.seed import Seeder, tiny_config
from tests.api.series import seeded_generation
from tests.dashboard.browser import server
from tests.scheduler.fleet import env_for

pytestmark = pytest.mark.slow  # a real server and Chromium

ORPHAN_SEED = 3
# Each line chart of the run page and the colour of its first series (api/static/run.js).
LINE_CHARTS = {
    "chart-fitness-f": "#2563eb",
    "chart-fitness-s": "#2563eb",
    "chart-links": "#16a34a",
    "chart-size": "#7c3aed",
    "chart-seconds": "#0891b2",
}
# How many pixels of a colour a chart's canvas holds (near the colour, opaque).
COUNT_COLOUR = """([id, hex]) => {
  const canvas = document.querySelector(`#${id} canvas`);
  const { data } = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height);
  const rgb = [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16));
  let n = 0;
  for (let i = 0; i < data.length; i += 4) {
    if (data[i + 3] > 200 && rgb.every((c, k) => Math.abs(data[i + k] - c) < 40)) n += 1;
  }
  return n;
}"""
LEGEND = """(id) => Object.fromEntries([...document.querySelectorAll(`#${id} .u-series`)]
  .map((row) => [row.querySelector('.u-label')?.textContent,
                 row.querySelector('.u-value')?.textContent]))"""


def _orphaned_last(generations: int = 20) -> int:
    """How many generations to seed so that the last one has orphans (its legend shows)."""
    config = tiny_config(seed=ORPHAN_SEED)
    for n in range(2, generations):
        last = seeded_generation(
            ORPHAN_SEED,
            n - 1,
            floor=1.0,
            programs=config.evolution.programs.population,
            sync=config.evolution.sync.population,
            evaluations=3,
        )
        if last.stats["s_orphans"]:
            return n
    raise AssertionError("no seeded generation with orphans")


@pytest.fixture
def seeded(tmp_path: Path, gaitlab_env: dict[str, str]) -> Any:
    url = f"sqlite:///{(tmp_path / 'truth.db').as_posix()}"
    upgrade(url)
    engine = make_engine(url)
    seeder = Seeder(make_sessionmaker(engine))
    one = seeder.run(tiny_config(seed=2, name="one generation"))
    assert seeder.claim() == one
    seeder.generation(one, 0)  # running (leased by the seeder), its first generation done
    orphans = seeder.run(tiny_config(seed=ORPHAN_SEED, generations=30, name="with orphans"))
    assert seeder.claim() == orphans
    for g in range(_orphaned_last()):
        seeder.generation(orphans, g)
    # A run that ends on an evaluation budget (like the synchronisation runs), not queued.
    seeder.run(tiny_config(seed=4, generations=1000, max_evaluations=12, name="budgeted"))
    engine.dispose()
    with server(env_for(gaitlab_env, DATABASE_URL=url), tmp_path, "serve-truth") as api:
        yield api, one, orphans


def _charts_drawn(page: Any) -> None:
    page.wait_for_function(
        "window.gaitlab?.renderLog.some((e) => e.id === 'generation-charts')"
        " && document.querySelectorAll('.charts canvas').length === 6"
    )
    page.wait_for_function(
        "['chart-fitness-s', 'chart-links'].every((id) =>"
        " window.gaitlab.renderLog.some((e) => e.id === id))"
    )


def test_ea_s_mean_and_worst_leave_the_orphans_out_and_say_how_many(
    seeded: Any, page: Any, console: Any
) -> None:
    api, _, run_id = seeded
    last = httpx.get(f"{api}/runs/{run_id}/generations").json()["items"][-1]
    assert last["orphans_s"] >= 1 and last["mean_s"] > 100  # the penalty averaged in
    page.goto(f"{api}/#/runs/{run_id}")
    _charts_drawn(page)
    page.wait_for_function(
        "document.querySelector('#chart-fitness-s-note')?.textContent.includes('orphan')"
    )
    legend = page.evaluate(LEGEND, "chart-fitness-s")
    mean = float(legend["mean (linked)"].split()[0].replace(",", ""))
    worst = float(legend["worst (linked)"].split()[0].replace(",", ""))
    assert mean == pytest.approx(last["mean_s_linked"], rel=1e-3) and mean < 100
    assert worst == pytest.approx(last["worst_s_linked"], rel=1e-3) and worst < 100
    note = page.locator("#chart-fitness-s-note").inner_text()
    count = last["orphans_s"]
    assert f"Generation {last['generation']}: {count} orphan" in note
    assert "penalty of 1,000" in note and "left out of the mean and the worst" in note
    assert console.unexpected() == []


def test_speed_counts_only_evaluations_simulated(seeded: Any, page: Any, console: Any) -> None:
    api, run_id, _ = seeded
    run = httpx.get(f"{api}/runs/{run_id}").json()
    # 3 evaluations, 2 of them cache hits, in 2 s: 0.5 simulated/s (1.5/s with the hits).
    assert run["simulated_per_second"] == pytest.approx(0.5)
    page.goto(f"{api}/#/runs/{run_id}")
    speed = page.locator("#run-speed")
    speed.wait_for()
    assert speed.inner_text().replace("\u00a0", " ") == "0.5 simulated/s"
    assert "cache hits" in (speed.get_attribute("title") or "")
    page.goto(f"{api}/#/runs")
    cell = page.locator(f"tr[data-run='{run_id}'] td[data-label='Speed']")
    cell.wait_for()
    assert cell.inner_text().replace("\u00a0", " ") == "0.5 simulated/s"
    assert console.unexpected() == []


def test_a_run_with_an_evaluation_budget_shows_its_evaluations_against_it(
    seeded: Any, page: Any, console: Any
) -> None:
    api = seeded[0]
    run = next(r for r in httpx.get(f"{api}/runs").json()["items"] if r["name"] == "budgeted")
    assert (run["evaluations_budget"], run["generations_total"]) == (12, 1000)
    page.goto(f"{api}/#/runs")
    headers = page.locator("table.runs thead th")
    headers.first.wait_for()
    assert "Progress" in headers.all_text_contents()  # generations or evaluations, per run
    cell = page.locator(f"tr[data-run='{run['id']}'] td[data-label='Progress'] .generation")
    cell.wait_for()
    assert cell.inner_text() == "0 / 12 evals"  # not "0 / 1000" generations
    one = page.locator(f"tr[data-run='{seeded[1]}'] td[data-label='Progress'] .generation")
    assert one.inner_text() == "1 / 2"
    assert console.unexpected() == []


def test_a_single_generation_draws_a_visible_point_on_every_chart(
    seeded: Any, page: Any, console: Any, screenshots: Path
) -> None:
    api, run_id, _ = seeded
    page.goto(f"{api}/#/runs/{run_id}")
    _charts_drawn(page)
    assert page.locator("#chart-fitness-f").get_attribute("data-points") == "1"
    for chart, colour in LINE_CHARTS.items():
        # A line through one point draws nothing: these pixels are its marker.
        assert page.evaluate(COUNT_COLOUR, [chart, colour]) >= 20, chart
    page.screenshot(path=str(screenshots / "run-one-generation.png"), full_page=True)
    assert console.unexpected("/champion/video") == []


def test_the_replay_and_the_top_view_show_the_runs_own_episode_and_arena(
    seeded: Any, page: Any, console: Any
) -> None:
    api, run_id, _ = seeded
    config = tiny_config(seed=2)
    page.goto(f"{api}/#/runs/{run_id}")
    # A running run's replay is offered, for its episodes of sim.duration (0.5 s), not 10 s.
    offer = page.locator(".video-offer")
    offer.wait_for()
    text = offer.inner_text().replace("\u00a0", " ")
    assert f"champion's {config.sim.duration:g} s replay" in text
    # The top view has the run's walls and target, inside its frame, the target beyond
    # the wall it lies behind (crab-walk: (0, 3) m, walls' inner faces at ±1.5 m).
    walls = page.locator(".topview path.walls")
    target = page.locator(".topview path.target")
    walls.wait_for()
    assert float(walls.get_attribute("data-half-size")) == config.arena.half_size
    expected = [float(v) for v in config.task.target[:2]]
    assert [float(target.get_attribute(k)) for k in ("data-x", "data-y")] == expected
    frame = page.locator(".topview rect.frame").bounding_box()
    outline = walls.bounding_box()
    star = target.bounding_box()
    for box in (outline, star):
        assert frame["x"] <= box["x"] and box["x"] + box["width"] <= frame["x"] + frame["width"]
        assert frame["y"] <= box["y"] and box["y"] + box["height"] <= frame["y"] + frame["height"]
    assert star["y"] + star["height"] < outline["y"] + 1  # above the top (+y) wall
    legend = page.locator(".topview-wrap .legend").inner_text()
    assert "walls" in legend and "target" in legend
    assert console.unexpected("/champion/video") == []
