"""The crab over the generations and two scales side by side, from constructed results."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from gaitlab.app.reproduction import verdicts
from gaitlab.app.reproduction.against import against_lines, load_against
from gaitlab.app.reproduction.render import render_readme
from gaitlab.app.reproduction.results import new_results
from gaitlab.app.reproduction.walks import FIGURE, draw_walks, walk_lines, walks_of
from tests.gaitlab.test_reproduction_verdicts import _experiment

GENERATIONS = 10


def _curve(start: float, end: float, distance: float) -> list[dict[str, Any]]:
    """A champion whose height goes from `start` to `end` block heights."""
    return [
        {
            "generation": g,
            "evaluations_total": 60 * (g + 1),
            "best_f": 3.0 - g * 0.1,
            "best_s": 3.0 - g * 0.1,
            "champion": 3.0 - g * 0.1,
            "champion_distance": distance * g / (GENERATIONS - 1),
            "champion_height_blocks": start + (end - start) * g / (GENERATIONS - 1),
        }
        for g in range(GENERATIONS)
    ]


@pytest.fixture
def medium() -> dict[str, Any]:
    """A medium-scale reproduction of the two crab walks whose no-posture crab sinks."""
    results = new_results({"scale": "medium", "seed": 1, "seeds": 5}, "medium")
    results["experiments"] = {
        "crab-walk": _experiment(height=1.0, distance=3.0),
        "crab-walk-no-posture": _experiment(height=0.6, distance=4.0),
    }
    for key, (start, end, distance) in {
        "crab-walk": (1.0, 1.0, 3.0),
        "crab-walk-no-posture": (1.5, 0.6, 4.0),
    }.items():
        for i, run in enumerate(results["experiments"][key]["runs"]):
            run["curve"] = _curve(start, end + 0.01 * i, distance)
    return results


def test_the_figure_and_table_follow_the_curves(medium: dict[str, Any], tmp_path: Path) -> None:
    assert draw_walks(tmp_path, medium) == tmp_path / "figures" / FIGURE
    assert (tmp_path / "figures" / FIGURE).stat().st_size > 0
    assert medium["walks"] == {"figure": f"figures/{FIGURE}"}
    lines = walk_lines(medium)
    rows = {line.split(" | ")[0]: line for line in lines if line.startswith("| ")}
    # Five marks up to the last generation; the no-posture crab sinks, the other stays.
    assert [r.strip("| ") for r in rows if r != "| generation"][-1] == str(GENERATIONS - 1)
    last = rows[f"| {GENERATIONS - 1}"]
    assert "1.02 blocks, 3.000 m (5)" in last and "0.62 blocks, 4.000 m (5)" in last
    first = rows[f"| {round((GENERATIONS - 1) / 5)}"]
    assert "1.30 blocks" in first  # 1.5 - 0.9 * 2/9, the median seed's
    assert f"![the crab's champion over the generations](figures/{FIGURE})" in lines


def test_curves_without_the_walk_draw_nothing(medium: dict[str, Any], tmp_path: Path) -> None:
    for entry in medium["experiments"].values():
        for run in entry["runs"]:
            for point in run["curve"]:
                del point["champion_height_blocks"], point["champion_distance"]
    medium["walks"] = {"figure": "stale.png"}
    assert walks_of(medium) == {}
    assert draw_walks(tmp_path, medium) is None
    assert "walks" not in medium and walk_lines(medium) == []
    assert not (tmp_path / "figures").exists()


def test_two_scales_side_by_side(medium: dict[str, Any], tmp_path: Path) -> None:
    small = copy.deepcopy(medium)
    small["scale"] = new_results({"scale": "small", "seed": 1, "seeds": 5}, "small")["scale"]
    small["experiments"]["crab-walk-no-posture"] = _experiment(height=1.8, distance=4.0)
    (tmp_path / "small").mkdir()
    (tmp_path / "small" / "results.json").write_text(json.dumps(small))
    medium["against"] = "../small"
    verdicts.judge_results(medium)
    other = load_against(medium, tmp_path / "medium")
    assert other is not None and other["scale"]["name"] == "small"
    lines = against_lines(medium, other)
    drags = next(line for line in lines if "drags its body" in line)
    # Small: the no-posture crab stands high (not confirmed); medium: it sinks (confirmed).
    assert drags.endswith("| not confirmed | confirmed |"), drags
    judged = [v for v in medium["findings"] + medium["targets"] if v["ok"] is not None]
    assert len([line for line in lines if line.startswith("| ") and "---" not in line]) == (
        len(judged) + 1
    )
    readme = render_readme(medium, tmp_path / "medium", other)
    assert "## Against scale `small`" in readme and "(../small/README.md)" in readme
    assert "against" not in new_results({"scale": "small", "seed": 1, "seeds": 5}, "small")
    assert against_lines(medium, None) == []


def test_a_missing_other_scale_says_what_to_do(medium: dict[str, Any], tmp_path: Path) -> None:
    medium["against"] = "../nowhere"
    with pytest.raises(FileNotFoundError, match="give --against again"):
        load_against(medium, tmp_path)
