"""Probes of Redis and of this host's RQ worker, shared by /healthz and `gaitlab health`."""

from __future__ import annotations

import os
import socket
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from core.health import TIMEOUT, Check

__all__ = ["TIMEOUT", "Check", "check_redis", "check_worker", "noted_worker", "notes_folder"]


def check_redis(url: str, *, timeout: float = TIMEOUT) -> Check:
    """Redis at `url` answers a PING."""
    from redis.exceptions import RedisError

    from dispatch.connection import redis_connection

    connection = redis_connection(url, timeout=timeout, connect_timeout=timeout)
    try:
        connection.ping()
    except RedisError as error:
        return Check.failed(error)
    finally:
        connection.close()
    return Check(True, "answers")


# A worker's registration names its host and pid, and neither tells containers in the
# host's network apart: they share the hostname, and each container's worker may be its
# pid 7. So each `gaitlab worker` notes its RQ name under its pid in a folder of its own
# filesystem (the container's), and a registration counts as this host's only when a
# live process here noted it.


def notes_folder() -> Path:
    """Where this host's workers note their names (a file per pid, holding the name)."""
    return Path(tempfile.gettempdir()) / f"gaitlab-workers-{os.getuid()}"


@contextmanager
def noted_worker(name: str) -> Iterator[None]:
    """This process is the worker `name` while the block runs (for check_worker)."""
    folder = notes_folder()
    folder.mkdir(mode=0o700, exist_ok=True)
    note = folder / str(os.getpid())
    partial = note.with_suffix(".tmp")
    partial.write_text(name)
    partial.replace(note)  # a restarted container's pid reuses its predecessor's note
    try:
        yield
    finally:
        with suppress(OSError):
            note.unlink()


def _noted() -> dict[tuple[int, str], float]:
    """(pid, name) of every live process here that noted a worker name: its start time."""
    import psutil

    found: dict[tuple[int, str], float] = {}
    with suppress(OSError):
        for note in notes_folder().iterdir():
            if not note.name.isdigit():
                continue
            with suppress(OSError, psutil.Error):
                pid = int(note.name)
                found[(pid, note.read_text().strip())] = psutil.Process(pid).create_time()
    return found


def check_worker(url: str, queue: str, *, timeout: float = TIMEOUT) -> Check:
    """An RQ worker of this host, still alive, listens on `queue` (Redis must answer)."""
    from redis.exceptions import RedisError
    from rq import Worker

    from dispatch.connection import job_queue, redis_connection

    host = socket.gethostname()
    connection = redis_connection(url, timeout=timeout, connect_timeout=timeout)
    try:
        workers = Worker.all(queue=job_queue(connection, queue))
    except RedisError as error:
        return Check.failed(error)
    finally:
        connection.close()
    # A worker killed outright stays registered until its key expires (RQ's worker TTL):
    # a registration counts only if a live process here noted its name and pid, and was
    # made after that process started (a dead worker's note, its pid now another
    # process's, vouches for nothing).
    noted = _noted()
    mine = []
    for worker in workers:
        started = noted.get((int(worker.pid or 0), worker.name))
        born = worker.birth_date.timestamp() if worker.birth_date else None
        if started is not None and born is not None and born >= started - 1:
            mine.append(worker)
    if not mine:
        return Check(False, f"no live worker of host {host} on queue {queue!r}")
    names = ", ".join(f"{w.name} ({w.get_state()})" for w in mine)
    return Check(True, f"queue {queue!r}: {names}")
