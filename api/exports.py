"""Streamed downloads of a run's generations and evaluations, as CSV or JSON lines."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Iterable, Iterator
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Path
from fastapi.responses import StreamingResponse

from api.deps import RunId, SessionsDep
from api.exceptions import NotFound
from api.schemas import errors
from api.views import evaluation_out, generation_out
from body.legs import LEG_NAMES
from db import queries
from db.engine import read_session
from db.models import Evaluation, Generation

__all__ = ["MEDIA", "evaluation_rows", "generation_rows", "router"]

router = APIRouter(prefix="/runs/{run_id}", tags=["runs"])

Format = Literal["csv", "jsonl"]
MEDIA = {"csv": "text/csv; charset=utf-8", "jsonl": "application/x-ndjson"}
FormatPath = Annotated[Format, Path(description="csv (a header row) or jsonl (one JSON a line)")]

GENERATION_COLUMNS = [
    "run_id",
    "generation",
    "best_f",
    "mean_f",
    "worst_f",
    "best_s",
    "mean_s",
    "worst_s",
    "tree_size_mean",
    "evaluations",
    "cache_hits",
    "seconds",
    "created_at",
]
EVALUATION_COLUMNS = [
    "run_id",
    "id",
    "generation",
    "request_id",
    "status",
    "cached",
    "fitness",
    "distance",
    "mean_height",
    "attempts",
    "worker",
    "seconds",
    "enqueued_at",
    "finished_at",
    "function_set",
    "program_1",
    "program_2",
    "program_3",
    *(f"reversed_{leg}" for leg in LEG_NAMES),
    *(f"phase_{leg}" for leg in LEG_NAMES),
    "error",
]


def generation_rows(run_id: int, rows: Iterable[Generation]) -> Iterator[dict[str, Any]]:
    """One flat dict per generation: the columns, then the engine's stats as stats.<key>."""
    for row in rows:
        out = generation_out(row).model_dump(mode="json")
        flat = {"run_id": run_id, **{k: out[k] for k in GENERATION_COLUMNS[1:]}}
        flat.update({f"stats.{k}": v for k, v in sorted(out["stats"].items())})
        yield flat


def evaluation_rows(run_id: int, rows: Iterable[Evaluation]) -> Iterator[dict[str, Any]]:
    """One dict per evaluation: the flat columns (the JSON lines add the whole result)."""
    for row in rows:
        out = evaluation_out(row).model_dump(mode="json")
        result = out.get("result") or {}
        programs = (out["programs"] + ["", "", ""])[:3]
        flat: dict[str, Any] = {
            "run_id": run_id,
            **{k: out[k] for k in ("id", "generation", "request_id", "status", "cached")},
            "fitness": out["fitness"],
            "distance": result.get("distance"),
            "mean_height": result.get("mean_height"),
            **{k: out[k] for k in ("attempts", "worker", "seconds", "enqueued_at")},
            "finished_at": out["finished_at"],
            "function_set": out["function_set"],
            "program_1": programs[0],
            "program_2": programs[1],
            "program_3": programs[2],
        }
        by_leg = {s["leg"]: s for s in out["sync"]}
        for leg in LEG_NAMES:
            flat[f"reversed_{leg}"] = by_leg.get(leg, {}).get("reversed")
        for leg in LEG_NAMES:
            flat[f"phase_{leg}"] = by_leg.get(leg, {}).get("phase")
        flat["error"] = out["error"]
        flat["result"] = result
        yield flat


def _csv(records: Iterator[dict[str, Any]], columns: list[str]) -> Iterator[str]:
    buffer = io.StringIO()
    writer: csv.DictWriter[str] | None = None
    for record in records:
        record.pop("result", None)
        if writer is None:
            # The stats columns come from the first row (every row of a run has the same).
            header = columns + [k for k in record if k not in columns]
            writer = csv.DictWriter(buffer, header, extrasaction="ignore", lineterminator="\n")
            writer.writeheader()
        writer.writerow(record)
        if buffer.tell() > 64_000:
            yield buffer.getvalue()
            buffer.seek(0)
            buffer.truncate()
    if writer is None:
        buffer.write(",".join(columns) + "\n")
    yield buffer.getvalue()


def _jsonl(records: Iterator[dict[str, Any]]) -> Iterator[str]:
    for record in records:
        yield json.dumps(record, separators=(",", ":")) + "\n"


Reader = Callable[..., Iterable[Any]]


def _stream(
    sessions: Any,
    run_id: int,
    fmt: str,
    what: str,
    read: Reader,
    shape: Callable[[int, Iterable[Any]], Iterator[dict[str, Any]]],
    columns: list[str],
) -> StreamingResponse:
    with read_session(sessions) as session:
        if queries.get_run(session=session, run_id=run_id) is None:
            raise NotFound(f"no run {run_id}")

    def body() -> Iterator[str]:
        # One read transaction for the whole download, the rows fetched a page at a time.
        with read_session(sessions) as session:
            records = shape(run_id, read(session=session, run_id=run_id))
            yield from _csv(records, columns) if fmt == "csv" else _jsonl(records)

    name = f"run-{run_id}-{what}.{fmt}"
    return StreamingResponse(
        body(),
        media_type=MEDIA[fmt],
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )


def _content(description: str) -> dict[int | str, dict[str, Any]]:
    return {
        200: {
            "description": description,
            "content": {
                "text/csv": {"schema": {"type": "string"}},
                "application/x-ndjson": {"schema": {"type": "string"}},
            },
        },
        **errors(404),
    }


@router.get(
    "/generations.{fmt}",
    response_class=StreamingResponse,
    responses=_content("Every generation, streamed (Content-Disposition names the file)"),
    summary="Download the generations",
)
def download_generations(run_id: RunId, fmt: FormatPath, sessions: SessionsDep) -> Any:
    """Every generation's statistics in order, streamed: CSV with a header row (the
    engine's other statistics as `stats.<name>` columns) or JSON lines."""
    return _stream(
        sessions,
        run_id,
        fmt,
        "generations",
        queries.iter_generations,
        generation_rows,
        GENERATION_COLUMNS,
    )


@router.get(
    "/evaluations.{fmt}",
    response_class=StreamingResponse,
    responses=_content("Every pair evaluation, streamed (Content-Disposition names the file)"),
    summary="Download the evaluations",
)
def download_evaluations(run_id: RunId, fmt: FormatPath, sessions: SessionsDep) -> Any:
    """Every pair evaluation in id order, streamed: CSV (programs, per-leg sync, fitness,
    distance, mean height; one row each) or JSON lines (with the stored result too)."""
    return _stream(
        sessions,
        run_id,
        fmt,
        "evaluations",
        queries.iter_evaluations,
        evaluation_rows,
        EVALUATION_COLUMNS,
    )
