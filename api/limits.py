"""Request body checks as ASGI middleware: the size limit (Content-Length first, then the
stream) and, for JSON, UTF-8 (RFC 8259) and a nesting depth, answered as problem details."""

from __future__ import annotations

import json
import re
from typing import Any

from api.problems import PROBLEM_JSON, problem_body

__all__ = ["MAX_JSON_DEPTH", "BodyLimit", "json_depth"]

# No request body of the API nests deeper than a few levels (a whole experiment config is
# four); this bound keeps every recursive step after the parser (pydantic, the config's own
# checks) far from Python's recursion limit, so any body the parser takes gets a 4xx.
MAX_JSON_DEPTH = 32

_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)
_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")

Scope = dict[str, Any]
Message = dict[str, Any]


class BodyLimit:
    """413 for a body over `max_bytes`, whether it declares its length or streams it; 422
    for a JSON body that is not UTF-8.

    The body is read here, up to the limit, before the app sees it: a chunked upload that
    runs past the limit is answered 413 without the route ever starting, and within the
    limit the app gets the same bytes replayed.
    """

    def __init__(self, app: Any, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = self._declared(scope)
        if declared is not None and declared > self.max_bytes:
            await self._reject(scope, send, declared)
            return
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                await self._reject(scope, send, None)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        if body and _json(scope) and not _utf8(body):
            await _send(
                scope,
                send,
                422,
                "body: the body is not UTF-8 text",
                errors=[
                    {"loc": ["body"], "msg": "the body is not UTF-8 text", "type": "json_invalid"}
                ],
            )
            return
        depth = json_depth(body) if body and _json(scope) and _many_brackets(body) else 0
        if depth > MAX_JSON_DEPTH:
            message = f"the JSON nests {depth} levels deep; at most {MAX_JSON_DEPTH}"
            await _send(
                scope,
                send,
                422,
                f"body: {message}",
                errors=[{"loc": ["body"], "msg": message, "type": "json_too_deep"}],
                close=False,
            )
            return
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return dict(await receive())

        await self.app(scope, replay, send)

    @staticmethod
    def _declared(scope: Scope) -> int | None:
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    return int(value)
                except ValueError:
                    return None
        return None

    async def _reject(self, scope: Scope, send: Any, declared: int | None) -> None:
        size = f"{declared} bytes" if declared is not None else "more"
        detail = f"request body is {size}; the limit is {self.max_bytes} bytes"
        await _send(scope, send, 413, detail)


def _header(scope: Scope, wanted: bytes) -> bytes | None:
    for name, value in scope.get("headers", ()):
        if name == wanted:
            return bytes(value)
    return None


def _json(scope: Scope) -> bool:
    """A body FastAPI reads as JSON: declared so, or of no declared type at all."""
    kind = (_header(scope, b"content-type") or b"").split(b";")[0].strip().lower()
    return not kind or kind == b"application/json" or kind.endswith(b"+json")


def json_depth(body: bytes) -> int:
    """How deep the arrays and objects of JSON text nest (0 for a scalar), without parsing
    it; text that is not JSON gets some number, and the parser's own error later."""
    brackets = _STRING.sub(b"", body).translate(None, _NOT_BRACKETS)
    depth = deepest = 0
    for byte in brackets:
        depth += 1 if byte in b"[{" else -1
        deepest = max(deepest, depth)
    return deepest


def _many_brackets(body: bytes) -> bool:
    """Whether `body` has brackets enough to nest past the bound: most bodies have a few,
    and two counts at C speed spare them the scan."""
    return body.count(b"[") + body.count(b"{") > MAX_JSON_DEPTH


def _utf8(body: bytes) -> bool:
    try:
        body.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


async def _send(
    scope: Scope, send: Any, status: int, detail: str, *, close: bool = True, **extra: Any
) -> None:
    body = json.dumps(problem_body(status, detail, scope.get("path"), **extra)).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", PROBLEM_JSON.encode()),
                (b"content-length", str(len(body)).encode()),
                *([(b"connection", b"close")] if close else []),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})
