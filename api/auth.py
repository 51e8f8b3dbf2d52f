"""Bearer-token check for the mutating endpoints; reads stay open."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from api.exceptions import Unauthorized

__all__ = ["require_token"]

# auto_error=False: a missing header is our 401 with a clear message, not FastAPI's 403.
_bearer = HTTPBearer(
    auto_error=False,
    description="GAITLAB_API_TOKEN; needed by POST and DELETE when the server sets one",
)


def require_token(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """Pass when no token is configured, or when the bearer token matches it."""
    expected = request.app.state.settings.api_token
    if not expected:
        return
    if credentials is None:
        raise Unauthorized(
            "this endpoint changes state and needs 'Authorization: Bearer <token>' "
            "(the server's GAITLAB_API_TOKEN)"
        )
    if not hmac.compare_digest(credentials.credentials.encode(), expected.encode()):
        raise Unauthorized("the bearer token does not match the server's GAITLAB_API_TOKEN")
