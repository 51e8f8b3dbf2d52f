"""gaitlab.app.compare: the comparison figure from GET /compare's JSON."""

from __future__ import annotations

from pathlib import Path

from gaitlab.app.compare import draw_comparison, write_comparison


def _comparison(runs: int) -> dict:  # type: ignore[type-arg]
    metrics = ("best_f", "mean_f", "tree_size_mean", "evaluations")
    series = [
        {
            "run_id": i + 1,
            "generation": [0, 1, 2],
            "evaluations_cumulative": [10, 20, 30],
            "best_f": [3.0 - i, 2.0, None],
            "mean_f": [4.0, 3.0, 2.5],
            "tree_size_mean": [5.0, 6.0, 7.0],
            "evaluations": [10, 10, 10],
        }
        for i in range(runs)
    ]
    band = {m: [1.0, 2.0, 3.0] for m in metrics}
    spread = {"x": [0, 1, 2], "n": [runs] * 3, "mean": band, "sd": band, "min": band, "max": band}
    return {
        "runs": [{"id": i + 1, "name": f"r{i}", "seed": i} for i in range(runs)],
        "series": series,
        "by_generation": spread,
        "by_evaluations": {**spread, "x": [10, 20, 30]},
        "differing": ["seed", "evolution.programs.population"],
        "champions": [None] + [{"fitness": 1.0, "distance": 2.0}] * (runs - 1),
    }


def test_the_figure_has_the_curves_the_band_and_the_champions(tmp_path: Path) -> None:
    fig = draw_comparison(_comparison(3))
    axes = fig.axes
    assert len(axes) == 6
    assert len(axes[0].lines) == 4  # three runs and their mean
    assert len(axes[0].collections) == 1  # the min-max band
    assert [p.get_height() for p in axes[5].patches][1:] == [2.0, 2.0]
    assert "evolution.programs.population" in fig._suptitle.get_text()
    path = write_comparison(_comparison(1), tmp_path / "sub" / "c.png", axis="evaluations")
    assert path.read_bytes()[:4] == b"\x89PNG"
