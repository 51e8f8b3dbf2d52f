"""POST /evaluate: one given pair in a fresh simulated world, now, outside any run."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from api.deps import JobsDep, SessionsDep, SettingsDep, TokenDep
from api.exceptions import BadProgram
from api.schemas import errors
from api.schemas_pairs import EvaluateRequest, EvaluateResult
from api.views import leg_sync
from db import queries
from db.engine import read_session, write_session

__all__ = ["router"]

router = APIRouter(tags=["evaluate"])

JOB_FUNCTION = "worker.jobs.evaluate_batch"
# Parser bounds for text from outside: the engine's own limits (ProgramsConfig maxima).
MAX_NODES = 5000
MAX_DEPTH = 30


def _programs(body: EvaluateRequest) -> list[str]:
    """Each program through the strict parser, back as canonical text (never eval'd)."""
    from evolution.exceptions import ProgramSyntaxError, UnknownFunctionSetError
    from evolution.functions import get_function_set
    from evolution.lisp import format_tree, parse_tree

    try:
        get_function_set(body.function_set)
    except UnknownFunctionSetError as error:
        from api.exceptions import Invalid

        raise Invalid(
            [{"loc": ["body", "function_set"], "msg": str(error), "type": "value_error"}]
        ) from None
    out = []
    for index, text in enumerate(body.programs):
        try:
            tree = parse_tree(
                text, body.function_set, max_text=20_000, max_nodes=MAX_NODES, max_depth=MAX_DEPTH
            )
        except ProgramSyntaxError as error:
            field = f"programs.{index}"
            raise BadProgram(
                f"{field}: line {error.line}, column {error.column}: {error.reason}",
                field=field,
                line=error.line,
                column=error.column,
            ) from None
        out.append(format_tree(tree))
    return out


def _sync(body: EvaluateRequest) -> tuple[list[bool], list[float]]:
    from evolution.exceptions import SyncSpecError
    from evolution.sync import parse_sync_spec

    if isinstance(body.sync, str):
        try:
            reversed_, phases = parse_sync_spec(body.sync)
        except SyncSpecError as error:
            raise BadProgram(
                f"sync: column {error.column}: {error.reason}",
                field="sync",
                line=1,
                column=error.column,
            ) from None
        return list(reversed_), list(phases)
    by_leg = {item.leg: item for item in body.sync}
    if len(by_leg) != 4:
        from api.exceptions import Invalid

        raise Invalid(
            [
                {
                    "loc": ["body", "sync"],
                    "msg": "give each leg (FL, FR, BL, BR) exactly once",
                    "type": "value_error",
                }
            ]
        )
    legs = ("FL", "FR", "BL", "BR")
    return [by_leg[leg].reversed for leg in legs], [by_leg[leg].phase for leg in legs]


_MEASURED = set(EvaluateResult.model_fields) - {
    "status",
    "fitness",
    "programs",
    "sync",
    "cached",
    "seconds",
    "worker",
    "backend",
}


def _setup(body: EvaluateRequest) -> dict[str, Any]:
    from sim.config import ArenaConfig, SimConfig
    from sim.tasks import robot_for_task, task_by_name

    robot = robot_for_task(body.task, **({"kind": body.robot} if body.robot else {}))
    sim = SimConfig(**body.sim.model_dump(exclude_none=True))
    return {
        "robot": robot.model_dump(mode="json"),
        "arena": ArenaConfig().model_dump(mode="json"),
        "task": task_by_name(body.task).model_dump(mode="json"),
        "sim": sim.model_dump(mode="json"),
        "gait": {"period": body.period},
    }


@router.post(
    "/evaluate",
    response_model=EvaluateResult,
    responses=errors(400, 401, 413, 502, 503, 504),
    dependencies=[TokenDep],
    summary="Evaluate one pair",
)
def evaluate(
    body: EvaluateRequest, settings: SettingsDep, sessions: SessionsDep, jobs: JobsDep
) -> EvaluateResult:
    """Simulate the pair (3 LISP programs + sync) on the task and return the episode's
    measurements. Synchronous: an RQ job on the gaitlab queue when REDIS_URL is set, else
    the API's own process pool; 504 after GAITLAB_EVALUATE_TIMEOUT (120 s). Results are
    shared with the runs' evaluation cache."""
    from core.keys import cache_key, setup_digest

    programs = _programs(body)
    reversed_, phases = _sync(body)
    setup = _setup(body)
    pair = {
        "id": "evaluate",
        "programs": programs,
        "function_set": body.function_set,
        "reversed": reversed_,
        "phases": phases,
    }
    key = cache_key(setup_digest(setup), pair)
    with read_session(sessions) as session:
        hit = queries.cache_get_many(session=session, keys=[key]).get(key)
    cached = hit is not None and bool(hit[1]) and "trajectory" in (hit[1] or {})
    if cached:
        assert hit is not None
        measurements = dict(hit[1] or {})
        fitness, seconds, worker = hit[0], None, None
        status = str(measurements.pop("status", "ok"))
    else:
        result = jobs.run(
            JOB_FUNCTION, {"setup": setup, "items": [pair]}, settings.evaluate_timeout
        )
        item = result["results"][0]
        measurements = dict(item["measurements"])
        fitness, seconds, worker = float(item["fitness"]), item.get("seconds"), result.get("worker")
        status = str(item.get("status", "ok"))
        with write_session(sessions) as session:
            queries.cache_put_many(
                session=session,
                rows=[
                    {"key": key, "fitness": fitness, "result": {**measurements, "status": status}}
                ],
            )
    measurements.pop("fitness", None)
    measurements.pop("seconds", None)
    return EvaluateResult(
        **{k: v for k, v in measurements.items() if k in _MEASURED},
        status=status,
        fitness=fitness,
        programs=programs,
        sync=leg_sync(reversed_, phases),
        cached=cached,
        seconds=seconds,
        worker=worker,
        backend=jobs.backend,
    )
