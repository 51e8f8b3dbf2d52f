"""`gaitlab eval`: JSON out, renders, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gaitlab.cli.evaluate import UsageError, parse_sync_spec
from gaitlab.cli.main import app

runner = CliRunner()
SHORT = ["--duration", "0.3"]


def _error_line(result) -> str:
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    return lines[0]


def test_eval_prints_the_result_as_json() -> None:
    result = runner.invoke(
        app, ["eval", "--task", "crab-walk", "--gait", "reference", "--json", *SHORT]
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["status"] == "ok" and data["robot"] == "crab" and data["steps"] == 30


def test_eval_renders_plot_and_video(tmp_path: Path) -> None:
    plot, video = tmp_path / "p.png", tmp_path / "v.mp4"
    result = runner.invoke(
        app,
        [
            "eval",
            "--task",
            "lizard-walk",
            "--plot",
            str(plot),
            "--video",
            str(video),
            "--width",
            "96",
            "--height",
            "72",
            "--fps",
            "10",
            *SHORT,
        ],
    )
    assert result.exit_code == 0, result.output
    assert "lizard" in result.stdout
    assert plot.stat().st_size > 10_000 and video.stat().st_size > 1_000


def test_eval_takes_a_raw_target_file(tmp_path: Path) -> None:
    path = tmp_path / "t.npy"
    np.save(path, np.zeros((30, 12)))
    result = runner.invoke(app, ["eval", "--targets", str(path), "--json", *SHORT])
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--robot", "spider"], "unknown robot"),
        (["--task", "moonwalk"], "unknown task"),
        (["--gait", "hop"], "unknown gait"),
        (["--program", "x.lisp", "--sync", "+:0,+:1/2"], "4 comma-separated"),
        (["--program", "x.lisp"], "cannot read program file"),
        (["--width", "0"], "--width"),
        (["--height", "361"], "--height"),
        (["--fps", "0"], "--fps"),
        (["--duration", "-1"], "bad setting"),
        (["--plot", "/nonexistent/dir/p.png"], "cannot write"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: list[str], words: str) -> None:
    assert words in _error_line(runner.invoke(app, ["eval", *SHORT, *args]))


@pytest.mark.parametrize(
    ("array", "words"),
    [(np.zeros((29, 12)), "shape"), (np.full((30, 12), np.nan), "non-finite")],
)
def test_bad_target_files_exit_2(tmp_path: Path, array: np.ndarray, words: str) -> None:
    path = tmp_path / "bad.npy"
    np.save(path, array)
    line = _error_line(runner.invoke(app, ["eval", "--targets", str(path), *SHORT]))
    assert words in line


def test_help_has_an_example() -> None:
    result = runner.invoke(app, ["eval", "--help"])
    assert result.exit_code == 0
    assert "gaitlab eval --task crab-walk" in result.stdout


def test_sync_spec() -> None:
    assert parse_sync_spec("+:0,+:1/2,-:1/4,-:0.75") == (
        [False, False, True, True],
        [0.0, 0.5, 0.25, 0.75],
    )
    for bad in (
        "+:0,+:1/2,-:1/4",
        "*:0,+:0,+:0,+:0",
        "+:1,+:0,+:0,+:0",
        "+:x,+:0,+:0,+:0",
        "+:1/0,+:0,+:0,+:0",
        "+0,+:0,+:0,+:0",
    ):
        with pytest.raises(UsageError):
            parse_sync_spec(bad)


def test_an_error_in_a_real_process_is_one_line_on_stderr() -> None:
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run(
        [sys.executable, "-m", "gaitlab.cli", "eval", "--robot", "spider", *SHORT],
        capture_output=True,
        text=True,
        cwd=root,
        env=env,
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: unknown robot 'spider'; known robots: crab, lizard"
    ]
    assert done.stdout == ""


def test_bad_program_files_exit_2(tmp_path: Path) -> None:
    pytest.importorskip("evolution.targets")
    sync = ["--sync", "+:0,+:1/2,-:1/4,-:3/4"]
    broken = tmp_path / "broken.lisp"
    broken.write_text("(+ x")
    assert "bad program file" in _error_line(
        runner.invoke(app, ["eval", "--program", str(broken), *sync, *SHORT])
    )
    good = tmp_path / "good.lisp"
    good.write_text("(sin x)\n(cos x)\n(* 0.5 x)\n")
    line = _error_line(
        runner.invoke(
            app, ["eval", "--program", str(good), *sync, "--function-set", "nope", *SHORT]
        )
    )
    assert "unknown function set" in line
    missing = tmp_path / "missing.lisp"
    assert "cannot read" in _error_line(
        runner.invoke(app, ["eval", "--program", str(missing), *sync, *SHORT])
    )


def test_a_program_file_brings_its_own_sync_form(tmp_path: Path) -> None:
    bare = tmp_path / "bare.lisp"
    bare.write_text("x\n(sin x)\n0.1\n")
    assert "give --sync" in _error_line(
        runner.invoke(app, ["eval", "--program", str(bare), *SHORT])
    )
    with_sync = tmp_path / "champion.lisp"
    with_sync.write_text(bare.read_text() + "(sync +:0 +:1/2 -:1/4 -:3/4)\n")
    own = runner.invoke(app, ["eval", "--program", str(with_sync), "--json", *SHORT])
    assert own.exit_code == 0, own.output
    spec = "+:0,+:1/2,-:1/4,-:3/4"
    given = runner.invoke(app, ["eval", "--program", str(bare), "--sync", spec, "--json", *SHORT])
    assert json.loads(own.stdout)["fitness"] == json.loads(given.stdout)["fitness"]


def test_a_program_pair_reproduces_the_reference_gait(tmp_path: Path) -> None:
    pytest.importorskip("evolution.targets")
    from sim.config import RobotConfig, SimConfig
    from sim.reference import GAITS, reference_targets
    from sim.runner import run_episode
    from sim.tasks import task_by_name

    gait = GAITS["crab"]
    lisp = tmp_path / "crab.lisp"
    lisp.write_text(
        "".join(
            f"(+ {c!r} (* {a!r} (sin (+ x {ph!r}))))\n"
            for c, a, ph in zip(gait.offset, gait.amplitude, gait.phase, strict=True)
        )
    )
    sync = ",".join(
        f"{'+' if d > 0 else '-'}:{s}" for d, s in zip(gait.direction, gait.shift, strict=True)
    )
    result = runner.invoke(
        app,
        [
            "eval",
            "--program",
            str(lisp),
            "--sync",
            sync,
            "--period",
            str(gait.period),
            "--json",
            "--duration",
            "1.0",
        ],
    )
    assert result.exit_code == 0, result.output
    sim = SimConfig(duration=1.0)
    direct = run_episode(
        reference_targets("crab", sim), robot=RobotConfig(), task=task_by_name("crab-walk"), sim=sim
    )
    assert json.loads(result.stdout)["fitness"] == pytest.approx(direct.fitness, abs=1e-9)


@pytest.mark.parametrize("task", ["crab-walk", "one-leg"])
def test_eval_evaluates_a_pair_as_a_worker_and_post_evaluate_do(task: str, tmp_path: Path) -> None:
    """One evaluate path: `gaitlab eval --program` builds the setup POST /evaluate builds
    (EvaluationSetup.for_task) and runs it as a worker's job does, bit for bit."""
    from core.records import EvaluationSetup
    from evolution.records import Pair
    from worker.jobs import evaluate_pair

    program = tmp_path / "p.lisp"
    program.write_text("(* 0.5 (sin x))\n(cos x)\n0.2\n")
    spec = "+:0,-:1/2,+:1/4,-:3/4"
    cli = runner.invoke(
        app, ["eval", "--task", task, "--program", str(program), "--sync", spec, "--json", *SHORT]
    )
    assert cli.exit_code == 0, cli.output
    reversed_, phases = parse_sync_spec(spec)
    pair = Pair(("(* 0.5 (sin x))", "(cos x)", "0.2"), "gaitlab-1", tuple(reversed_), tuple(phases))
    setup = EvaluationSetup.for_task(task, sim={"duration": 0.3})
    job = evaluate_pair("p", pair, setup)
    assert json.loads(cli.stdout)["fitness"] == job.fitness
