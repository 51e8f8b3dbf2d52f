"""Health checks of each service role, for `gaitlab health` and container HEALTHCHECKs.

The probes themselves are shared with the API's /healthz: the database's in db.health,
Redis's and the worker's in dispatch.health. Here they are named after what they probed.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

from core.settings import Settings
from dispatch.health import TIMEOUT, Check, check_redis, check_worker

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


def redacted(url: str) -> str:
    """The URL with its password, if any, replaced by ***."""
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    if parts.password is None:
        return url
    netloc = parts.netloc.replace(f":{parts.password}@", ":***@", 1)
    return parts._replace(netloc=netloc).geturl()


def check_api(host: str, port: int) -> Check:
    import httpx

    netloc = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
    url = f"http://{netloc}/healthz"
    try:
        response = httpx.get(url, timeout=TIMEOUT)
    except httpx.HTTPError as error:
        return Check(False, f"{url}: {Check.failed(error).detail}")
    detail = f"{url}: {response.status_code} {response.text[:300]}"
    return Check(response.status_code == 200, detail)


def _named(what: str, url: str, check: Check) -> Check:
    """The shared probe's finding, prefixed with what it probed (password hidden)."""
    if check.ok:
        return Check(True, f"{what} {redacted(url)} answers")
    return Check(False, f"{what} {redacted(url)}: {check.detail}")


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
        from db.health import check_database_at

        checks = [_named("database", settings.database, check_database_at(settings.database))]
        if settings.redis_url:
            checks.append(_named("redis", settings.redis_url, check_redis(settings.redis_url)))
        return checks
    if role == "worker":
        if not settings.redis_url:
            return [Check(False, "REDIS_URL is not set: a worker needs it")]
        redis = _named("redis", settings.redis_url, check_redis(settings.redis_url))
        if not redis.ok:
            return [redis]
        return [check_worker(settings.redis_url, settings.queue)]
    raise ValueError(f"unknown role {role!r}: use one of {', '.join(ROLES)}")
