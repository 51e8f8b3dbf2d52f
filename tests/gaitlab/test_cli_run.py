"""`gaitlab run`: the embedded default end to end, as a user runs it."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests.scheduler.fleet import GAITLAB, ROOT, TINY, wait_for

pytestmark = pytest.mark.slow  # real `gaitlab run` processes driving whole demo runs

SETS = [arg for key, value in TINY.items() for arg in ("--set", f"{key}={json.dumps(value)}")]


def _run(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [GAITLAB, "run", *args], env=env, cwd=ROOT, capture_output=True, text=True, timeout=600
    )


def test_run_demo_finishes_and_writes_the_champion(gaitlab_env: dict[str, str]) -> None:
    done = _run(gaitlab_env, "demo", *SETS, "--seed", "4")
    assert done.returncode == 0, done.stderr[-2000:]
    assert "run 1 finished" in done.stdout
    assert "champion of run 1" in done.stdout
    folder = Path(gaitlab_env["GAITLAB_HOME"]) / "runs" / "1"
    champion = json.loads((folder / "champion.json").read_text())
    assert len(champion["programs"]) == 3 and champion["fitness"] > 0
    assert (folder / "champion.lisp").read_text().count("(") >= 1
    assert (folder / "champion.mp4").read_bytes()[4:8] == b"ftyp"
    assert (folder / "champion.png").read_bytes()[:4] == b"\x89PNG"

    again = _run(gaitlab_env, "--resume", "1")
    assert again.returncode == 2
    assert again.stderr.strip() == "error: run 1 is finished; nothing to resume"


def test_bad_overrides_are_one_line_errors(gaitlab_env: dict[str, str]) -> None:
    unknown = _run(gaitlab_env, "demo", "--set", "programs.populaton=8")
    assert unknown.returncode == 2
    assert unknown.stderr.strip().count("\n") == 0
    assert "evolution.programs has no field 'populaton'" in unknown.stderr
    bound = _run(gaitlab_env, "demo", "--set", "programs.population=0")
    assert bound.returncode == 2
    assert "evolution.programs.population" in bound.stderr
    preset = _run(gaitlab_env, "crab-run")
    assert preset.returncode == 2 and "known presets" in preset.stderr


def test_ctrl_c_stops_the_run_and_resume_finishes_it(gaitlab_env: dict[str, str]) -> None:
    home = Path(gaitlab_env["GAITLAB_HOME"])
    args = [*SETS, "--set", "generations=6", "--no-render"]
    proc = subprocess.Popen(
        [GAITLAB, "run", "demo", *args],
        env=gaitlab_env,
        cwd=ROOT,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    from db import queries
    from gaitlab.wiring.database import open_database

    def generations() -> int:
        if not (home / "gaitlab.db").exists():
            return 0
        with open_database(f"sqlite:///{home / 'gaitlab.db'}").begin() as session:
            run = queries.get_run(session=session, run_id=1)
            return 0 if run is None else run.generation

    wait_for(lambda: generations() >= 1, 300, "the first generation", every=0.3)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    assert "gaitlab run --resume 1" in out
    stopped_at = generations()
    assert 1 <= stopped_at < 6
    time.sleep(0.1)
    resumed = _run(gaitlab_env, "--resume", "1", "--no-render")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "run 1 finished" in resumed.stdout
    assert generations() == 6
