"""Probes of Redis and of this host's RQ worker, shared by /healthz and `gaitlab health`."""

from __future__ import annotations

import socket

from core.health import TIMEOUT, Check

__all__ = ["TIMEOUT", "Check", "check_redis", "check_worker"]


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


def check_worker(url: str, queue: str, *, timeout: float = TIMEOUT) -> Check:
    """An RQ worker of this host, still alive, listens on `queue` (Redis must answer)."""
    import psutil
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
    # A worker killed outright stays registered until its key expires (RQ's worker TTL),
    # so a registration only counts while its process is alive here.
    mine = [w for w in workers if w.hostname == host and w.pid and psutil.pid_exists(w.pid)]
    if not mine:
        return Check(False, f"no live worker of host {host} on queue {queue!r}")
    names = ", ".join(f"{w.name} ({w.get_state()})" for w in mine)
    return Check(True, f"queue {queue!r}: {names}")
