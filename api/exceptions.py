"""The API's errors: each maps to one HTTP status and a JSON body that says what failed."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from dispatch import exceptions as dispatch_errors

__all__ = [
    "ApiError",
    "BadProgram",
    "Conflict",
    "Invalid",
    "JobFailed",
    "JobTimeout",
    "NotFound",
    "Unauthorized",
    "Unavailable",
    "from_dispatch",
    "install_handlers",
    "validation_body",
]


class ApiError(Exception):
    """An error a route raises on purpose; `extra` goes into the JSON body beside `detail`."""

    status_code = 500

    def __init__(self, detail: str, **extra: Any) -> None:
        super().__init__(detail)
        self.detail = detail
        self.extra = extra

    def body(self) -> dict[str, Any]:
        return {"detail": self.detail, **self.extra}


class Invalid(ApiError):
    """A 422 found after FastAPI's own validation (an override the config refuses)."""

    status_code = 422

    def __init__(self, items: list[dict[str, Any]]) -> None:
        self.problem = validation_body(items)
        super().__init__(self.problem["message"])

    def body(self) -> dict[str, Any]:
        return self.problem


class NotFound(ApiError):
    status_code = 404


class Conflict(ApiError):
    """An illegal state change (pause a finished run, delete a running one)."""

    status_code = 409


class BadProgram(ApiError):
    """LISP or sync text that does not parse; extra carries field, line and column."""

    status_code = 400


class Unauthorized(ApiError):
    status_code = 401


class JobFailed(ApiError):
    """A worker job (evaluation, rendering) failed: 502, the upstream did not deliver."""

    status_code = 502


class JobTimeout(ApiError):
    status_code = 504


class Unavailable(ApiError):
    """A backing service (database, Redis) does not answer."""

    status_code = 503


def from_dispatch(error: dispatch_errors.DispatchError) -> ApiError:
    """The API's error for a dispatch backend's: same message, the HTTP status of its kind."""
    if isinstance(error, dispatch_errors.JobTimeout):
        return JobTimeout(str(error))
    if isinstance(error, dispatch_errors.QueueUnavailable):
        return Unavailable(str(error))
    return JobFailed(str(error))  # JobFailed, or any other: the upstream did not deliver


_TAGS = frozenset({"from-preset", "from-config"})


def _where(loc: tuple[Any, ...] | list[Any]) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header"):
        head, rest = parts[0], parts[1:]
        return f"{head} {'.'.join(rest)}" if rest else head
    return ".".join(parts) or "request"


def validation_body(errors: list[dict[str, Any]]) -> dict[str, Any]:
    """FastAPI's 422 shape (`detail` list) plus one `message` line naming every field."""
    detail = []
    for error in errors:
        detail.append(
            {
                # Union members' tags (api.schemas.UNION_TAGS) are not fields: drop them.
                "loc": [p for p in error.get("loc", ()) if p not in _TAGS],
                "msg": str(error.get("msg", "")),
                "type": str(error.get("type", "value_error")),
            }
        )
    message = "; ".join(f"{_where(e['loc'])}: {e['msg']}" for e in detail) or "invalid request"
    return {"message": message, "detail": detail}


def install_handlers(app: FastAPI) -> None:
    async def api_error(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, ApiError)
        headers = {"WWW-Authenticate": "Bearer"} if isinstance(exc, Unauthorized) else None
        return JSONResponse(exc.body(), status_code=exc.status_code, headers=headers)

    async def dispatch_error(request: Request, exc: Exception) -> JSONResponse:
        # Routes let the backends' errors through (dispatch sits below the API); this is
        # the one place they become HTTP errors.
        assert isinstance(exc, dispatch_errors.DispatchError)
        return await api_error(request, from_dispatch(exc))

    async def invalid(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        return JSONResponse(validation_body(list(exc.errors())), status_code=422)

    app.add_exception_handler(ApiError, api_error)
    app.add_exception_handler(dispatch_errors.DispatchError, dispatch_error)
    app.add_exception_handler(RequestValidationError, invalid)
