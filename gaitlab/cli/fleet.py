"""CLI for the fleet's long-running services: the coordinator, RQ workers, migrations."""

from __future__ import annotations

import logging
import os
import signal
import socket
import uuid
from enum import StrEnum
from typing import Annotated, Any

import typer

from core.settings import load_settings

__all__ = ["register"]


class WorkerKind(StrEnum):
    """How `gaitlab worker` runs its jobs: in a work horse forked for each, or in itself."""

    fork = "fork"
    simple = "simple"


DEFAULT_WORKER_KIND = WorkerKind.simple


def _fail(message: str) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(2)


def scheduler_command(
    backend: Annotated[
        str, typer.Option(help="rq (REDIS_URL workers) or local (a process pool here)")
    ] = "rq",
    once: Annotated[bool, typer.Option(help="exit when no queued run is left")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v")] = False,
) -> None:
    """Run the coordinator: claim queued runs and drive them to the end.

    It keeps the populations in DATABASE_URL (default SQLite in $GAITLAB_HOME) and sends
    evaluations to RQ workers on REDIS_URL. Several coordinators may run at once: each
    run is held by one of them under a lease, and taken over when that lease expires.

    Example: DATABASE_URL=postgresql://db/gaitlab REDIS_URL=redis://q:6379/0 gaitlab scheduler
    """
    from db.store import SqlRunStore
    from scheduler.coordinator import Coordinator

    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
    )
    from gaitlab.wiring.database import open_database
    from gaitlab.wiring.dispatcher import make_dispatcher
    from gaitlab.wiring.driving import owner_id
    from gaitlab.wiring.exceptions import WiringError

    settings = load_settings()
    try:
        dispatcher = make_dispatcher(backend, settings)
    except WiringError as error:
        raise _fail(str(error)) from None
    sessions = open_database(settings.database)
    stopping = {"flag": False}

    def _stop(signum: int, frame: object) -> None:
        stopping["flag"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    coordinator = Coordinator(
        store=SqlRunStore(sessions),
        settings=settings,
        dispatcher=dispatcher,
        owner=owner_id("scheduler"),
    )
    from sqlalchemy.engine import make_url

    logging.getLogger("gaitlab.scheduler").info(
        "coordinator %s on %s (%s backend)",
        coordinator.owner,
        make_url(settings.database).render_as_string(hide_password=True),
        backend,
    )
    try:
        coordinator.serve(stop=lambda: stopping["flag"], once=once)
    finally:
        dispatcher.close()


def worker_command(
    burst: Annotated[bool, typer.Option(help="exit when the queue is empty")] = False,
    name: Annotated[str | None, typer.Option(help="worker name (default host.pid.random)")] = None,
    warm_up: Annotated[
        bool,
        typer.Option(
            envvar="GAITLAB_WORKER_WARM_UP",
            help="run one 0.05-s crab episode before taking jobs, so that the first job (with "
            "--kind fork: every work horse, forked from this process) finds a PyBullet that "
            "has built a world (a few hundredths of a second at start; see worker/warmup.py)",
        ),
    ] = True,
    kind: Annotated[
        WorkerKind,
        typer.Option(
            envvar="GAITLAB_WORKER_KIND",
            help="fork: RQ's worker, a work horse forked for every job; simple: every job in "
            "this one process (no fork), the process replaced after --max-jobs jobs, past "
            "--max-memory, or when a job must be stopped (see dispatch/inprocess.py)",
        ),
    ] = DEFAULT_WORKER_KIND,
    max_jobs: Annotated[
        int,
        typer.Option(
            envvar="GAITLAB_WORKER_MAX_JOBS",
            min=1,
            help="--kind simple: replace the process after this many jobs",
        ),
    ] = 5000,
    max_memory: Annotated[
        float,
        typer.Option(
            envvar="GAITLAB_WORKER_MAX_MEMORY",
            min=1,
            help="--kind simple: replace the process after a job that left it with more "
            "than this many MiB resident",
        ),
    ] = 1024.0,
) -> None:
    """Start an RQ worker for gaitlab evaluations on the queue at REDIS_URL.

    Workers are stateless: they need REDIS_URL and nothing else (no database). Start as
    many as you have cores, on as many machines as you like. A simple worker replaces its
    process by executing its own command line again: the same pid, a new worker name
    unless --name gives one.

    Example: REDIS_URL=redis://coordinator-host:6379/0 gaitlab worker
    """
    import worker.jobs  # noqa: F401 - imports pybullet once, before the work horses fork
    from dispatch.connection import JOB_SERIALIZER, job_queue, redis_connection
    from dispatch.health import noted_worker
    from dispatch.inprocess import InProcessWorker
    from dispatch.worker import ResilientWorker

    settings = load_settings()
    if not settings.redis_url:
        raise _fail("gaitlab worker needs REDIS_URL, e.g. REDIS_URL=redis://127.0.0.1:6379/0")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if warm_up:
        from worker.warmup import WARM_UP_SECONDS
        from worker.warmup import warm_up as run_warm_up

        warmed = run_warm_up()
        logging.getLogger("gaitlab.worker").info(
            "warmed up: one %.2f-s crab episode in %.2f s (%s); work horses fork from here",
            WARM_UP_SECONDS,
            warmed.seconds or 0.0,
            warmed.status,
        )
    # RQ sets the read timeout (its blocking dequeue's + 10 s); the role bounds connecting
    # and keeps idle connections probed, so a Redis host gone from the network is noticed.
    connection = redis_connection(settings.redis_url, role="worker")
    # It waits for a Redis that is down (at start or later) and registers again after a
    # restart that emptied Redis; the jobs Redis lost, the coordinator sends again.
    options: dict[str, Any] = {
        "connection": connection,
        "serializer": JOB_SERIALIZER,
        # A restarted container reuses its pid; the suffix keeps the name free of the dead
        # worker's, which RQ keeps registered until its TTL runs out.
        "name": name or f"{socket.gethostname()}.{os.getpid()}.{uuid.uuid4().hex[:6]}",
        "job_monitoring_interval": 5,  # below DispatchConfig.stale_seconds: silence means loss
    }
    queues = [job_queue(connection, settings.queue)]
    rq_worker = (
        ResilientWorker(queues, **options)
        if kind is WorkerKind.fork
        else InProcessWorker(queues, max_jobs=max_jobs, max_memory_mb=max_memory, **options)
    )
    # Its name and pid, noted here for `gaitlab health` (in a container's own filesystem:
    # containers in the host's network share the hostname, and often the worker's pid).
    with noted_worker(rq_worker.name):
        rq_worker.work(burst=burst, with_scheduler=False)
    if isinstance(rq_worker, InProcessWorker) and rq_worker.replaceable and not burst:
        connection.close()
        rq_worker.replace()


db_app = typer.Typer(help="Database schema and space: migrate, compact.", no_args_is_help=True)


@db_app.command("upgrade")
def db_upgrade() -> None:
    """Migrate DATABASE_URL (default SQLite in $GAITLAB_HOME) to the newest schema.

    Example: DATABASE_URL=postgresql://localhost/gaitlab gaitlab db upgrade
    """
    from db.migrate import current, upgrade

    url = load_settings().database
    upgrade(url)
    typer.echo(f"{url}: at revision {current(url)}")


@db_app.command("compact")
def db_compact(
    full: Annotated[
        bool,
        typer.Option(
            help="PostgreSQL: VACUUM FULL, which gives the space back to the disk but locks "
            "each table while it runs (stop the coordinator first)"
        ),
    ] = False,
) -> None:
    """Hand back the space deleted runs and replaced row versions left in DATABASE_URL.

    SQLite: VACUUM (the file shrinks; it waits for a writer and holds the write lock while
    it runs). PostgreSQL: VACUUM (the space is reused by new rows; runs beside gaitlab), or
    VACUUM FULL with --full. Worth running after `gaitlab db upgrade` to revision 0006 or
    later: the rows it packed left their old size behind.

    Example: gaitlab db compact
    """
    import sqlite3

    from sqlalchemy.exc import SQLAlchemyError

    from db.compaction import compact

    url = load_settings().database
    try:
        done = compact(url, full=full)
    except (OSError, ValueError, sqlite3.Error, SQLAlchemyError) as error:
        # A missing file, a database in memory, SQLite still locked by a writer after the
        # wait, PostgreSQL unreachable: the reason, not a traceback.
        message = str(error)
        raise _fail(message if message.startswith(url) else f"{url}: {message}") from None
    typer.echo(
        f"{url}: {done.how}: {_size(done.before)} before, {_size(done.after)} after "
        f"({_size(done.saved)} handed back)"
    )


def _size(count: int) -> str:
    if abs(count) < 1 << 20:
        return f"{count / 1024:.1f} KiB"
    return f"{count / (1 << 20):.1f} MiB"


def register(app: typer.Typer) -> None:
    app.command("scheduler")(scheduler_command)
    app.command("worker")(worker_command)
    app.add_typer(db_app, name="db")
