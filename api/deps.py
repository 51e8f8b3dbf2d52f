"""`Annotated` dependency aliases that keep route signatures short."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Path, Request
from sqlalchemy.orm import Session, sessionmaker

from api.auth import require_token
from api.settings import ApiSettings
from db.engine import read_session
from dispatch.interfaces import Jobs

__all__ = ["JobsDep", "RunId", "SessionDep", "SessionsDep", "SettingsDep", "TokenDep"]


def _settings(request: Request) -> ApiSettings:
    settings: ApiSettings = request.app.state.settings
    return settings


def _sessions(request: Request) -> sessionmaker[Session]:
    sessions: sessionmaker[Session] = request.app.state.sessions
    return sessions


def _read(sessions: Annotated[sessionmaker[Session], Depends(_sessions)]) -> Iterator[Session]:
    with read_session(sessions) as session:
        yield session


def _jobs(request: Request) -> Jobs:
    jobs: Jobs = request.app.state.jobs
    return jobs


SettingsDep = Annotated[ApiSettings, Depends(_settings)]
# Reads: one read-only transaction per request. Writes open `write_session(sessions)`
# themselves, so the commit happens before the response is built, never after it is sent.
SessionDep = Annotated[Session, Depends(_read)]
SessionsDep = Annotated[sessionmaker[Session], Depends(_sessions)]
JobsDep = Annotated[Jobs, Depends(_jobs)]
TokenDep = Depends(require_token)
RunId = Annotated[int, Path(ge=1, le=2**31 - 1, description="the run's id", examples=[7])]
