"""Drive one run to its end in this process: the one way `gaitlab run`, the reproduction,
bench/ and the tests put a coordinator to work on a run."""

from __future__ import annotations

import os
import socket
import time
import uuid
from collections.abc import Callable

from sqlalchemy.orm import Session, sessionmaker

from core.config import ExperimentConfig
from core.settings import Settings
from db import queries
from db.store import SqlRunStore
from dispatch.backends import Dispatcher
from gaitlab.wiring.exceptions import RunHeld
from scheduler.coordinator import Coordinator, ProgressEvent

__all__ = ["create_run", "drive_run", "owner_id"]


def owner_id(role: str) -> str:
    """A coordinator's lease owner: role, host, pid and a random suffix (pids are reused)."""
    return f"{role}:{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:6]}"


def create_run(
    sessions: sessionmaker[Session], config: ExperimentConfig, preset: str | None = None
) -> int:
    """Store a queued run of this validated config; returns its id."""
    with sessions.begin() as session:
        return int(queries.create_run(session=session, **config.run_fields(preset)).id)


def drive_run(
    sessions: sessionmaker[Session],
    settings: Settings,
    dispatcher: Dispatcher,
    run_id: int,
    *,
    owner: str | None = None,
    on_progress: Callable[[ProgressEvent], None] | None = None,
    stop: Callable[[], bool] = lambda: False,
    wait_for_lease: float = 0.0,
) -> str:
    """Claim run `run_id` and drive it to the end (or until `stop()`); returns its status.

    The coordinator keeps the run in a `SqlRunStore` on `sessions`.

    `wait_for_lease` seconds are given to a dead coordinator's lease to run out (a resumed
    reproduction); past them, or at once by default, a held run raises RunHeld.
    """
    coordinator = Coordinator(
        store=SqlRunStore(sessions),
        settings=settings,
        dispatcher=dispatcher,
        owner=owner or owner_id("run"),
        on_progress=on_progress,
    )
    deadline = time.monotonic() + wait_for_lease
    while coordinator.claim(run_id) is None:
        if time.monotonic() >= deadline:
            raise RunHeld(f"run {run_id} is held by another coordinator")
        time.sleep(1.0)
    try:
        return coordinator.drive(run_id, stop=stop)
    finally:
        dispatcher.forget_all()
