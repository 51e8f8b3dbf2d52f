"""Build the dispatcher a coordinator sends its evaluations through: local pool or RQ."""

from __future__ import annotations

from core.config import DispatchConfig
from core.settings import Settings
from dispatch.backends import Dispatcher, LocalDispatcher, RQDispatcher
from gaitlab.wiring.exceptions import WiringError

__all__ = ["BACKENDS", "make_dispatcher"]

BACKENDS = ("local", "rq")


def make_dispatcher(
    backend: str, settings: Settings, dispatch: DispatchConfig | None = None
) -> Dispatcher:
    """`local`: a process pool here (GAITLAB_LOCAL_WORKERS); `rq`: the queue at REDIS_URL."""
    dispatch = dispatch or DispatchConfig()
    if backend == "local":
        return LocalDispatcher(settings.local_workers, max_attempts=dispatch.max_attempts)
    if backend == "rq":
        if not settings.redis_url:
            raise WiringError(
                "the rq backend needs REDIS_URL, e.g. REDIS_URL=redis://127.0.0.1:6379/0"
            )
        return RQDispatcher(
            settings.redis_url,
            queue=settings.queue,
            job_timeout=dispatch.job_timeout,
            max_attempts=dispatch.max_attempts,
            stale_seconds=dispatch.stale_seconds,
        )
    raise WiringError(f"unknown backend {backend!r}: use {' or '.join(BACKENDS)}")
