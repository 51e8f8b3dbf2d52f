"""Each fitness term moves the right way on constructed trajectories (thesis 7.1.3.1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config import RobotConfig, SimConfig, TaskConfig
from sim.fitness import score

ROBOT = RobotConfig()
SIM = SimConfig(duration=5.0)
B = ROBOT.block_size
STEPS = SIM.steps
TASK = TaskConfig(kind="walk", target=(0.0, 3.0, 0.0), jump_time=1.0, lateral_weight=2.0)


def _path(y_end: float, *, x: np.ndarray | float = 0.0, z: float = B) -> np.ndarray:
    """A straight, steady walk from the origin to (x, y_end), at height z."""
    n = STEPS + 1
    pos = np.zeros((n, 3))
    pos[:, 0] = x
    pos[:, 1] = np.linspace(0.0, y_end, n)
    pos[:, 2] = z
    return pos


def _score(pos: np.ndarray, task: TaskConfig = TASK):
    orn = np.tile([0.0, 0.0, 0.0, 1.0], (len(pos), 1))
    return score(task, ROBOT, SIM, pos, orn, None)


def test_steady_walk_scores_the_remaining_distance() -> None:
    s = _score(_path(1.0))
    # jump prevention shifts the target by the first second's 0.2 m, so 0.8 m were won
    assert s.jump_shift == pytest.approx(0.2, abs=1e-3)
    assert s.fitness == pytest.approx(3.0 - 0.8, abs=1e-3)
    assert s.terms["posture"] == 0.0 and s.terms["lateral"] == pytest.approx(0.0, abs=1e-9)
    assert s.covered_along == pytest.approx(1.0)


def test_dragging_the_body_pays_the_posture_penalty() -> None:
    upright = _score(_path(1.0, z=B))
    dragged = _score(_path(1.0, z=0.5 * B))
    too_high = _score(_path(1.0, z=1.5 * B))
    assert dragged.terms["posture"] == pytest.approx(3.0)  # all the time, times the 3 m
    assert too_high.terms["posture"] == pytest.approx(3.0)
    assert dragged.fitness > upright.fitness + 2.9
    half = _path(1.0)
    half[: STEPS // 2, 2] = 0.5 * B
    assert 0 < _score(half).terms["posture"] < dragged.terms["posture"]
    off = TaskConfig(**{**TASK.model_dump(), "posture_weight": 0.0})
    assert _score(_path(1.0, z=0.5 * B), off).terms["posture"] == 0.0


def test_a_lunge_in_the_first_second_wins_nothing() -> None:
    lunge = np.zeros((STEPS + 1, 3))
    lunge[:, 2] = B
    lunge[1:50, 1] = np.linspace(0.0, 0.8, 49)  # 0.8 m in half a second, then stays
    lunge[50:, 1] = 0.8
    s = _score(lunge)
    assert s.jump_shift == pytest.approx(0.8)
    assert s.fitness == pytest.approx(3.0)  # as if it had never moved
    without = TaskConfig(**{**TASK.model_dump(), "jump_time": 0.0})
    assert _score(lunge, without).fitness == pytest.approx(2.2)


def test_lateral_weight_counts_across_the_course_more() -> None:
    sideways = _path(1.0, x=np.linspace(0.0, 0.5, STEPS + 1))
    straight = _score(_path(1.0))
    s = _score(sideways)
    assert s.terms["lateral"] > 0.05
    assert s.fitness > straight.fitness
    even = TaskConfig(**{**TASK.model_dump(), "lateral_weight": 1.0})
    assert _score(sideways, even).terms["lateral"] == pytest.approx(0.0, abs=1e-9)


def test_drift_penalty_grows_off_course() -> None:
    task = TaskConfig(**{**TASK.model_dump(), "drift_weight": 1.0, "drift_tolerance": 0.3})
    penalties = []
    for off in (0.0, 0.2, 0.5, 1.0):
        pos = _path(1.0, x=np.linspace(0.0, off, STEPS + 1))
        penalties.append(_score(pos, task).terms["drift"])
    assert penalties[0] == penalties[1] == 0.0  # inside the tolerance
    assert penalties[2] == pytest.approx(0.2)
    assert penalties[3] == pytest.approx(0.7)


def test_terms_sum_to_the_fitness_and_are_finite() -> None:
    pos = _path(1.5, x=np.linspace(0.0, 0.7, STEPS + 1), z=0.6 * B)
    task = TaskConfig(**{**TASK.model_dump(), "drift_weight": 2.0})
    s = _score(pos, task)
    assert np.isfinite(s.fitness)
    assert s.fitness == pytest.approx(sum(s.terms.values()))


def test_reach_and_touch_use_leg_tips() -> None:
    pos = _path(0.0)
    orn = np.tile([0.0, 0.0, 0.0, 1.0], (len(pos), 1))
    reach = TaskConfig(
        kind="reach", active_legs=(0,), target=(0.2, 0.3, 0.1), frame="body", posture_weight=0.0
    )
    tips = np.zeros((len(pos), 1, 3))
    tips[:, 0] = np.linspace([0.2, 0.5, 0.0], [0.2, 0.3, 0.1 + B], len(pos))  # passes by
    s = score(reach, ROBOT, SIM, pos, orn, tips)
    assert s.fitness == pytest.approx(0.0, abs=1e-3)
    touch = TaskConfig(
        kind="touch", active_legs=(0, 1), target=(0.25, 0.0, 0.2), frame="body", posture_weight=0.0
    )
    both = np.zeros((len(pos), 2, 3))
    both[:, 0] = [0.25, 0.01, 0.2 + B]
    both[:, 1] = [0.25, -0.01, 0.2 + B]
    assert score(touch, ROBOT, SIM, pos, orn, both).fitness == pytest.approx(0.01)
    # the meeting point rides with the body: moving everything together changes nothing
    moved = pos + [1.0, 2.0, 0.0]
    assert score(touch, ROBOT, SIM, moved, orn, both + [1.0, 2.0, 0.0]).fitness == pytest.approx(
        0.01
    )


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    lateral=st.floats(0.0, 10.0),
    jump=st.floats(0.0, 4.0),
    drift=st.floats(0.0, 5.0),
)
def test_walk_fitness_is_finite_and_never_worse_than_standing(
    seed: int, lateral: float, jump: float, drift: float
) -> None:
    """Whatever the path, the modified distance at the jump time is the initial one, so the
    distance terms never exceed it; every term is finite and they sum to the fitness."""
    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.normal(0.0, 0.01, size=(STEPS + 1, 3)), axis=0)
    pos[0] = 0.0
    pos[:, 2] = rng.uniform(0.0, 2.0 * B, size=STEPS + 1)
    task = TaskConfig(
        **{**TASK.model_dump(), "lateral_weight": lateral, "jump_time": jump, "drift_weight": drift}
    )
    s = _score(pos, task)
    assert all(np.isfinite(v) for v in s.terms.values())
    assert s.fitness == pytest.approx(sum(s.terms.values()))
    assert s.terms["distance"] + s.terms["lateral"] <= 3.0 + 1e-9
    assert s.terms["posture"] >= 0.0 and s.terms["drift"] >= 0.0
