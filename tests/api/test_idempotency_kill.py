"""Retried submissions across a crashed API: a real `gaitlab serve`, SIGKILLed while a
POST /runs is in flight, restarted on the same database, and the request sent again with
its Idempotency-Key: exactly one run per submission is stored.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager
from pathlib import Path

import pytest
from sqlalchemy import func, select

from db.engine import make_engine, make_sessionmaker, read_session
from db.models import Run
from gaitlab.app.client import GaitlabClient
from tests.scheduler.fleet import GAITLAB, env_for, free_port, healthy, process, wait_for

pytestmark = pytest.mark.slow  # real servers, killed and restarted

BODY = {"preset": "demo", "overrides": {"generations": 2}, "name": "retried"}


class Api:
    """`gaitlab serve` on a fixed port, which can be killed and started again."""

    def __init__(self, env: dict[str, str], logs: Path) -> None:
        self.env = env
        self.logs = logs
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.starts = 0
        self._proc: subprocess.Popen[bytes] | None = None
        self._context: AbstractContextManager[subprocess.Popen[bytes]] | None = None

    def start(self) -> None:
        self.starts += 1
        args = [GAITLAB, "serve", "--port", str(self.port), "--log-level", "warning"]
        self._context = process(args, self.env, self.logs / f"serve-{self.starts}.log")
        proc = self._proc = self._context.__enter__()
        wait_for(lambda: healthy(self.url) or proc.poll() is not None, 60, "the API to start")
        assert proc.poll() is None, (self.logs / f"serve-{self.starts}.log").read_text()

    def kill(self) -> None:
        assert self._proc is not None and self._context is not None
        self._proc.send_signal(signal.SIGKILL)
        self._proc.wait(timeout=10)
        self._context.__exit__(None, None, None)
        self._proc = self._context = None

    def stop(self) -> None:
        if self._context is not None:
            self._context.__exit__(None, None, None)
            self._proc = self._context = None


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def database(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    if request.param == "sqlite":
        return f"sqlite:///{(tmp_path / 'kill.db').as_posix()}"
    return str(request.getfixturevalue("postgres_url"))


@pytest.fixture
def api(tmp_path: Path, gaitlab_env: dict[str, str], database: str) -> Iterator[Api]:
    server = Api(env_for(gaitlab_env, DATABASE_URL=database), tmp_path)
    server.start()
    yield server
    server.stop()


@pytest.fixture
def runs_stored(database: str) -> Iterator[Callable[..., int]]:
    engine = make_engine(database)
    sessions = make_sessionmaker(engine)

    def count(key: str | None = None) -> int:
        stmt = select(func.count()).select_from(Run)
        if key is not None:
            stmt = stmt.where(Run.idempotency_key == key)
        with read_session(sessions) as session:
            return int(session.scalar(stmt) or 0)

    yield count
    engine.dispose()


def _request(port: int, key: str, body: bytes, *, send: int | None = None) -> socket.socket:
    """A raw POST /runs, of which only `send` body bytes go out (all by default)."""
    head = (
        f"POST /runs HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(body)}\r\nIdempotency-Key: {key}\r\n\r\n"
    ).encode()
    sock = socket.create_connection(("127.0.0.1", port), timeout=10)
    sock.sendall(head + body[: len(body) if send is None else send])
    return sock


def test_killed_before_answering_then_retried_stores_one_run(
    api: Api, runs_stored: Callable[..., int]
) -> None:
    body = json.dumps(BODY).encode()
    with GaitlabClient(api.url) as client:
        # Killed while the request is still arriving: nothing was stored.
        early = str(uuid.uuid4())
        sock = _request(api.port, early, body, send=len(body) // 2)
        time.sleep(0.3)
        api.kill()
        sock.close()
        assert runs_stored(early) == 0
        api.start()
        first = client.submit("demo", {"generations": 2}, name="retried", idempotency_key=early)
        assert runs_stored(early) == 1

        # Killed after the run was committed, before its answer was read: the retry
        # finds that run instead of making a second one.
        late = str(uuid.uuid4())
        sock = _request(api.port, late, body)
        wait_for(lambda: runs_stored(late) == 1, 30, "the run to be committed", every=0.01)
        api.kill()
        sock.close()
        api.start()
        response = client.request(
            "POST", "/runs", ok=(200,), json=BODY, headers={"Idempotency-Key": late}
        )
        assert response.headers["idempotent-replayed"] == "true"
        assert runs_stored(late) == 1
        assert response.json()["id"] != first["id"]
    assert runs_stored() == 2


def test_a_burst_of_submissions_across_a_crash_stores_each_once(
    api: Api, runs_stored: Callable[..., int]
) -> None:
    """The issue's case: concurrent submissions, the API SIGKILLed in the middle; each
    client retries on its own (GaitlabClient.submit) until a restarted API answers."""
    results: dict[int, int] = {}
    errors: list[BaseException] = []
    answered = threading.Semaphore(0)

    def submitter(index: int) -> None:
        try:
            with GaitlabClient(api.url, timeout=30) as client:
                run = client.submit("demo", name=f"burst {index}", attempts=12, backoff=0.25)
            results[index] = int(run["id"])
        except BaseException as error:  # noqa: BLE001 - reported by the main thread
            errors.append(error)
        finally:
            answered.release()

    threads = [threading.Thread(target=submitter, args=(i,)) for i in range(12)]
    for index, thread in enumerate(threads):
        thread.start()
        time.sleep(0.02)
        if index == 3:  # a few sent, one answered: the crash; the rest meet a dead port
            assert answered.acquire(timeout=60)
            api.kill()
    time.sleep(0.5)
    api.start()
    for thread in threads:
        thread.join(120)
    assert not errors, errors
    assert sorted(results) == list(range(12))
    assert len(set(results.values())) == 12
    assert runs_stored() == 12
