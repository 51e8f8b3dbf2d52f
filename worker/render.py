"""RQ job: re-run a pair with recording and return its video as base64 MP4 (JSON-safe)."""

from __future__ import annotations

import base64
import tempfile
import time
from pathlib import Path
from typing import Any

from core.records import EvaluationSetup
from evolution.records import Pair
from sim.recording import record_episode, write_video
from worker.jobs import worker_id

__all__ = ["render_champion"]


def render_champion(payload: dict[str, Any]) -> dict[str, Any]:
    """`{"setup": {robot, arena, task, sim, gait}, "pair": pair payload, "video": {fps,
    width, height}}` → `{"media_type", "data" (base64), "bytes", "frames", "fitness", ...}`.

    The episode is simulated again (deterministic, so it is the evaluated one) with every
    block's pose recorded, then replayed offscreen into an H.264 MP4.
    """
    start = time.perf_counter()
    setup = EvaluationSetup.from_payload(payload["setup"])
    video = payload.get("video", {})
    robot, arena, task = setup.robot, setup.arena, setup.task
    targets = setup.targets(Pair.from_payload(payload["pair"]))
    result = record_episode(targets, robot=robot, task=task, sim=setup.sim, arena=arena)
    with tempfile.TemporaryDirectory(prefix="gaitlab-render-") as folder:
        path = Path(folder) / "champion.mp4"
        frames = write_video(
            result,
            path,
            robot=robot,
            task=task,
            arena=arena,
            fps=float(video.get("fps", 30.0)),
            width=int(video.get("width", 480)),
            height=int(video.get("height", 360)),
        )
        data = path.read_bytes()
    return {
        "media_type": "video/mp4",
        "data": base64.b64encode(data).decode("ascii"),
        "bytes": len(data),
        "frames": frames,
        "fitness": result.fitness,
        "status": result.status,
        "worker": worker_id(),
        "seconds": time.perf_counter() - start,
    }
