"""The champion's video: rendered by a worker job when POSTed for, kept as an artifact.

GET only reads: the stored MP4 (200), "rendering" (202) or nothing started (404). It
also records what a finished render produced, as the job's outcome, but never starts one:
that is POST's, which needs the token when the server sets one.
"""

from __future__ import annotations

import base64
import hashlib
import json
from datetime import datetime
from typing import Any

from fastapi.responses import JSONResponse, Response

from api.exceptions import BadGateway, NotFound
from api.schemas_pairs import RenderPending
from db import queries
from db.engine import read_session, write_session
from db.models import Artifact, ArtifactStatus, Champion, Run
from dispatch.functions import RENDER_CHAMPION
from dispatch.interfaces import Jobs, JobState, last_line
from evolution.records import Pair

__all__ = [
    "KIND",
    "RENDER_FUNCTION",
    "RETRY_AFTER",
    "champion_key",
    "start_video",
    "video_response",
]

KIND = "video"
RENDER_FUNCTION = RENDER_CHAMPION
RETRY_AFTER = 2  # s, the Retry-After of a 202
RENDER_TIMEOUT = 900.0  # s, a 10 s episode at 30 fps renders in well under a minute
VIDEO = {"fps": 30.0, "width": 480, "height": 360}


def champion_key(champion: Champion) -> str:
    """What identifies the pair being shown: a new champion means a new video."""
    body = {**Pair.from_champion(champion).to_payload(), "video": VIDEO}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


def _job_id(run_id: int, key: str) -> str:
    return f"gaitlab-render-r{run_id}-{key}"


def _path(run_id: int) -> str:
    return f"/runs/{run_id}/champion/video"


def _payload(run: Run, champion: Champion) -> dict[str, Any]:
    from core.config import ExperimentConfig
    from core.records import EvaluationSetup

    setup = EvaluationSetup.from_config(ExperimentConfig.model_validate(run.config))
    return {
        "setup": setup.to_payload(),
        "pair": {"id": f"champion-{run.id}", **Pair.from_champion(champion).to_payload()},
        "video": VIDEO,
    }


def _state(status: str, message: str, code: int, run_id: int) -> JSONResponse:
    retry = RETRY_AFTER if status == "rendering" else None
    body = RenderPending(status=status, detail=message, retry_after=retry)  # type: ignore[arg-type]
    headers = {"Location": _path(run_id)}
    if retry is not None:
        headers["Retry-After"] = str(retry)
    return JSONResponse(body.model_dump(), status_code=code, headers=headers)


def _pending(run_id: int, message: str) -> JSONResponse:
    return _state(
        "rendering", f"{message}; GET {_path(run_id)} again in {RETRY_AFTER} s", 202, run_id
    )


def _failed(run_id: int, error: str) -> BadGateway:
    return BadGateway(
        f"rendering the champion's video failed; POST {_path(run_id)} to render it again",
        error=last_line(error),
    )


def _not_started(run_id: int, why: str) -> NotFound:
    return NotFound(
        f"{why}: POST {_path(run_id)} to render it (with the API token when the server "
        "sets one), then GET it"
    )


def _champion_of(session: Any, run_id: int) -> Champion:
    if queries.get_run(session=session, run_id=run_id) is None:
        raise NotFound(f"no run {run_id}")
    champion = queries.get_champion(session=session, run_id=run_id)
    if champion is None:
        raise NotFound(f"run {run_id} has no champion yet")
    return champion


def _fresh(artifact: Artifact | None, champion_time: datetime) -> bool:
    return artifact is not None and artifact.updated_at >= champion_time


def _settle(
    sessions: Any, run_id: int, key: str, started: datetime, state: JobState
) -> Artifact | None:
    """Store what a finished or failed render produced. A render of an older champion is
    kept with the time it started, so it reads as stale next to the newer champion."""
    with write_session(sessions) as session:
        champion = queries.get_champion(session=session, run_id=run_id)
        current = champion is not None and champion_key(champion) == key
        when = None if current else started
        if state.kind == "finished":
            assert state.result is not None
            return queries.put_artifact(
                session=session,
                run_id=run_id,
                kind=KIND,
                status=ArtifactStatus.READY,
                data=base64.b64decode(state.result["data"]),
                media_type=str(state.result.get("media_type", "video/mp4")),
                now=when,
            )
        error = state.error or "render failed"
        if state.kind == "missing":
            error = "the render job was lost (the API or the queue restarted before it ended)"
        return queries.put_artifact(
            session=session,
            run_id=run_id,
            kind=KIND,
            status=ArtifactStatus.FAILED,
            error=error[-4000:],
            now=when,
        )


def _current(sessions: Any, jobs: Jobs, run_id: int) -> tuple[Champion, Artifact | None]:
    """The champion and its video's artifact, brought up to date with its render job."""
    with read_session(sessions) as session:
        champion = _champion_of(session, run_id)
        artifact = queries.get_artifact(session=session, run_id=run_id, kind=KIND)
    if artifact is not None and artifact.status == ArtifactStatus.RENDERING:
        key = champion_key(champion)
        state = jobs.poll(_job_id(run_id, key))
        if state.kind != "running":
            artifact = _settle(sessions, run_id, key, artifact.updated_at, state)
    return champion, artifact


def video_response(sessions: Any, jobs: Jobs, run_id: int) -> Response:
    """GET: 200 with the MP4, 202 while it renders, 502 if rendering failed, 404 if no
    render of the current champion was started."""
    champion, artifact = _current(sessions, jobs, run_id)
    if artifact is None:
        raise _not_started(run_id, f"no video of run {run_id}'s champion was rendered yet")
    if artifact.status == ArtifactStatus.RENDERING:
        return _pending(run_id, f"still rendering the champion of run {run_id}")
    if not _fresh(artifact, champion.updated_at):
        raise _not_started(
            run_id, f"the stored video shows an older champion of run {run_id} than the current"
        )
    if artifact.status == ArtifactStatus.READY:
        return Response(artifact.data or b"", media_type=artifact.media_type or "video/mp4")
    raise _failed(run_id, artifact.error or "render failed")


def start_video(sessions: Any, jobs: Jobs, run_id: int) -> Response:
    """POST: start rendering the current champion (202), unless its video is rendering
    already (202) or ready (200). A failed or lost render is started again."""
    champion, artifact = _current(sessions, jobs, run_id)
    if artifact is not None and artifact.status == ArtifactStatus.RENDERING:
        return _pending(run_id, f"already rendering the champion of run {run_id}")
    fresh = artifact is not None and _fresh(artifact, champion.updated_at)
    if fresh and artifact is not None and artifact.status == ArtifactStatus.READY:
        return _state(
            "ready", f"the video of run {run_id}'s champion is ready: GET it", 200, run_id
        )
    with write_session(sessions) as session:
        run = queries.get_run(session=session, run_id=run_id)
        champion = _champion_of(session, run_id)
        key = champion_key(champion)
        assert run is not None
        queries.put_artifact(
            session=session, run_id=run_id, kind=KIND, status=ArtifactStatus.RENDERING
        )
        # Inside the transaction: if the queue refuses the job, no "rendering" row stays.
        jobs.start(_job_id(run_id, key), RENDER_FUNCTION, _payload(run, champion), RENDER_TIMEOUT)
    return _pending(run_id, f"rendering the champion of run {run_id}")
