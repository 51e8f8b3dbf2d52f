"""Offscreen rendering: an MP4 with the expected frames, a GIF, non-trivial PNG plots."""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from sim.config import RobotConfig, SimConfig
from sim.recording import (
    frame_count,
    plot_episode,
    record_episode,
    render_frames,
    write_gif,
    write_video,
)
from sim.reference import reference_targets
from sim.robot import geometry, link_frames
from sim.tasks import task_by_name

SIM = SimConfig(duration=1.0)
ROBOT = RobotConfig()
TASK = task_by_name("crab-walk")


@pytest.fixture(scope="module")
def recorded():
    return record_episode(reference_targets("crab", SIM), robot=ROBOT, task=TASK, sim=SIM)


def test_recording_holds_every_block_every_step(recorded) -> None:
    rec = recorded.recording
    assert rec is not None
    assert rec.base.shape == (SIM.steps + 1, 7)
    assert rec.joints.shape == (SIM.steps + 1, 16)
    assert rec.blocks.shape == (SIM.steps + 1, 17, 7)
    # the recorded block poses are what the recorded hinge angles give
    k = SIM.steps // 2
    pos, _ = link_frames(geometry(ROBOT), rec.joints[k])
    from sim.fitness import quat_rotate

    world = rec.base[k, :3] + quat_rotate(np.broadcast_to(rec.base[k, 3:], (len(pos), 4)), pos)
    assert world == pytest.approx(rec.blocks[k, :, :3], abs=1e-3)
    # recording does not change the physics
    from sim.runner import run_episode

    plain = run_episode(reference_targets("crab", SIM), robot=ROBOT, task=TASK, sim=SIM)
    assert plain.trajectory == recorded.trajectory


def test_mp4_has_the_expected_frames_and_they_are_not_blank(recorded, tmp_path: Path) -> None:
    path = tmp_path / "walk.mp4"
    written = write_video(recorded, path, robot=ROBOT, task=TASK, fps=15, width=160, height=120)
    expected = frame_count(recorded.recording, 15)
    assert written == expected == 16  # 0 s .. 1 s at 15 fps, both ends
    with imageio.get_reader(str(path)) as reader:
        frames = [frame for frame in reader]  # list() would ask len(), which is inf
    assert len(frames) == expected
    assert frames[0].shape == (120, 160, 3)
    for frame in (frames[0], frames[-1]):
        assert frame.std() > 10  # floor, walls and creature, not one flat colour
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1  # it moved


def test_gif_frames(recorded, tmp_path: Path) -> None:
    path = tmp_path / "walk.gif"
    written = write_gif(recorded, path, robot=ROBOT, task=TASK, fps=5, width=80, height=60)
    frames = imageio.mimread(str(path))
    assert written == len(frames) == 6


def test_frames_need_a_recording() -> None:
    from sim.runner import run_episode

    plain = run_episode(reference_targets("crab", SIM), robot=ROBOT, task=TASK, sim=SIM)
    with pytest.raises(ValueError, match="record"):
        next(render_frames(plain, robot=ROBOT, task=TASK))


def test_plots_are_written(recorded, tmp_path: Path) -> None:
    path = tmp_path / "walk.png"
    plot_episode(recorded, path, task=TASK)
    image = imageio.imread(str(path))
    assert path.stat().st_size > 20_000
    assert image.shape[0] > 300 and image.shape[1] > 800
    assert image[..., :3].std() > 20
