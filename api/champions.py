"""Routes of a run's champion: the pair, its exports (one by one or as a zip), its
trajectory and its video."""

from __future__ import annotations

import io
import json
import zipfile
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, Request, Response

from api.binary import binary_content, negotiated
from api.deps import JobsDep, RunId, SessionDep, SessionsDep, TokenDep
from api.exceptions import NotFound
from api.reads import trajectory_of
from api.schemas import errors
from api.schemas_pairs import ChampionOut, RenderPending, Trajectory
from api.videos import start_video, video_response
from api.views import champion_out
from db import queries

__all__ = ["router"]

router = APIRouter(prefix="/runs/{run_id}/champion", tags=["champions"])

ExportFormat = Literal["lisp", "python", "c", "json"]
_SUFFIX = {"lisp": "lisp", "python": "py", "c": "c", "json": "json"}
_MEDIA = {
    "lisp": "text/x-lisp",
    "python": "text/x-python",
    "c": "text/x-c",
    "json": "application/json",
}


def _champion(session: Any, run_id: int) -> tuple[Any, Any]:
    run = queries.get_run(session=session, run_id=run_id)
    if run is None:
        raise NotFound(f"no run {run_id}")
    champion = queries.get_champion(session=session, run_id=run_id)
    if champion is None:
        raise NotFound(f"run {run_id} has no champion yet (no generation completed)")
    return run, champion


@router.get("", response_model=ChampionOut, responses=errors(404), summary="The champion")
def get_champion(run_id: RunId, session: SessionDep) -> ChampionOut:
    """The best pair so far: programs as LISP, function set, per-leg sync, fitness and its
    terms, distance covered, the generation it was found in."""
    return champion_out(_champion(session, run_id)[1])


def export_text(run: Any, champion: Any, fmt: str, *, main: bool = False) -> str:
    """The champion as a self-contained LISP file, Python module, C file or JSON document."""
    from evolution.export import export_pair
    from evolution.lisp import parse_tree
    from evolution.records import Pair

    pair = Pair.from_champion(champion)
    reversed_, phases = list(pair.reversed), list(pair.phases)
    if fmt == "json":
        from core.config import ExperimentConfig
        from core.records import EvaluationSetup

        setup = EvaluationSetup.from_config(ExperimentConfig.model_validate(run.config))
        document = {
            "run": run.id,
            "champion": champion_out(champion).model_dump(mode="json"),
            "setup": setup.to_payload(),
            "result": champion.result,
        }
        return json.dumps(document, indent=2) + "\n"
    trees = [parse_tree(text, champion.function_set) for text in champion.programs]
    period = float(run.config.get("evolution", {}).get("gait", {}).get("period", 1.0))
    if fmt == "lisp":
        from evolution.export import export_lisp

        note = f"run {run.id} champion, generation {champion.generation}, "
        note += f"fitness {champion.fitness:.6g}"
        return export_lisp(trees, reversed_, phases, comments=[note])
    return export_pair(fmt, trees, reversed_, phases, period=period, main=main)  # type: ignore[arg-type]


@router.get(
    "/export",
    response_class=Response,
    responses={
        200: {
            "description": "The file, as a download (Content-Disposition names it)",
            "content": {
                media: {"schema": {"type": "object" if fmt == "json" else "string"}}
                for fmt, media in _MEDIA.items()
            },
        },
        **errors(404),
    },
    summary="Download the champion",
)
def export_champion(
    run_id: RunId,
    session: SessionDep,
    fmt: Annotated[ExportFormat, Query(alias="format", description="file format")] = "lisp",
    main: Annotated[bool, Query(description="C only: add a main() printing the targets")] = False,
) -> Response:
    """The champion as LISP (reads back with the strict parser), a numpy-only Python
    module, a C99 file (`gcc -c -ffp-contract=off`), or JSON with its measurements."""
    run, best = _champion(session, run_id)
    text = export_text(run, best, fmt, main=main)
    name = f"run-{run_id}-champion.{_SUFFIX[fmt]}"
    return Response(
        text,
        media_type=_MEDIA[fmt],
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )


