"""Presets, health and Prometheus metrics."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path
from fastapi.responses import JSONResponse, PlainTextResponse

from api.deps import SessionsDep, SettingsDep
from api.exceptions import NotFound
from api.schemas import CheckOut, HealthOut, PresetDetail, PresetSummary, errors
from core.presets import PRESETS
from db import queries
from db.engine import read_session
from db.health import check_database
from dispatch.health import check_redis

__all__ = ["router"]

router = APIRouter(tags=["meta"])


def _preset(name: str) -> dict[str, Any]:
    from core.presets import preset_config

    preset = PRESETS[name]
    config = preset_config(name)
    evolution = config["evolution"]
    return {
        "name": preset.name,
        "summary": preset.summary,
        "task_name": preset.task_name,
        "robot": preset.robot,
        "generations": evolution["generations"],
        "programs_population": evolution["programs"]["population"],
        "sync_population": evolution["sync"]["population"],
        "sync_enabled": evolution["sync"]["enabled"],
        "settings": dict(preset.settings),
        "config": config,
    }


@router.get("/presets", response_model=list[PresetSummary], summary="Experiment presets")
def list_presets() -> list[PresetSummary]:
    """The thesis experiments (thesis 7.1) by name, with what each one sets."""
    return [PresetSummary(**_preset(name)) for name in PRESETS]


@router.get(
    "/presets/{name}", response_model=PresetDetail, responses=errors(404), summary="One preset"
)
def get_preset(name: Annotated[str, Path(max_length=64, examples=["crab-walk"])]) -> PresetDetail:
    """The preset's full experiment config: what `POST /runs {"preset": name}` starts from."""
    if name not in PRESETS:
        raise NotFound(f"unknown preset {name!r}; known presets: {', '.join(PRESETS)}")
    return PresetDetail(**_preset(name))


def _database(sessions: Any) -> CheckOut:
    check = check_database(sessions)
    return CheckOut(ok=check.ok, detail=check.detail)  # the dialect's name, or the error


def _redis(url: str | None) -> CheckOut:
    if not url:
        return CheckOut(ok=True, configured=False, detail="REDIS_URL not set (local backend)")
    check = check_redis(url)
    return CheckOut(ok=check.ok, detail=None if check.ok else check.detail)


@router.get(
    "/healthz",
    response_model=HealthOut,
    responses={503: {"model": HealthOut, "description": "The database or Redis is unreachable"}},
    summary="Health",
)
def get_health(settings: SettingsDep, sessions: SessionsDep) -> JSONResponse:
    """200 when the database (and Redis, if REDIS_URL is set) answer; 503 naming which
    did not."""
    database = _database(sessions)
    redis = _redis(settings.redis_url)
    ok = database.ok and redis.ok
    body = HealthOut(status="ok" if ok else "failing", database=database, redis=redis)
    return JSONResponse(body.model_dump(mode="json"), status_code=200 if ok else 503)


def _escape(value: str) -> str:
    return value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


def _line(name: str, value: float, labels: dict[str, str] | None = None) -> str:
    number = str(value) if isinstance(value, int) else repr(float(value))
    if not labels:
        return f"{name} {number}"
    inner = ",".join(f'{k}="{_escape(v)}"' for k, v in labels.items())
    return f"{name}{{{inner}}} {number}"


def metrics_text(settings: Any, sessions: Any) -> str:
    """The Prometheus text exposition (format 0.0.4) of the database and the queue."""
    from api.queries import evaluation_totals, evaluations_by_status

    with read_session(sessions) as session:
        evaluations, hits, seconds = evaluation_totals(session=session)
        by_status = queries.runs_by_status(session=session)
        rows = evaluations_by_status(session=session)
    out = [
        "# HELP gaitlab_evaluations_total Pair evaluations of the runs in the database "
        "(cache hits included; a deleted run takes its own away).",
        "# TYPE gaitlab_evaluations_total counter",
        _line("gaitlab_evaluations_total", evaluations),
        "# HELP gaitlab_cache_hits_total Evaluations served from the evaluation cache.",
        "# TYPE gaitlab_cache_hits_total counter",
        _line("gaitlab_cache_hits_total", hits),
        "# HELP gaitlab_evaluation_seconds_total Simulator seconds spent on the evaluations.",
        "# TYPE gaitlab_evaluation_seconds_total counter",
        _line("gaitlab_evaluation_seconds_total", float(seconds)),
        "# HELP gaitlab_runs Runs by status.",
        "# TYPE gaitlab_runs gauge",
    ]
    out += [_line("gaitlab_runs", count, {"status": str(s)}) for s, count in by_status.items()]
    out += [
        "# HELP gaitlab_evaluations_by_status Evaluation rows by status (a row is written "
        "once, when its evaluation is done or failed).",
        "# TYPE gaitlab_evaluations_by_status gauge",
    ]
    out += [
        _line("gaitlab_evaluations_by_status", count, {"status": str(s)})
        for s, count in rows.items()
    ]
    depth, waiting, workers, up = _queue(settings)
    out += [
        "# HELP gaitlab_open_evaluations Evaluations waiting for a result: those of the "
        "batch jobs queued or started on the RQ queue (0 with the local backend).",
        "# TYPE gaitlab_open_evaluations gauge",
    ]
    if waiting is not None:
        out.append(_line("gaitlab_open_evaluations", waiting))
    out += [
        "# HELP gaitlab_queue_depth Jobs waiting on the RQ queue (0 with the local backend).",
        "# TYPE gaitlab_queue_depth gauge",
    ]
    backend = "rq" if settings.redis_url else "local"
    labels = {"backend": backend, "queue": settings.queue}
    if depth is not None:
        out.append(_line("gaitlab_queue_depth", depth, labels))
    out += [
        "# HELP gaitlab_workers RQ workers serving the queue.",
        "# TYPE gaitlab_workers gauge",
        _line("gaitlab_workers", workers, labels),
        "# HELP gaitlab_redis_up 1 when Redis answers (1 when none is configured).",
        "# TYPE gaitlab_redis_up gauge",
        _line("gaitlab_redis_up", up),
    ]
    return "\n".join(out) + "\n"


def _queue(settings: Any) -> tuple[int | None, int | None, int, int]:
    """(queue depth, evaluations in flight, workers, redis up); depth and evaluations None
    when Redis does not answer."""
    if not settings.redis_url:
        return 0, 0, 0, 1
    from redis.exceptions import RedisError
    from rq import Worker

    from dispatch.connection import job_queue, redis_connection
    from dispatch.inflight import evaluations_in_flight

    connection = redis_connection(settings.redis_url, role="api")
    try:
        queue = job_queue(connection, settings.queue)
        waiting = evaluations_in_flight(connection, queue)
        return queue.count, waiting, Worker.count(queue=queue), 1
    except RedisError:
        return None, None, 0, 0
    finally:
        connection.close()


@router.get(
    "/metrics",
    response_class=PlainTextResponse,
    responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}}}},
    summary="Prometheus metrics",
)
def metrics(settings: SettingsDep, sessions: SessionsDep) -> PlainTextResponse:
    """gaitlab_evaluations_total, gaitlab_evaluation_seconds_total, gaitlab_queue_depth,
    gaitlab_runs{status=...} and a few more, in the Prometheus text format."""
    return PlainTextResponse(
        metrics_text(settings, sessions), media_type="text/plain; version=0.0.4; charset=utf-8"
    )
