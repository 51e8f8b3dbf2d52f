"""The FastAPI app factory: routes, error handlers, body checks, offline docs, optional CORS."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from sqlalchemy.orm import Session, sessionmaker

from api.exceptions import install_handlers
from api.limits import BodyLimit
from api.openapi import openapi_document, operation_id
from api.settings import api_settings
from core.settings import Settings
from dispatch.backends import Jobs, LocalDispatcher, RQDispatcher

__all__ = ["create_app"]

DESCRIPTION = """\
Submit co-evolution experiments (walking gaits for 17-block robots), follow them, and
fetch their champions. The API only writes rows: a coordinator (`gaitlab scheduler`)
claims queued runs and drives them, workers (`gaitlab worker`) evaluate the pairs.

Mutating endpoints (POST, DELETE) need `Authorization: Bearer <token>` when the server
sets `GAITLAB_API_TOKEN`; reads are open and never start work (a champion's video is
rendered on `POST /runs/{run_id}/champion/video`, then fetched with GET).

`POST /runs` takes an `Idempotency-Key` header: sent again with the same key and the same
body (after a lost answer, a timeout, a crashed server), it returns the run the first
request created (200) instead of creating another; with another body, a 422.

Every error is an RFC 9457 problem (`application/problem+json`): `type` (`about:blank`),
`title`, `status`, `detail` (one sentence; a 422's names every bad field), `instance`
(the request's path); a 422 adds `errors`, each bad field's `loc`, `msg` and `type`.
"""

TAGS = [
    {"name": "runs", "description": "Experiments: submit, follow, pause, resume, cancel, delete."},
    {"name": "champions", "description": "The best pair of a run, its exports and its video."},
    {"name": "evaluate", "description": "Evaluate one pair now, outside any run."},
    {"name": "fleet", "description": "The RQ workers, the queue and the coordinators."},
    {"name": "meta", "description": "Presets, health and metrics."},
]


def create_app(
    settings: Settings | None = None, *, sessions: sessionmaker[Session] | None = None
) -> FastAPI:
    """The API for `settings` (default: from the environment); the database must be migrated.

    `sessions` lets a caller share its sessionmaker; otherwise one is made for the
    settings' database, and disposed of at shutdown.
    """
    from db.engine import make_engine, make_sessionmaker

    config = api_settings(settings)
    engine = None
    if sessions is None:
        engine = make_engine(config.database)
        sessions = make_sessionmaker(engine)
    # With REDIS_URL the API's own jobs (/evaluate, videos) go to the fleet's queue, by
    # dotted name; without it, to a small pool of spawned children (never pybullet here).
    jobs: Jobs = (
        RQDispatcher(config.redis_url, queue=config.queue)
        if config.redis_url
        else LocalDispatcher(config.local_jobs, warm_up=None)
    )

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        yield
        jobs.close()
        if engine is not None:
            engine.dispose()

    app = FastAPI(
        title="gaitlab",
        version="0.1.0",
        summary="Distributed co-evolution of walking gaits for simulated legged robots",
        description=DESCRIPTION,
        openapi_tags=TAGS,
        lifespan=lifespan,
        generate_unique_id_function=operation_id,
        docs_url=None,  # api.docs serves them from installed assets, not from a CDN
        redoc_url=None,
    )
    app.openapi = lambda: openapi_document(app)  # type: ignore[method-assign]
    app.state.settings = config
    app.state.sessions = sessions
    app.state.jobs = jobs
    install_handlers(app)
    _routes(app)
    if config.cors_list:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(
            CORSMiddleware,
            allow_origins=config.cors_list,
            allow_methods=["GET", "POST", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "Idempotency-Key"],
            expose_headers=["Location", "Retry-After", "Idempotent-Replayed"],
        )
    # Outermost, so an oversized (or not UTF-8) body is refused before anything reads it.
    app.add_middleware(BodyLimit, max_bytes=config.max_body_bytes)
    return app


def _routes(app: FastAPI) -> None:
    from api import (
        champions,
        compare,
        coordinators,
        dashboard,
        docs,
        evaluate,
        exports,
        fleet,
        meta,
        runs,
    )

    for module in (runs, exports, champions, compare, evaluate, fleet, coordinators, meta):
        app.include_router(module.router)
    dashboard.install(app)  # GET / (the page; a JSON pointer for non-browsers), /static
    docs.install(app)  # /docs, /redoc
