"""The API's errors: each maps to one HTTP status and a problem-details body (RFC 9457)."""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from sqlalchemy.exc import SQLAlchemyError
from starlette.exceptions import HTTPException as StarletteHTTPException

from api.problems import PROBLEM_JSON, problem_body
from body.exceptions import GaitlabError
from db.reachability import unreachable
from dispatch import exceptions as dispatch_errors

__all__ = [
    "DATABASE_RETRY_AFTER",
    "ApiError",
    "BadGateway",
    "BadProgram",
    "Conflict",
    "GatewayTimeout",
    "Invalid",
    "NotFound",
    "Unauthorized",
    "Unavailable",
    "from_dispatch",
    "install_handlers",
    "problem_response",
    "validation_items",
]

log = logging.getLogger(__name__)

# Retry-After (s) of a 503 while the database is unreachable: about one restart of it.
DATABASE_RETRY_AFTER = 5


class ApiError(GaitlabError):
    """An error a route raises on purpose; `extra` become extension members of the problem."""

    status_code = 500

    def __init__(self, detail: str, **extra: Any) -> None:
        super().__init__(detail)
        self.detail = detail
        self.extra = extra

    def body(self, instance: str | None = None) -> dict[str, Any]:
        return problem_body(self.status_code, self.detail, instance, **self.extra)


class Invalid(ApiError):
    """A 422 found after FastAPI's own validation (an override the config refuses)."""

    status_code = 422

    def __init__(self, items: list[dict[str, Any]]) -> None:
        found = validation_items(items)
        super().__init__(_one_line(found), errors=found)


class NotFound(ApiError):
    status_code = 404


class Conflict(ApiError):
    """An illegal state change (pause a finished run, delete a running one)."""

    status_code = 409


class BadProgram(Invalid):
    """LISP or sync text that does not parse: a 422 whose item has the line and column."""

    def __init__(self, loc: list[str | int], reason: str, *, line: int, column: int) -> None:
        super().__init__(
            [
                {
                    "loc": loc,
                    "msg": f"line {line}, column {column}: {reason}",
                    "type": "syntax_error",
                    "line": line,
                    "column": column,
                }
            ]
        )


class Unauthorized(ApiError):
    status_code = 401


class BadGateway(ApiError):
    """A worker job (evaluation, rendering) did not deliver (dispatch.exceptions.JobFailed,
    a failed render): 502."""

    status_code = 502


class GatewayTimeout(ApiError):
    """A worker job did not finish in time (dispatch.exceptions.JobTimeout): 504."""

    status_code = 504


class Unavailable(ApiError):
    """A backing service (database, Redis) does not answer."""

    status_code = 503


def from_dispatch(error: dispatch_errors.DispatchError) -> ApiError:
    """The API's error for a dispatch backend's: same message, the HTTP status of its kind."""
    if isinstance(error, dispatch_errors.JobTimeout):
        return GatewayTimeout(str(error))
    if isinstance(error, dispatch_errors.QueueUnavailable):
        return Unavailable(str(error))
    return BadGateway(str(error))  # JobFailed, or any other: the upstream did not deliver


# Tags of discriminated unions (api.schemas.RunCreate, api.schemas_pairs.SyncInput).
_TAGS = frozenset({"from-preset", "from-config", "sync-text", "sync-legs"})
_SOURCES = ("body", "query", "path", "header")


def _where(loc: list[Any]) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in _SOURCES:
        head, rest = parts[0], parts[1:]
        return f"{head} {'.'.join(rest)}" if rest else head
    return ".".join(parts) or "request"


