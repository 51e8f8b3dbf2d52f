"""Routes of runs: submit, list and search, show, label, pause/resume/cancel, delete (one or
many), generations, evaluations."""

from __future__ import annotations

import hashlib
import json
import re
from datetime import UTC, datetime
from typing import Annotated, Any

from fastapi import APIRouter, Header, Query, Response
from pydantic import BeforeValidator
from pydantic_core import PydanticCustomError

from api.deps import RunId, SessionDep, SessionsDep, TokenDep
from api.exceptions import Conflict, Invalid, NotFound
from api.generations import generations_out
from api.queries import count_evaluations_in, driving_seconds
from api.reads import read_run, run_detail_of
from api.schemas import (
    RunCreate,
    RunDetail,
    RunFromConfig,
    RunList,
    RunsDelete,
    RunsDeleted,
    RunUpdate,
    StatusChange,
    errors,
)
from api.schemas_pairs import EvaluationPage, GenerationSeries
from api.views import evaluation_out, run_detail, run_summary
from core.config import ConfigError, ExperimentConfig, OverrideError, apply_overrides
from db import queries
from db.engine import write_session
from db.exceptions import IllegalTransition
from db.models import RunStatus

__all__ = ["router"]

router = APIRouter(prefix="/runs", tags=["runs"])

Offset = Annotated[int, Query(ge=0, le=10**9, description="rows to skip")]
IdempotencyKey = Annotated[
    str | None,
    Header(
        alias="Idempotency-Key",
        min_length=1,
        max_length=200,
        pattern=r"^[\x21-\x7e]+$",
        description="a key the client chose for this submission (a UUID is a good one), "
        "after the IETF httpapi draft: 1 to 200 visible ASCII characters, optionally as a "
        'quoted string ("..."). Sent again with the same body, the answer is the run the '
        "first request created (200), not a new one; with another body, a 422. Keys are "
        "kept as long as their run is.",
        examples=["8e03978e-40d5-43e8-bc93-6894a57f9324"],
    ),
]


def _override_error(error: ConfigError, given: dict[str, Any]) -> Invalid:
    """The 422 of refused overrides: each problem at the override that causes it."""
    problems = error.problems if isinstance(error, OverrideError) else ()
    if not problems:
        return Invalid([{"loc": ["body", "overrides"], "msg": str(error), "type": "config_error"}])
    items = []
    for problem in problems:
        key = problem.override if problem.override in given else None
        where = ["body", "overrides", key] if key else ["body", "overrides"]
        items.append({"loc": where, "msg": problem.message, "type": problem.kind})
    return Invalid(items)


def _config(body: RunCreate) -> ExperimentConfig:
    """The run's config, validated once: the base (a preset, or the whole config given)
    with the overrides, the seed and the name applied."""
    from core.presets import build_preset

    overrides: dict[str, Any] = dict(body.overrides)
    if body.seed is not None:
        overrides["seed"] = body.seed
    if body.name is not None:
        overrides["name"] = body.name
    try:
        if isinstance(body, RunFromConfig):
            if not overrides:
                return body.config  # validated by the request schema already
            return apply_overrides(body.config.model_dump(mode="json"), overrides)
        return build_preset(body.preset, overrides)
    except ConfigError as error:
        raise _override_error(error, overrides) from None


# OpenAPI links from a created run to what can be done with it (a champion comes later).
_RUN_LINKS = {
    name: {"operationId": operation, "parameters": {"run_id": "$response.body#/id"}}
    for name, operation in (
        ("GetRun", "get_run"),
        ("PauseRun", "pause_run"),
        ("CancelRun", "cancel_run"),
        ("DeleteRun", "delete_run"),
        ("ListGenerations", "list_generations"),
        ("ListEvaluations", "list_evaluations"),
    )
}


def request_digest(body: RunCreate) -> str:
    """sha256 of the request's canonical form: the validated body, keys sorted, defaults
    filled in (so `{"preset": "demo"}` and `{"preset": "demo", "overrides": {}}` agree)."""
    canonical = json.dumps(
        body.model_dump(mode="json"), sort_keys=True, separators=(",", ":"), ensure_ascii=False
    )
    return hashlib.sha256(canonical.encode("utf-8", "surrogatepass")).hexdigest()


def _key(value: str) -> str:
    # The draft sends the key as a structured-field string: "..." (quotes not part of it).
    return value[1:-1] if len(value) > 2 and value[0] == value[-1] == '"' else value


def _reused(key: str, run_id: int) -> Invalid:
    return Invalid(
        [
            {
                "loc": ["header", "Idempotency-Key"],
                "msg": f"the key {key!r} was used for run {run_id} with another request "
                "body; send a new key for a new run",
                "type": "idempotency_key_reused",
            }
        ]
    )


