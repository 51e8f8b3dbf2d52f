"""POST /evaluate: one given pair in a fresh simulated world, now, outside any run."""

from __future__ import annotations

from fastapi import APIRouter

from api.deps import JobsDep, SessionsDep, SettingsDep, TokenDep
from api.exceptions import BadProgram
from api.schemas import errors
from api.schemas_pairs import EvaluateRequest, EvaluateResult
from api.views import leg_sync
from body.legs import LEG_NAMES
from core.records import BatchResult, EvaluationSetup
from db import queries
from db.engine import read_session, write_session
from dispatch.functions import EVALUATE_BATCH
from evolution.records import Pair

__all__ = ["router"]

router = APIRouter(tags=["evaluate"])

JOB_FUNCTION = EVALUATE_BATCH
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
            raise BadProgram(
                ["body", "programs", index], error.reason, line=error.line, column=error.column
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
            raise BadProgram(["body", "sync"], error.reason, line=1, column=error.column) from None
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
    return (
        [by_leg[leg].reversed for leg in LEG_NAMES],  # type: ignore[index]
        [by_leg[leg].phase for leg in LEG_NAMES],  # type: ignore[index]
    )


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


def _setup(body: EvaluateRequest) -> EvaluationSetup:
    return EvaluationSetup.for_task(
        body.task,
        robot=body.robot,
        sim=body.sim.model_dump(exclude_none=True),
        period=body.period,
    )


@router.post(
    "/evaluate",
    response_model=EvaluateResult,
    responses=errors(401, 413, 502, 503, 504),
    dependencies=[TokenDep],
    summary="Evaluate one pair",
)
def evaluate_pair(
    body: EvaluateRequest, settings: SettingsDep, sessions: SessionsDep, jobs: JobsDep
) -> EvaluateResult:
    """Simulate the pair (3 LISP programs + sync) on the task and return the episode's
    measurements. Synchronous: an RQ job on the gaitlab queue when REDIS_URL is set, else
    the API's own process pool; 504 after GAITLAB_EVALUATE_TIMEOUT (120 s). Results are
    shared with the runs' evaluation cache."""
    programs = _programs(body)
    reversed_, phases = _sync(body)
    setup = _setup(body)
    pair = Pair(tuple(programs), body.function_set, tuple(reversed_), tuple(phases))
    key = setup.cache_key(pair)
    with read_session(sessions) as session:
        hit = queries.cache_get_many(session=session, keys=[key]).get(key)
    cached = hit is not None and bool(hit[1]) and "trajectory" in (hit[1] or {})
    if cached:
        assert hit is not None
        measurements = dict(hit[1] or {})
        fitness, seconds, worker = hit[0], None, None
        status = str(measurements.pop("status", "ok"))
    else:
        payload = {"setup": setup.to_payload(), "items": [{"id": "evaluate", **pair.to_payload()}]}
        batch = BatchResult.from_payload(jobs.run(JOB_FUNCTION, payload, settings.evaluate_timeout))
        item = batch.results[0]
        measurements = dict(item.measurements)
        fitness, seconds, worker, status = item.fitness, item.seconds, batch.worker, item.status
        with write_session(sessions) as session:
            queries.cache_put_many(
                session=session,
                rows=[{"key": key, "fitness": fitness, "result": item.cached_result()}],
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