def validation_items(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """FastAPI's (pydantic's) errors as the problem's `errors`: loc, msg, type (+ line, column)."""
    items = []
    for error in errors:
        item: dict[str, Any] = {
            # Union members' tags are not fields: drop them.
            "loc": [
                p if isinstance(p, int) else str(p) for p in error.get("loc", ()) if p not in _TAGS
            ],
            "msg": str(error.get("msg", "")),
            "type": str(error.get("type", "value_error")),
        }
        for key in ("line", "column"):
            if isinstance(error.get(key), int):
                item[key] = error[key]
        items.append(item)
    return items


def _one_line(items: list[dict[str, Any]]) -> str:
    return "; ".join(f"{_where(e['loc'])}: {e['msg']}" for e in items) or "invalid request"


def problem_response(
    status: int,
    detail: str,
    instance: str | None,
    headers: dict[str, str] | None = None,
    **extra: Any,
) -> JSONResponse:
    return JSONResponse(
        problem_body(status, detail, instance, **extra),
        status_code=status,
        headers=headers,
        media_type=PROBLEM_JSON,
    )


_METHODS = ("DELETE", "GET", "HEAD", "PATCH", "POST", "PUT")


def allowed_methods(app: Any, scope: dict[str, Any]) -> list[str]:
    """Every method some route serves at the scope's path (for Allow), sorted.

    Each method is tried against the routes (included routers answer for their own), as
    Starlette's 405 names only the methods of the first route whose path matched.
    """
    from starlette.routing import Match

    found = [
        method
        for method in _METHODS
        if any(
            route.matches({**scope, "method": method})[0] == Match.FULL
            for route in app.router.routes
        )
    ]
    return sorted({*found, "OPTIONS"}) if found else []


def install_handlers(app: FastAPI) -> None:
    async def api_error(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, ApiError)
        headers = {"WWW-Authenticate": "Bearer"} if isinstance(exc, Unauthorized) else None
        return JSONResponse(
            exc.body(request.url.path),
            status_code=exc.status_code,
            headers=headers,
            media_type=PROBLEM_JSON,
        )

    async def dispatch_error(request: Request, exc: Exception) -> JSONResponse:
        # Routes let the backends' errors through (dispatch sits below the API); this is
        # the one place they become HTTP errors.
        assert isinstance(exc, dispatch_errors.DispatchError)
        return await api_error(request, from_dispatch(exc))

    async def invalid(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        items = validation_items(list(exc.errors()))
        return problem_response(422, _one_line(items), request.url.path, errors=items)

    async def http_error(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, StarletteHTTPException)
        path = request.url.path
        headers = dict(exc.headers or {})
        if isinstance(exc.__cause__, UnicodeDecodeError):  # FastAPI's 400 for such a body
            items = [{"loc": ["body"], "msg": "the body is not UTF-8 text", "type": "json_invalid"}]
            return problem_response(422, _one_line(items), path, errors=items)
        if exc.status_code == 405:
            allowed = allowed_methods(request.app, request.scope)
            headers["Allow"] = ", ".join(allowed)
            if request.method == "OPTIONS":  # what may be done here (RFC 9110 9.3.7)
                return Response(status_code=204, headers=headers)
            detail = f"{request.method} is not allowed on {path}; allowed: {', '.join(allowed)}"
        elif exc.status_code == 404 and exc.detail == "Not Found":
            detail = f"nothing at {path}: see /docs for the API's paths"
        else:
            detail = str(exc.detail)
        return problem_response(exc.status_code, detail, path, headers=headers or None)

    async def crashed(request: Request, exc: Exception) -> JSONResponse:
        log.error("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
        return problem_response(
            500, "internal server error (the server's log has the traceback)", request.url.path
        )

    async def database_error(request: Request, exc: Exception) -> JSONResponse:
        # Registered on the class (not left to `Exception`), so the response goes out as
        # any other and the client's kept-alive connection stays open.
        if not unreachable(exc):
            return await crashed(request, exc)
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        log.warning("database unreachable on %s %s: %s", request.method, request.url.path, reason)
        return problem_response(
            503,
            "the database does not answer; try again shortly",
            request.url.path,
            headers={"Retry-After": str(DATABASE_RETRY_AFTER)},
        )

    app.add_exception_handler(ApiError, api_error)
    app.add_exception_handler(SQLAlchemyError, database_error)
    app.add_exception_handler(dispatch_errors.DispatchError, dispatch_error)
    app.add_exception_handler(RequestValidationError, invalid)
    app.add_exception_handler(StarletteHTTPException, http_error)
    app.add_exception_handler(Exception, crashed)