@router.post(
    "",
    status_code=201,
    response_model=RunDetail,
    responses={
        201: {"description": "The run, queued", "links": _RUN_LINKS},
        200: {
            "model": RunDetail,
            "description": "The run an earlier request with this Idempotency-Key and the "
            "same body created (header Idempotent-Replayed: true)",
        },
        **errors(401, 413),
    },
    dependencies=[TokenDep],
    summary="Submit a run",
)
def create_run(
    body: RunCreate,
    sessions: SessionsDep,
    response: Response,
    idempotency_key: IdempotencyKey = None,
) -> RunDetail:
    """Queue a new run from a full config or from a preset with overrides (201).

    A coordinator claims it in the order of submission. Overrides use dotted paths, as
    `gaitlab run --set`; one that names no field, or a value out of bounds, is a 422 that
    names the override. With an `Idempotency-Key`, a retry of the same submission returns
    the run it created (200) instead of making a second one.
    """
    config = _config(body)
    fields = config.run_fields(None if isinstance(body, RunFromConfig) else body.preset)
    with write_session(sessions) as session:
        if idempotency_key is None:
            run, created = queries.create_run(session=session, **fields), True
        else:
            key, digest = _key(idempotency_key), request_digest(body)
            run, created = queries.create_run_once(
                session=session, idempotency_key=key, idempotency_digest=digest, **fields
            )
            if not created and run.idempotency_digest != digest:
                raise _reused(key, run.id)
        detail = run_detail(run) if created else run_detail_of(session=session, run=run)
    response.headers["Location"] = f"/runs/{detail.id}"
    if not created:
        response.status_code = 200
        response.headers["Idempotent-Replayed"] = "true"
    return detail


Word = Annotated[str | None, Query(min_length=1, max_length=200, pattern=r"^[^\x00]*$")]


def _iso(value: Any) -> Any:
    # A query value is text; pydantic would also read "0.5" as a Unix time. ISO 8601 only.
    if isinstance(value, str) and not re.match(r"^[0-9]{4}-[0-9]{2}-[0-9]{2}", value):
        raise PydanticCustomError("datetime_from_date_parsing", "Input should be an ISO 8601 date")
    return value


When = Annotated[datetime | None, BeforeValidator(_iso)]


def _utc(value: datetime | None) -> datetime | None:
    # A time without an offset is read as UTC, the zone every stored time is in.
    if value is None:
        return None
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value


@router.get("", response_model=RunList, responses=errors(), summary="List runs")
def list_runs(
    session: SessionDep,
    status: Annotated[RunStatus | None, Query(description="only runs in this status")] = None,
    name: Annotated[Word, Query(description="a part of the name (any case)")] = None,
    preset: Annotated[Word, Query(description="the preset it was made from")] = None,
    task: Annotated[Word, Query(description="the config's task_name, e.g. crab-walk")] = None,
    robot: Annotated[Word, Query(description="the config's robot.kind, e.g. crab")] = None,
    tag: Annotated[Word, Query(description="runs carrying this tag")] = None,
    created_after: Annotated[
        When, Query(description="created at or after (ISO 8601; UTC if no offset)")
    ] = None,
    created_before: Annotated[
        When, Query(description="created before (ISO 8601; UTC if no offset)")
    ] = None,
    offset: Offset = 0,
    limit: Annotated[int, Query(ge=1, le=200, description="rows per page")] = 50,
) -> RunList:
    """Runs, newest first, `limit` at a time, narrowed by every criterion given; `total`
    counts every run matching them."""
    where = queries.RunFilter(
        status=status,
        name=name,
        preset=preset,
        task=task,
        robot=robot,
        tag=tag,
        created_after=_utc(created_after),
        created_before=_utc(created_before),
    )
    rows = queries.list_runs(session=session, where=where, offset=offset, limit=limit)
    total = queries.count_runs(session=session, where=where)
    driving = driving_seconds(session=session, run_ids=[r.id for r in rows])
    items = [run_summary(r, driving.get(r.id, 0.0)) for r in rows]
    return RunList(items=items, total=total, offset=offset, limit=limit)


def _run_or_404(session: Any, run_id: int) -> Any:
    run = queries.get_run(session=session, run_id=run_id)
    if run is None:
        raise NotFound(f"no run {run_id}")
    return run


@router.get("/{run_id}", response_model=RunDetail, responses=errors(404), summary="Show a run")
def get_run(run_id: RunId, session: SessionDep) -> RunDetail:
    """Status and reason, progress (generation of total), best fitness, evaluations, cache
    hits, evaluations per second of driving time, timings, and the config."""
    detail = read_run(session=session, run_id=run_id)
    if detail is None:
        raise NotFound(f"no run {run_id}")
    return detail


@router.patch(
    "/{run_id}",
    response_model=RunDetail,
    responses=errors(401, 404),
    dependencies=[TokenDep],
    summary="Label a run",
)
def update_run(run_id: RunId, body: RunUpdate, sessions: SessionsDep) -> RunDetail:
    """Replace the run's tags and/or its note (`"note": null` removes it); fields left
    out stay as they are. Any status."""
    with write_session(sessions) as session:
        run = queries.set_run_labels(
            session=session,
            run_id=run_id,
            tags=body.tags,
            note=body.note,
            clear_note="note" in body.model_fields_set and body.note is None,
        )
        if run is None:
            raise NotFound(f"no run {run_id}")
        return run_detail_of(session=session, run=run)


