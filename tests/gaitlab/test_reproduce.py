"""`gaitlab reproduce` at the tiny scale: real runs in SQL over seeds, baselines, sync at two
budgets, the ablation, figures from their sources, the README, parts and resume."""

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
from gaitlab.app.reproduction import SCALES, count_evaluations, experiments, parts, reproduce
from gaitlab.app.reproduction.plan import _run_config
from gaitlab.app.reproduction.render import render_readme
from gaitlab.wiring.database import open_database
from tests.scheduler.fleet import GAITLAB, ROOT, wait_for
from tests.scheduler.runs import make_settings

pytestmark = pytest.mark.slow  # whole tiny reproductions

SEEDS = 2
TINY = SCALES["tiny"]


@pytest.fixture(scope="module")
def done(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    home = tmp_path_factory.mktemp("reproduce")
    settings = make_settings(home / "home", GAITLAB_LOCAL_WORKERS=2)
    out = home / "results"
    lines: list[str] = []
    results = reproduce("tiny", out, seeds=SEEDS, settings=settings, log=lines.append)
    return {"results": results, "out": out, "settings": settings, "log": lines}


def test_every_experiment_ran_through_the_coordinator_over_its_seeds(done: dict[str, Any]) -> None:
    results, settings = done["results"], done["settings"]
    assert list(results["experiments"]) == [e.key for e in experiments(TINY)]
    sessions = open_database(settings.database)
    with sessions.begin() as session:
        rows = {int(r.id): r for r in session.scalars(select(Run)).all()}
        for exp in experiments(TINY):
            runs = results["experiments"][exp.key]["runs"]
            assert [r["config"]["seed"] for r in runs] == ([1, 2] if exp.repeated else [1])
            for record in runs:
                row = rows[record["run_id"]]
                assert row.status == "finished", exp.key
                assert row.best_fitness == pytest.approx(record["best_fitness"])
                assert queries.get_champion(session=session, run_id=row.id) is not None
                stored = ExperimentConfig.model_validate(row.config)
                assert stored == _run_config(TINY, exp, record["config"]["seed"])
        presets = sorted(str(r.preset) for r in rows.values())
    assert presets.count("sync") == len(TINY.syncs) * 2 * SEEDS
    for exp in experiments(TINY):  # a line per generation, the last with nothing left
        total = _run_config(TINY, exp, 1).evolution.generations
        lines = [line for line in done["log"] if line.startswith(f"[reproduce] {exp.key}:s1: ")]
        ends = [line for line in lines if f": generation {total}/{total}, " in line]
        assert len([line for line in lines if ": generation " in line]) == total, exp.key
        assert len(ends) == 1 and ends[0].endswith(" left"), exp.key
    assert set(results["parts"]) == {p.name for p in parts(TINY)}


def test_baselines_get_each_seeds_budget(done: dict[str, Any]) -> None:
    results = done["results"]
    assert set(results["baselines"]) == {"crab-walk", "lizard-walk"}
    for task, baselines in results["baselines"].items():
        runs = results["experiments"][task]["runs"]
        for method in ("random", "cma"):
            assert [b["seed"] for b in baselines[method]] == [1, 2]
            assert [b["evaluations"] for b in baselines[method]] == [r["evaluations"] for r in runs]
        assert baselines["reference"]["evaluations"] == 1
        assert baselines["reference_open"]["evaluations"] == 1
    long, short = results["experiments"]["crab-walk-long"], results["experiments"]["crab-walk"]
    assert long["runs"][0]["evaluations"] > short["runs"][0]["evaluations"]


def test_sync_fixes_the_crab_walk_champion_at_both_budgets(done: dict[str, Any]) -> None:
    results, settings = done["results"], done["settings"]
    crab = results["experiments"]["crab-walk"]["runs"][0]
    sessions = open_database(settings.database)
    with sessions.begin() as session:
        champion = queries.get_champion(session=session, run_id=crab["run_id"])
        assert champion is not None
        for budget in (s.budget for s in TINY.syncs):
            sync = results["sync"][str(budget)]
            assert sync["original"] == pytest.approx(champion.fitness)
            assert sync["original_sync"]["reversed"] == champion.sync["reversed"]
            assert sync["program_run"] == crab["run_id"]
            for model, runs in sync["runs"].items():
                assert [r["config"]["seed"] for r in runs] == [1, 2]
                for record in runs:
                    config = ExperimentConfig.model_validate(
                        session.get(Run, record["run_id"]).config
                    )
                    assert config.evolution.sync.model == model
                    assert config.evolution.max_evaluations == budget
                    assert all(p in config.evolution.fixed_program for p in champion.programs)
                    assert record["evaluations"] >= budget
                    assert 0 <= record["flag_mismatches"] <= 4
                    assert 0.0 <= record["phase_distance"] <= 0.5
    evaluations = {
        m: {r["evaluations"] for r in rs} for m, rs in results["sync"]["8"]["runs"].items()
    }
    assert evaluations["steady"] == evaluations["generational"]  # equal budgets


def test_figures_and_readme_come_from_the_measurements(done: dict[str, Any]) -> None:
    results, out = done["results"], done["out"]
    readme = (out / "README.md").read_text()
    saved = json.loads((out / "results.json").read_text())
    assert saved["format"] == 2 and readme == render_readme(saved, out)
    for key, entry in results["experiments"].items():
        first = entry["runs"][0]
        names = [Path(f).name for f in first["figures"]]
        rid = first["run_id"]
        limb = key in ("one-leg", "two-legs")  # scored on the leg tips: drawn, not the body
        for suffix in ("fitness", "tree-size", "tips" if limb else "trajectory"):
            assert f"run-{rid}-{suffix}.png" in names, (key, names)
        assert (f"run-{rid}-trajectory.png" in names) is not limb
        assert f"run-{rid}-champion.gif" in names
        figures = [*first["figures"], *entry.get("figures", [])]
        if len(entry["runs"]) > 1:
            assert f"figures/{key}/seeds.png" in figures
        for figure in figures:
            assert (out / figure).stat().st_size > 0 and f"]({figure})" in readme
        sources = json.loads((out / "figures" / key / "runs.json").read_text())["runs"]
        assert [s["run"]["id"] for s in sources] == [r["run_id"] for r in entry["runs"]]
        assert sources[0]["generations"] and sources[0]["trajectory"]["points"]
        if limb:  # measured again from the champion pair: the same episode, bit for bit
            tips = sources[0]["tips"]
            assert tips["fitness"] == tips["stored_fitness"] == first["best_fitness"]
            assert len(tips["points"][0]) == 1 + 3 * len(tips["legs"])
        assert f"### {key}:" in readme
    turns = [r["measures"].get("turn_degrees") for e in results["experiments"].values()
             for r in e["runs"]]  # fmt: skip
    assert any(t is not None for t in turns)  # measured where the champion moved at all
    for path in ("sync-8.png", "sync-16.png", "ablation.png", "crab-walk/baselines.png"):
        assert (out / "figures" / path).exists(), path
    assert len(results["findings"]) == 3 + 2 * len(TINY.syncs)
    # 2 walks x (desk, open floor); 2 tasks x (random, cma) x (fitness, distance); sync
    assert len(results["targets"]) == 4 + 8 + len(TINY.syncs)
    assert readme.count("## How the verdicts are judged") == 1
    verdicts = sum(readme.count(f"**{v}**") for v in ("confirmed", "not confirmed", "not judged"))
    assert verdicts == len(results["findings"]) + len(results["targets"])
    assert results["ablation"]["sentence"] in readme and "Without the posture penalty" in readme
    for part in parts(TINY):
        assert re.search(rf"\| {part.name} \| [^|]+ \| done \|", readme), part.name
    assert "not run yet" not in readme
    assert "`programs.population` 6 (thesis 500)" in readme
    assert "legacy" not in saved


def test_report_redraws_a_run_from_the_database(
    done: dict[str, Any], tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    rid = done["results"]["experiments"]["lizard-walk"]["runs"][0]["run_id"]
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


def test_reproduce_command_estimates_each_part(gaitlab_env: dict[str, str]) -> None:
    shown = subprocess.run(
        [GAITLAB, "reproduce", "--scale", "tiny", "--estimate", "--seeds", "1"],
        env=gaitlab_env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert shown.returncode == 0, shown.stderr[-2000:]
    for part in parts(TINY):
        assert re.search(rf"part {part.name} +\d+ episodes", shown.stdout), part.name
    assert "crab-walk random x1" in shown.stdout and "total" in shown.stdout
    one = subprocess.run(
        [GAITLAB, "reproduce", "--scale", "tiny", "--estimate", "--part", "sync-8"],
        env=gaitlab_env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert one.returncode == 0 and "part sync-8" in one.stdout and "part limbs" not in one.stdout
    for args, message in (
        (["--scale", "huge"], "unknown scale"),
        (["--scale", "tiny", "--part", "nope"], "unknown part 'nope'"),
    ):
        bad = subprocess.run(
            [GAITLAB, "reproduce", *args],
            env=gaitlab_env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert bad.returncode == 2 and message in bad.stderr


def test_count_evaluations_matches_a_real_run(done: dict[str, Any]) -> None:
    exp = next(e for e in experiments(TINY) if e.key == "crab-walk")
    runs = done["results"]["experiments"]["crab-walk"]["runs"]
    assert [count_evaluations(_run_config(TINY, exp, r["config"]["seed"])) for r in runs] == [
        r["evaluations"] for r in runs
    ]


def test_report_redraws_the_whole_reproduction_without_the_database(
    done: dict[str, Any], tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    copy = tmp_path / "results"
    shutil.copytree(done["out"], copy)
    drawn = [p for p in (copy / "figures").rglob("*") if p.suffix in (".png", ".gif")]
    for path in drawn:
        path.unlink()  # the figures go; their sources (runs.json, results.json) stay
    redrawn = subprocess.run(
        [GAITLAB, "report", "--reproduction", str(copy)],
        env=gaitlab_env,  # an empty database: nothing is read from it
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert redrawn.returncode == 0, redrawn.stderr[-2000:]
    assert all(p.exists() and p.stat().st_size > 0 for p in drawn)
    redrawn_readme = (copy / "README.md").read_text()
    assert "were last redrawn on" in redrawn_readme

    def normalise(text: str) -> str:
        return re.sub(r"Figures and this file were last redrawn on [^.]*\.\n\n", "", text)

    assert normalise(redrawn_readme) == (done["out"] / "README.md").read_text()
    # Results written before parts have no sources: they need their database.
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    shutil.copy(ROOT / "docs" / "results" / "results.json", legacy / "results.json")
    elsewhere = subprocess.run(
        [GAITLAB, "report", "--reproduction", str(legacy)],
        env=gaitlab_env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert elsewhere.returncode == 2 and "GAITLAB_HOME" in elsewhere.stderr
    assert "not in" in elsewhere.stderr


def _killed_midway(command: list[str], env: dict[str, str], checkpoint: Path) -> dict[str, Any]:
    """Start the reproduction `command`, SIGKILL it (the CLI and its pool: nothing cleans
    up) once it has finished a step and is driving the next, and return its checkpoint."""
    started = subprocess.Popen(
        command,
        env=env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )

    def midway() -> bool:
        try:
            state = json.loads(checkpoint.read_text())
        except (OSError, ValueError):
            return False
        return len(state["steps"]) >= 1 and state["pending"] is not None

    try:
        wait_for(midway, 300, "the part to be driving its second run")
    finally:
        os.killpg(started.pid, signal.SIGKILL)
        started.wait(timeout=30)
    state: dict[str, Any] = json.loads(checkpoint.read_text())
    return state


def test_parts_run_separately_and_an_interrupted_part_resumes(
    done: dict[str, Any], tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    out = tmp_path / "results"
    env = {
        **gaitlab_env,
        "GAITLAB_LOCAL_WORKERS": "2",
        "GAITLAB_LEASE_SECONDS": "3",
        "GAITLAB_POLL_SECONDS": "0.05",
    }
    base = [GAITLAB, "reproduce", "--scale", "tiny", "--out", str(out), "--seeds", str(SEEDS)]

    def run(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*base, *args], env=env, cwd=ROOT, capture_output=True, text=True, timeout=timeout
        )

    early = run("--part", "sync-8")
    assert early.returncode == 2 and "needs part walks-crab" in early.stderr
    limbs = run("--part", "limbs", "--no-gif")
    assert limbs.returncode == 0, limbs.stderr[-2000:]
    first = json.loads((out / "results.json").read_text())
    assert list(first["parts"]) == ["limbs"]
    readme = (out / "README.md").read_text()
    assert re.search(r"\| limbs \| [^|]+ \| done \|", readme)
    assert re.search(r"\| walks-crab \| [^|]+ \| not run yet \|", readme)
    assert "--part walks-crab" in readme and "--part limbs\n" not in readme

    checkpoint = out / "checkpoint.json"
    state = _killed_midway([*base, "--part", "walks-crab", "--no-gif"], env, checkpoint)
    pending = state["pending"]["run_id"]
    kept = {step: record["run_id"] for step, record in state["steps"].items()}
    fresh = run("--part", "walks-crab")
    assert fresh.returncode == 2 and "add --resume to continue it" in fresh.stderr
    assert json.loads(checkpoint.read_text()) == state  # nothing was lost
    wrong = subprocess.run(
        [*base[:-1], "3", "--part", "walks-crab", "--resume"],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert wrong.returncode == 2 and "--seeds" in wrong.stderr
    resumed = run("--part", "walks-crab", "--resume", "--no-gif")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"resuming run {pending}" in resumed.stdout
    assert not checkpoint.exists()
    results = json.loads((out / "results.json").read_text())
    assert list(results["parts"]) == ["limbs", "walks-crab"]  # both parts, in one file
    assert results["experiments"]["one-leg"] == first["experiments"]["one-leg"]
    ids = {
        f"{key}:s{r['config']['seed']}": r["run_id"]
        for key, entry in results["experiments"].items()
        for r in entry["runs"]
    }
    assert {k: ids[k] for k in kept} == kept  # the steps done were not run again
    assert pending in ids.values()  # the interrupted run was resumed, not restarted
    readme = (out / "README.md").read_text()
    assert re.search(r"\| walks-crab \| [^|]+ \| done \|", readme)
    assert re.search(r"\| sync-8 \| [^|]+ \| not run yet \|", readme)
    # Determinism across the crash and the parts: the numbers of the whole reproduction.
    reference = done["results"]["experiments"]
    for key in ("one-leg", "two-legs", "crab-walk", "crab-walk-no-posture"):
        got = [(r["best_fitness"], r["evaluations"]) for r in results["experiments"][key]["runs"]]
        want = [(r["best_fitness"], r["evaluations"]) for r in reference[key]["runs"]]
        assert got == want, key
    again = run("--part", "limbs")
    assert again.returncode == 0 and "part limbs: done already" in again.stdout
    sessions = open_database(f"sqlite:///{tmp_path / 'home' / 'gaitlab.db'}")
    with sessions.begin() as session:
        assert session.scalar(select(Run.id).where(Run.status != "finished")) is None


def test_a_part_resumes_in_another_session_without_its_database(
    done: dict[str, Any], tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    # A reproduction stops midway through a part: what its finished steps measured is in
    # docs/results (the checkpoint), and the next one, on a fresh clone with an empty
    # database, keeps those steps, runs the rest, and its sync parts find the crab-walk
    # champion in the figure sources.
    out = tmp_path / "results"
    base = [GAITLAB, "reproduce", "--scale", "tiny", "--out", str(out), "--seeds", str(SEEDS)]

    def env(session: str) -> dict[str, str]:
        return {
            **gaitlab_env,
            "GAITLAB_HOME": str(tmp_path / session),
            "GAITLAB_LOCAL_WORKERS": "2",
            "GAITLAB_POLL_SECONDS": "0.05",
        }

    def run(session: str, *args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*base, *args], env=env(session), cwd=ROOT, capture_output=True, text=True, timeout=600
        )

    state = _killed_midway(
        [*base, "--part", "walks-crab", "--no-gif"], env("first"), out / "checkpoint.json"
    )
    kept = set(state["steps"])
    assert all("kept" in record for record in state["steps"].values())
    shutil.rmtree(tmp_path / "first")  # that session's database is gone with its machine

    second = run("second", "--part", "walks-crab", "--resume", "--no-gif")
    assert second.returncode == 0, second.stderr[-2000:]
    assert "is not in this database" in second.stdout  # the interrupted run, run again
    assert not any(f"[reproduce] {step}: running" in second.stdout for step in kept)
    third = run("third", "--part", "sync-8")
    assert third.returncode == 0, third.stderr[-2000:]

    results = json.loads((out / "results.json").read_text())
    assert list(results["parts"]) == ["walks-crab", "sync-8"]
    reference = done["results"]
    for key in ("crab-walk", "crab-walk-no-posture"):
        runs = results["experiments"][key]["runs"]
        got = [(r["best_fitness"], r["evaluations"]) for r in runs]
        wanted = reference["experiments"][key]["runs"]
        assert got == [(r["best_fitness"], r["evaluations"]) for r in wanted], key
        assert all(r["measures"] is not None for r in runs)
    got_sync, want_sync = results["sync"]["8"], reference["sync"]["8"]
    assert got_sync["original"] == want_sync["original"]
    for model, runs in want_sync["runs"].items():
        got = [(r["final_best_s"], r["phase_distance"]) for r in got_sync["runs"][model]]
        assert got == [(r["final_best_s"], r["phase_distance"]) for r in runs], model