_ZIP = binary_content("application/zip")


def bundle_bytes(session: Any, run: Any, champion: Any) -> bytes:
    """A zip of the champion as LISP, Python, C (with main()) and JSON, and its MP4 when a
    render of this champion is stored."""
    from api.videos import KIND
    from db.models import ArtifactStatus

    stem = f"run-{run.id}-champion"
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for fmt, suffix in _SUFFIX.items():
            text = export_text(run, champion, fmt, main=fmt == "c")
            archive.writestr(f"{stem}/{stem}.{suffix}", text)
        video = queries.get_artifact(session=session, run_id=run.id, kind=KIND)
        if (
            video is not None
            and video.status == ArtifactStatus.READY
            and video.data
            and video.updated_at >= champion.updated_at
        ):
            archive.writestr(f"{stem}/{stem}.mp4", video.data, compress_type=zipfile.ZIP_STORED)
    return buffer.getvalue()


@router.get(
    "/bundle",
    response_class=Response,
    responses={
        200: {"description": "The zip (Content-Disposition names it)", "content": _ZIP},
        **errors(404),
    },
    summary="Download the champion bundle",
)
def get_champion_bundle(run_id: RunId, session: SessionDep, request: Request) -> Response:
    """One zip: the champion as LISP, Python and C (with a main() printing the targets),
    JSON with its measurements, and the MP4 when its video has been rendered."""
    run, best = _champion(session, run_id)
    name = f"run-{run_id}-champion.zip"
    response = Response(
        bundle_bytes(session, run, best),
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )
    return negotiated(request, response, "application/zip")


@router.get(
    "/trajectory",
    response_model=Trajectory,
    responses=errors(404),
    summary="The champion's trajectory",
)
def get_champion_trajectory(run_id: RunId, session: SessionDep) -> Trajectory:
    """The centre block's sampled [t, x, y, z] from the champion's stored result, its
    distance from the start on the floor over time, and what a top view draws around it:
    the run's episode length, arena and walk target."""
    run, best = _champion(session, run_id)
    trajectory = trajectory_of(run, best)
    if trajectory is None:
        raise NotFound(f"the champion of run {run_id} has no stored trajectory")
    return trajectory


_MP4 = binary_content("video/mp4")


@router.get(
    "/video",
    response_class=Response,
    responses={
        200: {"description": "The MP4", "content": _MP4},
        202: {"model": RenderPending, "description": "Rendering; GET again after Retry-After"},
        **errors(404, 502, 503),
    },
    summary="The champion's video",
)
def get_champion_video(
    run_id: RunId, sessions: SessionsDep, jobs: JobsDep, request: Request
) -> Response:
    """The MP4 of the champion walking, once rendered (200); 202 with Retry-After while a
    worker renders it; 502 with the renderer's error when rendering failed; 404 when no
    render of the current champion was started: POST to this path starts one. A GET
    never starts work."""
    return negotiated(request, video_response(sessions, jobs, run_id), "video/mp4")


@router.post(
    "/video",
    response_class=Response,
    status_code=202,
    responses={
        200: {"model": RenderPending, "description": "The video is ready: GET it"},
        202: {"model": RenderPending, "description": "Rendering; GET it after Retry-After"},
        **errors(401, 404, 503),
    },
    dependencies=[TokenDep],
    summary="Render the champion's video",
)
def render_champion_video(run_id: RunId, sessions: SessionsDep, jobs: JobsDep) -> Response:
    """Start rendering the current champion's MP4 in a worker job, kept in the database
    (202, Location: the GET path); 200 if it is ready already. Again after a failed
    render, it renders again. Poll with GET."""
    return start_video(sessions, jobs, run_id)
