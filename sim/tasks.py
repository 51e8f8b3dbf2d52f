"""Named task presets of the thesis experiments (section 7.1) and their default robots."""

from __future__ import annotations

from types import MappingProxyType
from typing import Literal

from sim.config import ArenaConfig, RobotConfig, TaskConfig
from sim.exceptions import UnknownTaskError

__all__ = ["DEFAULT_ROBOT_FOR_TASK", "TASKS", "robot_for_task", "task_by_name"]

_B = RobotConfig().block_size  # presets are written in block units of the default creature
_WALL = ArenaConfig().half_size

TASKS: MappingProxyType[str, TaskConfig] = MappingProxyType(
    {
        # 7.1.1: one leg (front-left) reaches a point beside and above its rest tip; the body
        # frame is the initial centre pose, so the point stays put while the body shifts.
        "one-leg": TaskConfig(
            kind="reach",
            active_legs=(0,),
            target=(2 * _B, 2.5 * _B, 1.0 * _B),
            frame="body",
            posture_weight=0.0,
            jump_time=0.0,
        ),
        # 7.1.2: the two front legs touch above the front torso block. FL and FR are the only
        # adjacent pair whose mirrored motions can meet: a crab's legs swing in crosswise
        # planes, so two legs of one side never reach each other.
        "two-legs": TaskConfig(
            kind="touch",
            active_legs=(0, 1),
            target=(2 * _B, 0.0, 1.5 * _B),
            frame="body",
            posture_weight=0.0,
            jump_time=0.0,
        ),
        # 7.1.3.1: the centre block to a point beyond the left wall (+y): the crab walks
        # sideways.
        "crab-walk": TaskConfig(
            kind="walk",
            active_legs=(0, 1, 2, 3),
            target=(0.0, 2.0 * _WALL, 0.0),
            frame="world",
        ),
        # 7.1.3.2: a point in front (+x); with the drift measure the thesis found straight
        # walkers (without it they ran in circles).
        "lizard-walk": TaskConfig(
            kind="walk",
            active_legs=(0, 1, 2, 3),
            target=(2.0 * _WALL, 0.0, 0.0),
            frame="world",
            drift_weight=1.0,
        ),
    }
)

DEFAULT_ROBOT_FOR_TASK: MappingProxyType[str, Literal["crab", "lizard"]] = MappingProxyType(
    {"one-leg": "crab", "two-legs": "crab", "crab-walk": "crab", "lizard-walk": "lizard"}
)


def task_by_name(name: str) -> TaskConfig:
    """The preset called `name`; UnknownTaskError (a KeyError) lists the known names."""
    try:
        return TASKS[name]
    except KeyError:
        known = ", ".join(sorted(TASKS))
        raise UnknownTaskError(f"unknown task {name!r}; known tasks: {known}") from None


def robot_for_task(name: str, **overrides: object) -> RobotConfig:
    """The default creature for a preset, e.g. crab for "crab-walk", lizard for "lizard-walk"."""
    task_by_name(name)
    return RobotConfig.model_validate({"kind": DEFAULT_ROBOT_FOR_TASK[name], **overrides})