@router.delete(
    "",
    response_model=RunsDeleted,
    responses=errors(401),
    dependencies=[TokenDep],
    summary="Delete runs",
)
def delete_runs(body: RunsDelete, sessions: SessionsDep) -> RunsDeleted:
    """Delete several runs in one transaction, each with everything it owns. Running runs
    are left alone and listed under `running`; ids of no run under `missing`. A deleted
    run's id is never given to another run."""
    with write_session(sessions) as session:
        deleted, running = queries.delete_runs(session=session, run_ids=body.ids)
    missing = sorted(set(body.ids) - set(deleted) - set(running))
    return RunsDeleted(deleted=deleted, running=running, missing=missing)


def _change(sessions: Any, run_id: int, action: str, body: StatusChange | None) -> RunDetail:
    reason = body.reason if body is not None else None
    with write_session(sessions) as session:
        try:
            run = queries.request_status_change(
                session=session,
                run_id=run_id,
                action=action,  # type: ignore[arg-type]
                reason=reason,
            )
        except IllegalTransition as error:
            raise Conflict(str(error), run_status=str(error.status)) from None
        if run is None:
            raise NotFound(f"no run {run_id}")
        return run_detail_of(session=session, run=run)


_CHANGE = {"response_model": RunDetail, "responses": errors(401, 404, 409)}


@router.post("/{run_id}/pause", **_CHANGE, dependencies=[TokenDep], summary="Pause a run")
def pause_run(run_id: RunId, sessions: SessionsDep, body: StatusChange | None = None) -> RunDetail:
    """Queued or running → paused. A coordinator driving it stops at its next lease renewal
    (within GAITLAB_HEARTBEAT_SECONDS), dropping the unfinished generation."""
    return _change(sessions, run_id, "pause", body)


@router.post("/{run_id}/resume", **_CHANGE, dependencies=[TokenDep], summary="Resume a run")
def resume_run(run_id: RunId, sessions: SessionsDep, body: StatusChange | None = None) -> RunDetail:
    """Paused → queued: a coordinator claims it and continues after its last generation."""
    return _change(sessions, run_id, "resume", body)


@router.post("/{run_id}/cancel", **_CHANGE, dependencies=[TokenDep], summary="Cancel a run")
def cancel_run(run_id: RunId, sessions: SessionsDep, body: StatusChange | None = None) -> RunDetail:
    """Queued, running or paused → cancelled, for good; its results so far stay readable."""
    return _change(sessions, run_id, "cancel", body)


@router.delete(
    "/{run_id}",
    status_code=204,
    response_class=Response,
    responses=errors(401, 404, 409),
    dependencies=[TokenDep],
    summary="Delete a run",
)
def delete_run(run_id: RunId, sessions: SessionsDep) -> Response:
    """Remove the run and everything it owns. A running run is refused (409): pause or
    cancel it first."""
    with write_session(sessions) as session:
        try:
            found = queries.delete_run(session=session, run_id=run_id)
        except IllegalTransition as error:
            raise Conflict(
                f"run {run_id} is running; pause or cancel it before deleting it",
                run_status=str(error.status),
            ) from None
    if not found:
        raise NotFound(f"no run {run_id}")
    return Response(status_code=204)


@router.get(
    "/{run_id}/generations",
    response_model=GenerationSeries,
    responses=errors(404),
    summary="Statistics per generation",
)
def list_generations(
    run_id: RunId,
    session: SessionDep,
    since: Annotated[
        int | None,
        Query(ge=-1, le=10**6, description="only generations numbered above this (polling)"),
    ] = None,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 1000,
) -> GenerationSeries:
    """The statistics series; poll with `since` = the last `last_generation` you got."""
    _run_or_404(session, run_id)
    items = generations_out(session=session, run_id=run_id, since=since, limit=limit)
    last = items[-1].generation if items else since
    return GenerationSeries(run_id=run_id, since=since, items=items, last_generation=last)


@router.get(
    "/{run_id}/evaluations",
    response_model=EvaluationPage,
    responses=errors(404),
    summary="Pair evaluations",
)
def list_evaluations(
    run_id: RunId,
    session: SessionDep,
    generation: Annotated[int | None, Query(ge=0, le=10**6)] = None,
    offset: Offset = 0,
    limit: Annotated[int, Query(ge=1, le=500)] = 100,
) -> EvaluationPage:
    """The run's pair evaluations in id order (by generation, then request), a page at a
    time; measurements without the trajectory."""
    _run_or_404(session, run_id)
    rows = queries.evaluations_of_run(
        session=session, run_id=run_id, generation=generation, offset=offset, limit=limit
    )
    total = count_evaluations_in(session=session, run_id=run_id, generation=generation)
    return EvaluationPage(
        items=[evaluation_out(r) for r in rows], total=total, offset=offset, limit=limit
    )
