"""Binary downloads (the champion's video, its bundle): their own media type, or
`application/octet-stream` for a client that asks for that.

Generic clients know bytes by `application/octet-stream` alone: openapi-python-client,
with its defaults, keeps only JSON, text and octet-stream responses (it left the MP4 and
the zip out of the client, with a warning). So each download is documented under both
types, as a binary string (the client's `File`), and served as octet-stream to an
`Accept` that prefers it; any other client gets the download's own type.
"""

from __future__ import annotations

from typing import Any

from starlette.requests import Request
from starlette.responses import Response

__all__ = ["OCTET_STREAM", "binary_content", "negotiated"]

OCTET_STREAM = "application/octet-stream"
_BINARY = {"type": "string", "format": "binary"}


def binary_content(media_type: str) -> dict[str, Any]:
    """The `content` of a download's response in `responses=`: its type, then octet-stream."""
    return {media_type: {"schema": dict(_BINARY)}, OCTET_STREAM: {"schema": dict(_BINARY)}}


def _quality(accept: str, media_type: str) -> float:
    """The q the Accept header gives `media_type` by name (wildcards do not count)."""
    best = 0.0
    for member in accept.split(","):
        name, *parameters = (part.strip() for part in member.split(";"))
        if name.lower() != media_type:
            continue
        q = 1.0
        for parameter in parameters:
            key, _, value = parameter.partition("=")
            if key.strip().lower() == "q":
                try:
                    q = float(value)
                except ValueError:
                    q = 0.0
        best = max(best, q)
    return best


def negotiated(request: Request, response: Response, media_type: str) -> Response:
    """`response` (of `media_type`), relabelled octet-stream if the Accept header prefers it."""
    accept = request.headers.get("accept", "")
    if response.media_type == media_type and _quality(accept, OCTET_STREAM) > _quality(
        accept, media_type
    ):
        response.media_type = OCTET_STREAM
        response.headers["content-type"] = OCTET_STREAM
    return response
