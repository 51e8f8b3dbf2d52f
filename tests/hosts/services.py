"""Servers on the partition tests' hosts: Redis, a throwaway PostgreSQL cluster, and the
processes of gaitlab (workers, a coordinator) with the environment each needs there."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tests.hosts.netns import Host
from tests.servers import postgres_bin

__all__ = [
    "PG_USER",
    "PYTHON",
    "ROOT",
    "base_env",
    "create_database",
    "python_on",
    "start_postgres",
    "start_redis",
    "wait_until",
]

ROOT = Path(__file__).resolve().parents[2]
PYTHON = str(ROOT / ".venv" / "bin" / "python")
PG_USER = "nobody"  # initdb refuses root


def wait_until(condition: Callable[[], Any], timeout: float, what: str) -> Any:
    """Poll `condition` until it is truthy; fail naming `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def python_on(host: Host, env: dict[str, str], *args: str, timeout: float = 120) -> Any:
    """`python -m tests.hosts.probe ARGS` on `host`: its JSON answer."""
    out = host.run([PYTHON, "-m", "tests.hosts.probe", *args], env=env, cwd=ROOT, timeout=timeout)
    return json.loads(out.strip().splitlines()[-1])


def start_redis(host: Host, folder: Path) -> str:
    """redis-server on `host`'s address, keeping nothing on disk; its URL."""
    host.popen(
        [
            "redis-server",
            "--bind",
            host.address,
            "--port",
            "6379",
            "--save",
            "",
            "--appendonly",
            "no",
            "--protected-mode",
            "no",
            "--dir",
            str(folder),
        ],
        env=os.environ,
        log=folder / "redis.log",
    )
    url = f"redis://{host.address}:6379/0"
    check = [PYTHON, "-c", f"import redis; redis.Redis.from_url({url!r}).ping()"]
    wait_until(
        lambda: subprocess.run(host.command(check), capture_output=True).returncode == 0,
        30,
        "redis-server on its host",
    )
    return url


def start_postgres(host: Host, log: Path) -> tuple[str, Path]:
    """A new PostgreSQL cluster listening on `host`'s address only, run as an unprivileged
    user from a folder of its own; its database URL, and the folder to remove at the end."""
    bin_dir = postgres_bin()
    folder = Path(tempfile.mkdtemp(prefix="gaitlab-hosts-pg-"))
    folder.chmod(0o755)
    data = folder / "data"
    data.mkdir()
    shutil.chown(data, PG_USER)
    subprocess.run(
        [
            "runuser",
            "-u",
            PG_USER,
            "--",
            str(bin_dir / "initdb"),
            "-D",
            str(data),
            "-A",
            "trust",
            "-U",
            "gaitlab",
            "--no-sync",
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    with open(data / "postgresql.conf", "a") as conf:
        conf.write(
            f"listen_addresses = '{host.address}'\nunix_socket_directories = '{data}'\n"
            "fsync = off\nsynchronous_commit = off\nfull_page_writes = off\n"
        )
    with open(data / "pg_hba.conf", "a") as hba:
        hba.write("host all all 10.213.0.0/16 trust\n")
    host.popen([str(bin_dir / "postgres"), "-D", str(data)], env=os.environ, log=log, user=PG_USER)
    ready = host.command([str(bin_dir / "pg_isready"), "-h", host.address, "-U", "gaitlab"])
    wait_until(lambda: subprocess.run(ready, capture_output=True).returncode == 0, 60, "postgres")
    return f"postgresql://gaitlab@{host.address}:5432/postgres", folder


def create_database(host: Host, server_url: str, name: str) -> str:
    """A new empty database `name` on the cluster at `server_url` (on `host`); its URL."""
    psql = [str(postgres_bin() / "psql"), "-h", host.address, "-U", "gaitlab", "-d", "postgres"]
    create = host.command([*psql, "-c", f'CREATE DATABASE "{name}"'])
    subprocess.run(create, check=True, capture_output=True, timeout=60)
    return server_url.rsplit("/", 1)[0] + f"/{name}"


def base_env(**extra: str) -> dict[str, str]:
    """The environment of a gaitlab process on a host: this checkout on PYTHONPATH (the
    gated job lives in tests/), nothing of the machine's own gaitlab settings."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("GAITLAB_", "DATABASE_"))}
    env.pop("REDIS_URL", None)
    env.update({"PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1", "PATH": os.environ["PATH"]})
    env.update(extra)
    return env
