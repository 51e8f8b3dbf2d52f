"""The one error shape of the API: RFC 9457 problem details, their models and `responses=`.

Every error is `application/problem+json`: `type` (always `about:blank`: the status code
says what kind of problem it is), `title` (the status phrase), `status`, `detail` (one
sentence; for a 422 it names every bad field), `instance` (the request's path), and, by
kind, extension members: `errors` (each bad field: loc, msg, type) on a 422, `run_status`
on a 409, `error` (the renderer's own) on a failed render.
"""

from __future__ import annotations

from http import HTTPStatus
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from db.models import RunStatus

__all__ = [
    "PROBLEM_JSON",
    "ConflictProblem",
    "Problem",
    "ProblemItem",
    "RenderFailedProblem",
    "ValidationProblem",
    "errors",
    "problem_body",
    "title_of",
]

PROBLEM_JSON = "application/problem+json"


def title_of(status: int) -> str:
    """The status phrase, the title RFC 9457 asks for with `about:blank`."""
    try:
        return HTTPStatus(status).phrase
    except ValueError:
        return "Error"


def problem_body(status: int, detail: str, instance: str | None, **extra: Any) -> dict[str, Any]:
    """A problem-details document (extension members after the standard ones)."""
    body: dict[str, Any] = {
        "type": "about:blank",
        "title": title_of(status),
        "status": status,
        "detail": detail,
    }
    if instance is not None:
        body["instance"] = instance
    body.update(extra)
    return body


class Problem(BaseModel):
    """RFC 9457 problem details: what every error response of the API is."""

    model_config = ConfigDict(
        extra="allow",
        json_schema_extra={
            "examples": [
                {
                    "type": "about:blank",
                    "title": "Not Found",
                    "status": 404,
                    "detail": "no run 7",
                    "instance": "/runs/7",
                }
            ]
        },
    )

    type: str = Field("about:blank", description="the problem type, a URI reference")
    title: str = Field(description="the HTTP status phrase")
    status: int = Field(ge=400, le=599, description="the HTTP status code")
    detail: str = Field(description="what went wrong, in one sentence")
    instance: str | None = Field(None, description="the request's path")


class ProblemItem(BaseModel):
    """One bad field: where (FastAPI's `loc`: body, query, path or header, then the names)."""

    loc: list[str | int]
    msg: str
    type: str
    line: int | None = Field(None, ge=1, description="in program or sync text: its line")
    column: int | None = Field(None, ge=1, description="in program or sync text: its column")


class ValidationProblem(Problem):
    """422: `detail` names every bad field in one line; `errors` has each of them."""

    errors: list[ProblemItem]

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "type": "about:blank",
                    "title": "Unprocessable Entity",
                    "status": 422,
                    "detail": "body overrides.programs.population: Input should be greater "
                    "than or equal to 1",
                    "instance": "/runs",
                    "errors": [
                        {
                            "loc": ["body", "overrides", "programs.population"],
                            "msg": "Input should be greater than or equal to 1",
                            "type": "greater_than_equal",
                        }
                    ],
                }
            ]
        }
    )


class ConflictProblem(Problem):
    """409: the run's status does not allow the change."""

    run_status: RunStatus | None = Field(None, description="the run's status now")


class RenderFailedProblem(Problem):
    """502 of a failed render: the renderer's error."""

    error: str | None = Field(None, description="the renderer's own error (its last line)")


_DESCRIPTIONS = {
    401: "Missing or wrong bearer token (only when GAITLAB_API_TOKEN is set)",
    404: "No such run, champion, preset or artifact",
    409: "Illegal state change for the run's current status",
    413: "Request body larger than the limit (1 MiB by default)",
    502: "A worker job failed",
    503: "A backing service (database or Redis) does not answer",
    504: "The job did not finish within the timeout",
}
_MODELS: dict[int, type[BaseModel]] = {409: ConflictProblem, 502: RenderFailedProblem}
_INVALID = (
    "Invalid request, each bad field named in `errors`: a value out of bounds, a body that "
    "is not JSON in UTF-8, text with a NUL character or a lone surrogate (which the database "
    "cannot store), program or sync text that does not parse (with its line and column)"
)


def errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    """`responses=` entries documenting the given error statuses (422 is always added).

    FastAPI files a model's schema under application/json; the app's OpenAPI document
    moves every 4xx/5xx one to application/problem+json, the type they are sent as.
    """
    out: dict[int | str, dict[str, Any]] = {
        code: {"model": _MODELS.get(code, Problem), "description": _DESCRIPTIONS[code]}
        for code in codes
    }
    out[422] = {"model": ValidationProblem, "description": _INVALID}
    return out
