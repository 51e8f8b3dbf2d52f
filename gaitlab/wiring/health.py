"""Health checks of each service role, for `gaitlab health` and container HEALTHCHECKs."""

from __future__ import annotations

import os
import socket
from collections.abc import Iterable
from dataclasses import dataclass

from core.settings import Settings

__all__ = [
    "ROLES",
    "Check",
    "check_api",
    "check_role",
    "redacted",
    "role_of",
    "running_role",
]

ROLES = ("api", "scheduler", "worker")
# The command that starts each role: `gaitlab serve`, `gaitlab scheduler`, `gaitlab worker`.
_ROLE_OF_COMMAND = {"serve": "api", "scheduler": "scheduler", "worker": "worker"}
_TIMEOUT = 3.0  # seconds; Docker's own healthcheck timeout is the outer bound


@dataclass(frozen=True)
class Check:
    """One probe: whether it passed and a line saying what was seen."""

    ok: bool
    detail: str


def redacted(url: str) -> str:
    """The URL with its password, if any, replaced by ***."""
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    if parts.password is None:
        return url
    netloc = parts.netloc.replace(f":{parts.password}@", ":***@", 1)
    return parts._replace(netloc=netloc).geturl()


def _why(error: BaseException) -> str:
    text = " ".join(str(error).split())  # one line: drivers' messages span several
    return f"{type(error).__name__}: {text[:300]}"


def check_api(host: str, port: int) -> Check:
    import httpx

    netloc = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
    url = f"http://{netloc}/healthz"
    try:
        response = httpx.get(url, timeout=_TIMEOUT)
    except httpx.HTTPError as error:
        return Check(False, f"{url}: {_why(error)}")
    detail = f"{url}: {response.status_code} {response.text[:300]}"
    return Check(response.status_code == 200, detail)


def check_database(url: str) -> Check:
    from pathlib import Path

    from sqlalchemy import text
    from sqlalchemy.engine import make_url

    from db.engine import make_engine, normalise_url

    parsed = make_url(normalise_url(url))
    file = parsed.database if parsed.get_backend_name() == "sqlite" else None
    # Connecting would create an empty SQLite file: a probe must not.
    if file and file != ":memory:" and not Path(file).exists():
        return Check(False, f"database {url}: no such file (not migrated yet?)")
    engine = make_engine(url, busy_timeout=_TIMEOUT)
    try:
        with engine.connect() as connection:
            connection.execute(text("SELECT 1"))
    except Exception as error:  # noqa: BLE001 - any failure means "not reachable"
        return Check(False, f"database {redacted(url)}: {_why(error)}")
    finally:
        engine.dispose()
    return Check(True, f"database {redacted(url)} answers")


def check_redis(url: str) -> Check:
    from redis import Redis
    from redis.exceptions import RedisError

    connection = Redis.from_url(url, socket_timeout=_TIMEOUT, socket_connect_timeout=_TIMEOUT)
    try:
        connection.ping()
    except RedisError as error:
        return Check(False, f"redis {redacted(url)}: {_why(error)}")
    finally:
        connection.close()
    return Check(True, f"redis {redacted(url)} answers")


def check_worker(url: str, queue: str) -> Check:
    """Redis answers and an RQ worker of this host, still alive, listens on `queue`."""
    import psutil
    from redis import Redis
    from redis.exceptions import RedisError
    from rq import Queue, Worker

    host = socket.gethostname()
    connection = Redis.from_url(url, socket_timeout=_TIMEOUT, socket_connect_timeout=_TIMEOUT)
    try:
        workers = Worker.all(queue=Queue(queue, connection=connection))
    except RedisError as error:
        return Check(False, f"redis {redacted(url)}: {_why(error)}")
    finally:
        connection.close()
    # A worker killed outright stays registered until its key expires (RQ's worker TTL),
    # so a registration only counts while its process is alive here.
    mine = [w for w in workers if w.hostname == host and w.pid and psutil.pid_exists(w.pid)]
    if not mine:
        return Check(False, f"no live worker of host {host} on queue {queue!r}")
    names = ", ".join(f"{w.name} ({w.get_state()})" for w in mine)
    return Check(True, f"queue {queue!r}: {names}")


def _service_args(args: list[str]) -> list[str] | None:
    """The arguments after `gaitlab` (or `python -m gaitlab.cli.main`) in a command line."""
    for i, arg in enumerate(args):
        if os.path.basename(arg) == "gaitlab":
            return args[i + 1 :]
        if arg == "-m" and args[i + 1 : i + 2] == ["gaitlab.cli"]:
            return args[i + 2 :]
    return None


def role_of(cmdlines: Iterable[list[str]]) -> tuple[str, int | None] | None:
    """The first gaitlab service among these command lines, and the port given to
    `gaitlab serve --port`, if any."""
    for cmdline in cmdlines:
        rest = _service_args(cmdline)
        role = _ROLE_OF_COMMAND.get(rest[0]) if rest else None
        if rest is None or role is None:
            continue
        port = None
        if "--port" in rest[:-1] and rest[rest.index("--port") + 1].isdigit():
            port = int(rest[rest.index("--port") + 1])
        return role, port
    return None


def running_role() -> tuple[str, int | None] | None:
    """The gaitlab service running on this host (in a container: the only one)."""
    import psutil

    me = os.getpid()
    return role_of(
        proc.info["cmdline"] or []
        for proc in psutil.process_iter(["pid", "cmdline"])
        if proc.info["pid"] != me
    )


def check_role(role: str, settings: Settings, *, host: str, port: int) -> list[Check]:
    """What a healthy process of `role` needs: the API answers /healthz; the coordinator's
    database (and Redis, if set) answer; a worker of this host is registered on the queue."""
    if role == "api":
        return [check_api(host, port)]
    if role == "scheduler":
        checks = [check_database(settings.database)]
        if settings.redis_url:
            checks.append(check_redis(settings.redis_url))
        return checks
    if role == "worker":
        if not settings.redis_url:
            return [Check(False, "REDIS_URL is not set: a worker needs it")]
        return [check_worker(settings.redis_url, settings.queue)]
    raise ValueError(f"unknown role {role!r}: use one of {', '.join(ROLES)}")
