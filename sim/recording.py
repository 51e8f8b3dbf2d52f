"""Recorded episodes replayed offscreen (TinyRenderer) into MP4 and GIF, and plotted."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as p

from sim.arena import wall_boxes
from sim.config import ArenaConfig, RobotConfig, SimConfig, TaskConfig
from sim.fitness import world_target
from sim.result import EpisodeResult, Recording
from sim.robot import build_robot
from sim.runner import run_episode

__all__ = [
    "frame_count",
    "plot_episode",
    "record_episode",
    "render_frames",
    "write_gif",
    "write_video",
]

_TILE = 0.5  # m, floor checker squares, so motion is visible against the floor


def record_episode(
    targets: object,
    *,
    robot: RobotConfig,
    task: TaskConfig,
    sim: SimConfig,
    arena: ArenaConfig | None = None,
) -> EpisodeResult:
    """run_episode with every block's pose captured per control step (result.recording)."""
    return run_episode(targets, robot=robot, task=task, sim=sim, arena=arena, record=True)


def frame_count(recording: Recording, fps: float) -> int:
    """Frames sampled at `fps` from t = 0 to the last recorded step, both included."""
    seconds = (len(recording.base) - 1) * recording.dt
    return int(math.floor(seconds * fps + 1e-9)) + 1


def _checker_floor(client: int, arena: ArenaConfig) -> None:
    """Checker squares around the desk. Small boxes only: TinyRenderer does not clip
    triangles at the near plane, and one big floor box garbled the depth buffer."""
    count = int((arena.half_size + 2.0) / _TILE)
    colours = ((0.86, 0.86, 0.84, 1.0), (0.62, 0.64, 0.66, 1.0))
    for parity, colour in enumerate(colours):
        square = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=[_TILE / 2, _TILE / 2, 0.001],
            rgbaColor=colour,
            physicsClientId=client,
        )
        centres = [
            ((i + 0.5) * _TILE, (j + 0.5) * _TILE, -0.001)
            for i in range(-count, count)
            for j in range(-count, count)
            if (i + j) % 2 == parity
        ]
        p.createMultiBody(0.0, -1, square, batchPositions=centres, physicsClientId=client)


def _walls(client: int, arena: ArenaConfig) -> None:
    """The walls as visual shapes only. No collision bodies in the rendering client:
    TinyRenderer draws a body without visual shapes from its collision shapes, and the
    floor slab would cover the checker squares."""
    boxes = wall_boxes(arena)
    if not boxes:
        return
    look = p.createVisualShapeArray(
        [p.GEOM_BOX] * len(boxes),
        halfExtents=[half for _, half in boxes],
        visualFramePositions=[centre for centre, _ in boxes],
        physicsClientId=client,
    )
    walls = p.createMultiBody(0.0, -1, look, physicsClientId=client)
    p.changeVisualShape(walls, -1, rgbaColor=(0.55, 0.35, 0.2, 1.0), physicsClientId=client)


def render_frames(
    result: EpisodeResult,
    *,
    robot: RobotConfig,
    task: TaskConfig,
    arena: ArenaConfig | None = None,
    fps: float = 30.0,
    width: int = 480,
    height: int = 360,
) -> Iterator[np.ndarray]:
    """RGB frames [height, width, 3] uint8 of a recorded episode.

    The recorded hinge angles and centre-block poses are replayed into a fresh client with
    visual shapes (resetBasePositionAndOrientation, resetJointState): exactly what was
    simulated, with no second simulation that could drift from it. The camera follows the
    centre block.
    """
    rec = result.recording
    if rec is None:
        raise ValueError("the result has no recording: run it with record=True")
    arena = arena or ArenaConfig()
    client = p.connect(p.DIRECT)
    try:
        _checker_floor(client, arena)
        _walls(client, arena)
        if task.kind != "touch":
            target = world_target(task, rec.base[:1, :3], rec.base[:1, 3:])[0]
            if task.kind == "walk":
                target = np.array([target[0], target[1], 0.03])
            marker = p.createVisualShape(
                p.GEOM_SPHERE, radius=0.03, rgbaColor=(0.9, 0.1, 0.1, 1.0), physicsClientId=client
            )
            p.createMultiBody(0.0, -1, marker, target.tolist(), physicsClientId=client)
        body = build_robot(client, robot, visual=True).body
        joints = rec.joints.shape[1]
        projection = p.computeProjectionMatrixFOV(50.0, width / height, 0.05, 30.0)
        for frame in range(frame_count(rec, fps)):
            k = min(int(round(frame / fps / rec.dt)), len(rec.base) - 1)
            pose = rec.base[k]
            p.resetBasePositionAndOrientation(
                body, pose[:3].tolist(), pose[3:].tolist(), physicsClientId=client
            )
            for j in range(joints):
                p.resetJointState(body, j, float(rec.joints[k, j]), physicsClientId=client)
            view = p.computeViewMatrixFromYawPitchRoll(
                [float(pose[0]), float(pose[1]), 0.1], 1.8, 35.0, -30.0, 0.0, 2
            )
            _, _, rgb, _, _ = p.getCameraImage(
                width,
                height,
                view,
                projection,
                renderer=p.ER_TINY_RENDERER,
                shadow=0,
                physicsClientId=client,
            )
            yield np.reshape(np.asarray(rgb, dtype=np.uint8), (height, width, 4))[..., :3]
    finally:
        p.disconnect(client)


