"""EpisodeResult travels as plain JSON and comes back equal; presets are named."""

from __future__ import annotations

import json

import pytest

from sim.config import SimConfig
from sim.exceptions import UnknownTaskError
from sim.reference import reference_targets
from sim.result import EpisodeResult
from sim.runner import run_episode
from sim.tasks import DEFAULT_ROBOT_FOR_TASK, TASKS, robot_for_task, task_by_name


@pytest.mark.parametrize("name", sorted(TASKS))
def test_every_preset_runs_and_round_trips(name: str) -> None:
    sim = SimConfig(duration=0.5, trajectory_every=7)
    robot = robot_for_task(name)
    result = run_episode(
        reference_targets(robot.kind, sim), robot=robot, task=task_by_name(name), sim=sim
    )
    text = json.dumps(result.to_dict(), allow_nan=False)
    back = EpisodeResult.from_dict(json.loads(text))
    assert back == result
    assert result.ok and result.steps == sim.steps
    assert result.trajectory[0][0] == 0.0 and result.trajectory[-1][0] == pytest.approx(0.5)
    assert len(result.trajectory) == len(range(0, sim.steps + 1, 7)) + 1
    kind = task_by_name(name).kind
    assert bool(result.tip_trajectory) == (kind in ("reach", "touch"))
    if result.tip_trajectory:
        legs = min(len(task_by_name(name).active_legs), 2)
        assert len(result.tip_trajectory[0]) == 1 + 3 * legs


def test_default_robots_for_tasks() -> None:
    assert DEFAULT_ROBOT_FOR_TASK["crab-walk"] == "crab"
    assert DEFAULT_ROBOT_FOR_TASK["lizard-walk"] == "lizard"
    assert set(DEFAULT_ROBOT_FOR_TASK) == set(TASKS)
    assert robot_for_task("lizard-walk").kind == "lizard"


def test_unknown_task_lists_the_known_names() -> None:
    with pytest.raises(KeyError) as info:
        task_by_name("moonwalk")
    assert isinstance(info.value, UnknownTaskError)
    message = str(info.value)
    assert "moonwalk" in message
    for name in TASKS:
        assert name in message


def test_from_dict_rejects_unknown_fields() -> None:
    with pytest.raises(ValueError, match="unknown"):
        EpisodeResult.from_dict({"status": "ok", "bogus": 1})
