"""`gaitlab health`, the containers' healthcheck: it fails, with its reason, for each way a
service can be unwell, and never creates what it probes."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.scheduler.fleet import GAITLAB, wait_for, worker_fleet

pytestmark = pytest.mark.slow  # real service processes


def _health(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    cwd = Path(env["GAITLAB_HOME"]).parent  # the test's tmp folder: no .env there
    return subprocess.run(
        [GAITLAB, "health", *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=60
    )


def test_a_coordinator_without_its_database_is_unhealthy_and_nothing_is_created(
    tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    done = _health(gaitlab_env, "--role", "scheduler")
    assert done.returncode == 1 and "no such file" in done.stdout, done.stdout + done.stderr
    assert not (tmp_path / "home").exists()
    env = {**gaitlab_env, "DATABASE_URL": "postgresql://gaitlab:s3cret@127.0.0.1:1/gaitlab"}
    done = _health(env, "--role", "scheduler")
    assert done.returncode == 1 and "OperationalError" in done.stdout
    assert "s3cret" not in done.stdout and "gaitlab:***@" in done.stdout


@pytest.mark.redis
def test_a_coordinator_is_healthy_while_its_database_and_redis_answer(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str
) -> None:
    from db.migrate import upgrade

    url = f"sqlite:///{(tmp_path / 'runs.db').as_posix()}"
    upgrade(url)
    env = {**gaitlab_env, "DATABASE_URL": url, "REDIS_URL": redis_url}
    done = _health(env, "--role", "scheduler")
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"database {url} answers" in done.stdout and f"redis {redis_url} answers" in done.stdout
    dead = {**env, "REDIS_URL": "redis://:pw@127.0.0.1:1/0"}
    done = _health(dead, "--role", "scheduler")
    assert (
        done.returncode == 1 and "redis redis://:***@127.0.0.1:1/0: ConnectionError" in done.stdout
    )


def test_an_api_that_does_not_answer_is_unhealthy(gaitlab_env: dict[str, str]) -> None:
    done = _health(gaitlab_env, "--role", "api", "--port", "1")
    assert done.returncode == 1 and "ConnectError" in done.stdout, done.stdout


def test_an_unknown_role_is_a_usage_error(gaitlab_env: dict[str, str]) -> None:
    done = _health(gaitlab_env, "--role", "db")
    assert done.returncode == 2 and "unknown role 'db'" in done.stderr


@pytest.mark.redis
def test_a_worker_is_healthy_while_its_process_lives_not_while_redis_remembers_it(
    tmp_path: Path, gaitlab_env: dict[str, str], redis_url: str, queue_name: str
) -> None:
    from redis import Redis
    from rq import Queue, Worker

    env = {**gaitlab_env, "REDIS_URL": redis_url, "GAITLAB_QUEUE": queue_name}
    done = _health(env, "--role", "worker")
    assert done.returncode == 1 and "no live worker" in done.stdout, done.stdout
    assert _health({**env, "REDIS_URL": "redis://127.0.0.1:1/0"}, "--role", "worker").returncode
    queue = Queue(queue_name, connection=Redis.from_url(redis_url))
    with worker_fleet(env, tmp_path, 1) as fleet:
        wait_for(lambda: Worker.all(queue=queue), 60, "the worker to register")
        done = _health(env, "--role", "worker")
        assert done.returncode == 0, done.stdout + done.stderr
        fleet.kill(fleet.procs[0])
        assert Worker.all(queue=queue)  # RQ keeps a dead worker's key until its TTL ends
        done = _health(env, "--role", "worker")
        assert done.returncode == 1 and "no live worker" in done.stdout
    for worker in Worker.all(queue=queue):
        worker.register_death()