def write_video(
    result: EpisodeResult,
    path: str | Path,
    *,
    robot: RobotConfig,
    task: TaskConfig,
    arena: ArenaConfig | None = None,
    fps: float = 30.0,
    width: int = 480,
    height: int = 360,
) -> int:
    """Write an H.264 MP4 (imageio-ffmpeg); returns the number of frames written."""
    import imageio.v2 as imageio

    frames = render_frames(
        result, robot=robot, task=task, arena=arena, fps=fps, width=width, height=height
    )
    count = 0
    # macro_block_size=8 keeps 480x360 as it is (360 is not a multiple of 16).
    with imageio.get_writer(
        str(path),
        format="FFMPEG",
        fps=fps,
        codec="libx264",
        macro_block_size=8,
        pixelformat="yuv420p",
        quality=7,
    ) as writer:
        for frame in frames:
            writer.append_data(frame)  # type: ignore[attr-defined]
            count += 1
    return count


def write_gif(
    result: EpisodeResult,
    path: str | Path,
    *,
    robot: RobotConfig,
    task: TaskConfig,
    arena: ArenaConfig | None = None,
    fps: float = 10.0,
    width: int = 320,
    height: int = 240,
) -> int:
    """Write an animated GIF (smaller and slower-sampled than the video by default)."""
    import imageio.v2 as imageio

    frames = list(
        render_frames(
            result, robot=robot, task=task, arena=arena, fps=fps, width=width, height=height
        )
    )
    imageio.mimsave(str(path), frames, format="GIF", duration=1.0 / fps, loop=0)  # type: ignore[arg-type]
    return len(frames)


def plot_episode(
    result: EpisodeResult,
    path: str | Path,
    *,
    task: TaskConfig,
    arena: ArenaConfig | None = None,
    title: str | None = None,
) -> None:
    """Top-view trajectory (thesis Fig 7.7) beside distance over time (Fig 7.8), as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    arena = arena or ArenaConfig()
    traj = np.asarray(result.trajectory, dtype=float)
    t, xy = traj[:, 0], traj[:, 1:3]
    start = xy[0]
    fig, (top, dist) = plt.subplots(1, 2, figsize=(11, 4.6))
    s = arena.half_size
    top.add_patch(Rectangle((-s, -s), 2 * s, 2 * s, fill=False, ec="saddlebrown", lw=2))
    top.plot(xy[:, 0], xy[:, 1], color="magenta", lw=1.8, label="centre block")
    top.plot(*start, "o", color="black", label="start")
    top.plot(*xy[-1], "s", color="magenta", label="end")
    if task.kind == "walk":
        zero = np.zeros((1, 3))
        orn = np.array([[0.0, 0.0, 0.0, 1.0]])
        zero[0, :2] = start
        goal = world_target(task, zero, orn)[0, :2]
        top.plot(*goal, "*", color="red", ms=14, label="target")
        direction = goal - start
        norm = float(np.linalg.norm(direction)) or 1.0
        u = direction / norm
        remaining = np.linalg.norm(goal[None, :] - xy, axis=1)
        covered = (xy - start) @ u
        dist.plot(t, covered, color="magenta", label="covered along the course")
        dist.plot(t, remaining, color="gray", ls="--", label="distance to target")
    else:
        dist.plot(t, np.linalg.norm(xy - start, axis=1), color="magenta", label="body shift")
    top.set_aspect("equal")
    top.set_xlabel("x (m, forward)")
    top.set_ylabel("y (m, left)")
    top.set_title("trajectory, top view")
    top.legend(loc="best", fontsize=8)
    top.grid(alpha=0.3)
    dist.set_xlabel("time (s)")
    dist.set_ylabel("m")
    dist.set_title("distance over time")
    dist.legend(loc="best", fontsize=8)
    dist.grid(alpha=0.3)
    fig.suptitle(title or f"{result.robot} {result.task}: fitness {result.fitness:.3f}")
    fig.tight_layout()
    fig.savefig(str(path), dpi=100)
    plt.close(fig)
