"""The champion's video: rendered by a worker job on first request, cached as an artifact."""

from __future__ import annotations

import base64
import hashlib
import json
from typing import Any

from fastapi.responses import JSONResponse, Response

from api.exceptions import JobFailed, NotFound
from api.schemas_pairs import RenderPending
from db import queries
from db.engine import read_session, write_session
from db.models import ArtifactStatus, Champion, Run
from dispatch.functions import RENDER_CHAMPION
from dispatch.interfaces import Jobs, JobState, last_line
from evolution.records import Pair

__all__ = ["KIND", "RENDER_FUNCTION", "RETRY_AFTER", "champion_key", "video_response"]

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


def _payload(run: Run, champion: Champion) -> dict[str, Any]:
    from core.config import ExperimentConfig
    from core.records import EvaluationSetup

    setup = EvaluationSetup.from_config(ExperimentConfig.model_validate(run.config))
    return {
        "setup": setup.to_payload(),
        "pair": {"id": f"champion-{run.id}", **Pair.from_champion(champion).to_payload()},
        "video": VIDEO,
    }


def _pending(message: str) -> JSONResponse:
    body = RenderPending(detail=message, retry_after=RETRY_AFTER).model_dump()
    return JSONResponse(body, status_code=202, headers={"Retry-After": str(RETRY_AFTER)})


def _failed(error: str) -> JobFailed:
    return JobFailed(
        "rendering the champion's video failed; GET it with ?retry=true to try again",
        error=last_line(error),
    )


def _start(sessions: Any, jobs: Jobs, run_id: int) -> JSONResponse:
    with write_session(sessions) as session:
        run = queries.get_run(session=session, run_id=run_id)
        champion = queries.get_champion(session=session, run_id=run_id)
        if run is None or champion is None:
            raise NotFound(f"run {run_id} has no champion yet")
        payload = _payload(run, champion)
        key = champion_key(champion)
        queries.put_artifact(
            session=session, run_id=run_id, kind=KIND, status=ArtifactStatus.RENDERING
        )
    jobs.start(_job_id(run_id, key), RENDER_FUNCTION, payload, RENDER_TIMEOUT)
    return _pending(f"rendering the champion of run {run_id}; ask again in {RETRY_AFTER} s")


def _settle(sessions: Any, jobs: Jobs, run_id: int, key: str, state: JobState) -> Response:
    """Store what a finished or failed render produced, if it still shows the champion."""
    with write_session(sessions) as session:
        champion = queries.get_champion(session=session, run_id=run_id)
        if champion is None or champion_key(champion) != key:
            current = False
        else:
            current = True
            if state.kind == "finished":
                assert state.result is not None
                data = base64.b64decode(state.result["data"])
                media_type = str(state.result.get("media_type", "video/mp4"))
                queries.put_artifact(
                    session=session,
                    run_id=run_id,
                    kind=KIND,
                    status=ArtifactStatus.READY,
                    data=data,
                    media_type=media_type,
                )
            else:
                queries.put_artifact(
                    session=session,
                    run_id=run_id,
                    kind=KIND,
                    status=ArtifactStatus.FAILED,
                    error=(state.error or "render failed")[-4000:],
                )
    if not current:  # a better champion arrived meanwhile: render that one
        return _start(sessions, jobs, run_id)
    if state.kind == "finished":
        return Response(data, media_type=media_type)
    raise _failed(state.error or "render failed")


def video_response(sessions: Any, jobs: Jobs, run_id: int, *, retry: bool) -> Response:
    """200 with the MP4, 202 while it renders, 502 when rendering failed (see README)."""
    with read_session(sessions) as session:
        run = queries.get_run(session=session, run_id=run_id)
        if run is None:
            raise NotFound(f"no run {run_id}")
        champion = queries.get_champion(session=session, run_id=run_id)
        if champion is None:
            raise NotFound(f"run {run_id} has no champion yet")
        artifact = queries.get_artifact(session=session, run_id=run_id, kind=KIND)
        key = champion_key(champion)
        champion_time = champion.updated_at
    if artifact is not None and artifact.status == ArtifactStatus.RENDERING:
        state = jobs.poll(_job_id(run_id, key))
        if state.kind == "running":
            return _pending(f"still rendering the champion of run {run_id}")
        if state.kind == "missing":  # the API restarted, or a newer champion: start it
            return _start(sessions, jobs, run_id)
        return _settle(sessions, jobs, run_id, key, state)
    fresh = artifact is not None and artifact.updated_at >= champion_time
    if artifact is not None and fresh and artifact.status == ArtifactStatus.READY:
        return Response(artifact.data or b"", media_type=artifact.media_type or "video/mp4")
    if artifact is not None and fresh and artifact.status == ArtifactStatus.FAILED and not retry:
        raise _failed(artifact.error or "render failed")
    return _start(sessions, jobs, run_id)
