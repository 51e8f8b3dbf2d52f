"""`gaitlab reproduce` at the tiny scale: real runs in SQL, baselines, figures, README."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import select

from core.config import ExperimentConfig
from db import queries
from db.models import Run
from gaitlab.app.reproduction import (
    SCALES,
    count_evaluations,
    estimate,
    experiments,
    render_readme,
    reproduce,
)
from gaitlab.wiring.database import open_database
from tests.scheduler.fleet import GAITLAB, ROOT, wait_for
from tests.scheduler.runs import make_settings

pytestmark = pytest.mark.slow  # whole tiny reproductions

SEEDS = 2


@pytest.fixture(scope="module")
def done(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    home = tmp_path_factory.mktemp("reproduce")
    settings = make_settings(home / "home", GAITLAB_LOCAL_WORKERS=2)
    out = home / "results"
    lines: list[str] = []
    results = reproduce("tiny", out, seeds=SEEDS, settings=settings, log=lines.append)
    return {"results": results, "out": out, "settings": settings, "log": lines}


def test_scales_are_defined_once_and_the_estimate_counts_the_engine() -> None:
    assert set(SCALES) == {"tiny", "small", "paper"}
    tiny = SCALES["tiny"]
    plan = estimate(tiny, SEEDS, episode_seconds=0.5, workers=2)
    assert plan["episodes"] == sum(n for _, n in plan["rows"])
    assert plan["seconds"] == pytest.approx(plan["episodes"] * 0.5 * 0.5 / 10 / 2)
    assert {name for name, _ in plan["rows"]} >= {e.key for e in experiments(tiny)}
    small = estimate(SCALES["small"], 5, episode_seconds=0.5, workers=2)
    assert 3600 <= small["seconds"] <= 2 * 3600  # the small scale is planned for 1-2 h
    assert small["duration"] == 10.0


def test_every_preset_ran_through_the_coordinator(done: dict[str, Any]) -> None:
    results, settings = done["results"], done["settings"]
    keys = [
        "one-leg",
        "two-legs",
        "crab-walk",
        "crab-walk-no-posture",
        "lizard-walk",
        "lizard-walk-no-drift",
        "crab-walk-long",
    ]
    assert list(results["runs"]) == keys
    sessions = open_database(settings.database)
    with sessions.begin() as session:
        rows = {int(r.id): r for r in session.scalars(select(Run)).all()}
        for key, record in results["runs"].items():
            row = rows[record["run_id"]]
            assert row.status == "finished", key
            assert row.best_fitness == pytest.approx(record["best_fitness"])
            assert queries.get_champion(session=session, run_id=row.id) is not None
        presets = sorted(str(r.preset) for r in rows.values())
    assert presets.count("sync") == 2 * SEEDS
    assert {"one-leg", "two-legs", "crab-walk", "lizard-walk"} <= set(presets)


def test_baselines_get_the_same_budget(done: dict[str, Any]) -> None:
    results = done["results"]
    assert set(results["baselines"]) == {"crab-walk", "lizard-walk"}
    for task, baselines in results["baselines"].items():
        budget = results["runs"][task]["evaluations"]
        assert budget > 0
        assert baselines["random"]["evaluations"] == budget
        assert baselines["cma"]["evaluations"] == budget
        assert baselines["reference"]["evaluations"] == 1
        assert baselines["reference_open"]["evaluations"] == 1
    long, short = results["runs"]["crab-walk-long"], results["runs"]["crab-walk"]
    assert long["config"]["generations"] > short["config"]["generations"]
    assert long["evaluations"] > short["evaluations"]


def test_sync_fixes_the_crab_walk_champion(done: dict[str, Any]) -> None:
    results, settings = done["results"], done["settings"]
    sync = results["sync"]
    sessions = open_database(settings.database)
    with sessions.begin() as session:
        champion = queries.get_champion(
            session=session, run_id=results["runs"]["crab-walk"]["run_id"]
        )
        assert champion is not None
        assert sync["original"] == pytest.approx(champion.fitness)
        for model, runs in sync["runs"].items():
            assert [r["config"]["seed"] for r in runs] == [1, 2]
            for record in runs:
                row = session.get(Run, record["run_id"])
                config = ExperimentConfig.model_validate(row.config)
                assert config.evolution.sync.model == model
                assert config.evolution.fixed_program is not None
                assert all(p in config.evolution.fixed_program for p in champion.programs)
    # Equal evaluations for both models.
    assert sync["evaluations"]["steady"] == sync["evaluations"]["generational"]
    assert len(sync["gaps"]["steady"]) == SEEDS


def test_figures_and_readme_come_from_the_measurements(done: dict[str, Any]) -> None:
    results, out = done["results"], done["out"]
    readme = (out / "README.md").read_text()
    saved = json.loads((out / "results.json").read_text())
    assert readme == render_readme(saved, out)  # the README is the template of results.json
    for key, record in results["runs"].items():
        names = [Path(f).name for f in record["figures"]]
        rid = record["run_id"]
        for suffix in ("fitness", "tree-size", "trajectory"):
            assert f"run-{rid}-{suffix}.png" in names, (key, names)
        assert f"run-{rid}-champion.gif" in names
        for figure in record["figures"]:
            assert Path(figure).stat().st_size > 0
            assert Path(figure).resolve().relative_to(out.resolve()).as_posix() in readme
        assert f"### {key}:" in readme
    assert (out / "figures" / "sync.png").exists()
    assert (out / "figures" / "crab-walk" / "baselines.png").exists()
    assert len(results["findings"]) == 5 and len(results["targets"]) == 4
    assert (
        readme.count("**confirmed**")
        + readme.count("**not confirmed**")
        + readme.count("**not measured**")
        == 9
    )
    assert "gaitlab reproduce --scale tiny" in readme
    assert "500 x 200" in readme
    crab = results["runs"]["crab-walk"]
    assert f"| crab-walk | gaitlab (run {crab['run_id']}) | {crab['evaluations']} |" in readme
    assert re.search(r"Estimated before the run: \d+ episodes", readme)


def test_report_redraws_a_run_from_the_database(
    done: dict[str, Any], tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    rid = done["results"]["runs"]["lizard-walk"]["run_id"]
    env = {**gaitlab_env, "GAITLAB_HOME": str(done["settings"].home)}
    report = subprocess.run(
        [GAITLAB, "report", str(rid), "--local", "--out", str(tmp_path)],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert report.returncode == 0, report.stderr[-2000:]
    assert (tmp_path / f"run-{rid}-trajectory.png").exists()
    assert (tmp_path / f"run-{rid}-fitness.png").exists()


def test_reproduce_command_is_registered(gaitlab_env: dict[str, str]) -> None:
    shown = subprocess.run(
        [GAITLAB, "reproduce", "--scale", "tiny", "--estimate", "--seeds", "1"],
        env=gaitlab_env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert shown.returncode == 0, shown.stderr[-2000:]
    assert "total" in shown.stdout and "crab-walk random" in shown.stdout
    bad = subprocess.run(
        [GAITLAB, "reproduce", "--scale", "huge"],
        env=gaitlab_env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "unknown scale" in bad.stderr


def test_count_evaluations_matches_a_real_run(done: dict[str, Any]) -> None:
    from gaitlab.app.reproduction.plan import _config

    tiny = SCALES["tiny"]
    exp = next(e for e in experiments(tiny) if e.key == "crab-walk")
    config = _config(tiny, exp.preset, exp.overrides, 1, "x")
    assert count_evaluations(config) == done["results"]["runs"]["crab-walk"]["evaluations"]


def test_report_redraws_the_whole_reproduction_from_the_database(
    done: dict[str, Any], tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    copy = tmp_path / "results"
    shutil.copytree(done["out"], copy)
    shutil.rmtree(copy / "figures")
    env = {**gaitlab_env, "GAITLAB_HOME": str(done["settings"].home)}
    redrawn = subprocess.run(
        [GAITLAB, "report", "--reproduction", str(copy)],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert redrawn.returncode == 0, redrawn.stderr[-2000:]
    saved = json.loads((copy / "results.json").read_text())
    for key, record in saved["runs"].items():
        assert record["figures"], key
        for figure in record["figures"]:
            assert Path(figure).is_relative_to(copy) and Path(figure).stat().st_size > 0
    assert (copy / "figures" / "sync.png").exists()
    # Same database, same measurements: the README comes out the same, word for word, but
    # for the folder and the note that it was redrawn.
    redrawn_readme = (copy / "README.md").read_text()
    assert "This file was last redrawn that way on" in redrawn_readme

    def normalise(text: str) -> str:
        text = re.sub(r" This file was last redrawn that way on [^.]*\.", "", text)
        return text.replace(str(copy), "OUT").replace(str(done["out"]), "OUT")

    assert normalise(redrawn_readme) == normalise((done["out"] / "README.md").read_text())
    elsewhere = subprocess.run(
        [GAITLAB, "report", "--reproduction", str(copy)],
        env=gaitlab_env,  # an empty database: the runs are not there
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert elsewhere.returncode == 2 and "GAITLAB_HOME" in elsewhere.stderr
    assert "not in" in elsewhere.stderr


def test_an_interrupted_reproduction_resumes_where_it_stopped(
    done: dict[str, Any], tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    out = tmp_path / "results"
    env = {
        **gaitlab_env,
        "GAITLAB_LOCAL_WORKERS": "2",
        "GAITLAB_LEASE_SECONDS": "3",
        "GAITLAB_POLL_SECONDS": "0.05",
    }
    args = [GAITLAB, "reproduce", "--scale", "tiny", "--out", str(out), "--seeds", "1"]
    first = subprocess.Popen(
        args,
        env=env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    checkpoint = out / "checkpoint.json"

    def midway() -> bool:
        try:
            state = json.loads(checkpoint.read_text())
        except (OSError, ValueError):
            return False
        return len(state["runs"]) >= 3 and state["pending"] is not None

    try:
        wait_for(midway, 300, "the reproduction to be driving its fourth run")
    finally:
        os.killpg(first.pid, signal.SIGKILL)  # the CLI and its pool: nothing cleans up
        first.wait(timeout=30)
    state = json.loads(checkpoint.read_text())
    pending = state["pending"]["run_id"]
    kept = {key: record["run_id"] for key, record in state["runs"].items()}
    fresh = subprocess.run(args, env=env, cwd=ROOT, capture_output=True, text=True)
    assert fresh.returncode == 2 and "add --resume to continue it" in fresh.stderr
    assert json.loads(checkpoint.read_text()) == state  # nothing was lost
    wrong = subprocess.run(
        [*args[:-1], "2", "--resume"], env=env, cwd=ROOT, capture_output=True, text=True
    )
    assert wrong.returncode == 2 and "--seeds" in wrong.stderr
    resumed = subprocess.run(
        [*args, "--resume"], env=env, cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"resuming run {pending}" in resumed.stdout
    assert not checkpoint.exists()
    results = json.loads((out / "results.json").read_text())
    ids = {key: record["run_id"] for key, record in results["runs"].items()}
    assert {k: ids[k] for k in kept} == kept  # the steps done were not run again
    assert pending in ids.values()  # the interrupted run was resumed, not restarted
    sessions = open_database(f"sqlite:///{tmp_path / 'home' / 'gaitlab.db'}")
    with sessions.begin() as session:
        assert session.scalar(select(Run.id).where(Run.status != "finished")) is None
        assert len(session.scalars(select(Run.id)).all()) == len(ids) + 2  # + sync x 2
    # Determinism across the crash: the same numbers as the uninterrupted reproduction.
    reference = done["results"]
    for key, record in results["runs"].items():
        assert record["best_fitness"] == reference["runs"][key]["best_fitness"], key
        assert record["evaluations"] == reference["runs"][key]["evaluations"], key
    for task, baselines in results["baselines"].items():
        for method, outcome in baselines.items():
            expected = reference["baselines"][task][method]["best_fitness"]
            assert outcome["best_fitness"] == expected, (task, method)
    assert (
        results["sync"]["runs"]["steady"][0]["final_best_s"]
        == (reference["sync"]["runs"]["steady"][0]["final_best_s"])
    )
