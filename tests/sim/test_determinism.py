"""Same inputs, same result, bit for bit: in one process, across processes, interleaved."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from sim.config import RobotConfig, SimConfig
from sim.reference import reference_targets
from sim.runner import Episode, run_episode
from sim.tasks import task_by_name

ROOT = Path(__file__).resolve().parents[2]
SIM = SimConfig(duration=1.5)


def _comparable(result_dict: dict) -> str:
    result_dict = dict(result_dict, seconds=0.0)
    return json.dumps(result_dict, sort_keys=True)


def _run(kind: str, task: str) -> str:
    robot = RobotConfig(kind=kind)
    result = run_episode(
        reference_targets(kind, SIM), robot=robot, task=task_by_name(task), sim=SIM
    )
    return _comparable(result.to_dict())


def test_twice_in_one_process() -> None:
    assert _run("crab", "crab-walk") == _run("crab", "crab-walk")


def test_in_another_process() -> None:
    code = (
        f"import sys; sys.path.insert(0, {str(ROOT)!r});"
        "from tests.sim.test_determinism import _run; print(_run('crab', 'crab-walk'))"
    )
    out = (
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
        )
        .stdout.strip()
        .splitlines()[-1]
    )
    assert out == _run("crab", "crab-walk")


def test_two_live_episodes_interleaved_do_not_affect_each_other() -> None:
    crab, lizard = RobotConfig(kind="crab"), RobotConfig(kind="lizard")
    alone_crab = _run("crab", "crab-walk")
    alone_lizard = _run("lizard", "lizard-walk")
    a = Episode(reference_targets("crab", SIM), robot=crab, task=task_by_name("crab-walk"), sim=SIM)
    b = Episode(
        reference_targets("lizard", SIM), robot=lizard, task=task_by_name("lizard-walk"), sim=SIM
    )
    try:
        assert a.client != b.client
        going = True
        while going:
            going = a.step() | b.step()
        ra, rb = a.result(), b.result()
    finally:
        a.close()
        b.close()
    assert _comparable(ra.to_dict()) == alone_crab
    assert _comparable(rb.to_dict()) == alone_lizard


def test_targets_are_not_modified() -> None:
    targets = reference_targets("crab", SIM)
    before = targets.copy()
    run_episode(targets, robot=RobotConfig(), task=task_by_name("crab-walk"), sim=SIM)
    assert np.array_equal(targets, before)
