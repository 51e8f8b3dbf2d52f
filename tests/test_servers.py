"""tests/servers.py: throwaway Redis and PostgreSQL servers start, answer, and leave
nothing behind when stopped; the session uses the configured ones when set."""

from __future__ import annotations

import os
from pathlib import Path

import psutil
import pytest

from tests.servers import (
    POSTGRES_ENV,
    REDIS_ENV,
    PostgresCluster,
    RedisServer,
    SessionServers,
    alive,
    postgres_answers,
    redis_answers,
)

DEAD_REDIS = "redis://127.0.0.1:1/0"  # port 1: nothing listens
DEAD_POSTGRES = "postgresql+psycopg://postgres@127.0.0.1:1/postgres"


def _running_in(folder: Path) -> list[psutil.Process]:
    """Processes working in `folder` or naming it (a server, a backend, a pg_ctl)."""
    found = []
    for proc in psutil.process_iter(["cmdline", "cwd"]):
        words = [proc.info["cwd"] or "", *(proc.info["cmdline"] or [])]
        if any(word.startswith(str(folder)) or str(folder) in word for word in words):
            found.append(proc)
    return found


def test_a_throwaway_pair_answers_and_leaves_no_process_and_no_folder() -> None:
    redis = RedisServer().start()
    try:
        cluster = PostgresCluster().start()
    except BaseException:
        redis.stop()
        raise
    try:
        assert redis_answers(redis.url) and postgres_answers(cluster.url)
        assert redis.folder.is_dir() and (cluster.data / "PG_VERSION").is_file()
        assert _running_in(redis.folder) and _running_in(cluster.folder)
        if os.geteuid() == 0:  # initdb and postgres refuse root
            assert psutil.Process(cluster.pid).username() == "nobody"
    finally:
        redis.stop()
        cluster.stop()
    assert redis.pid is not None and cluster.pid is not None
    assert not alive(redis.pid) and not alive(cluster.pid)
    assert not redis.folder.exists() and not cluster.folder.exists()
    assert not _running_in(redis.folder) and not _running_in(cluster.folder)
    assert not redis_answers(redis.url) and not postgres_answers(cluster.url)


def test_the_session_starts_its_own_where_nothing_answers_and_stops_them(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv(REDIS_ENV, raising=False)
    monkeypatch.delenv(POSTGRES_ENV, raising=False)
    session = SessionServers(redis_default=DEAD_REDIS, postgres_default=DEAD_POSTGRES)
    try:
        redis_url, postgres_url = session.redis_url(), session.postgres_url()
        assert redis_url != DEAD_REDIS and postgres_url != DEAD_POSTGRES
        assert redis_answers(redis_url) and postgres_answers(postgres_url)
        # exported for the session: subprocesses, and later asks, get the same servers
        assert os.environ[REDIS_ENV] == redis_url and os.environ[POSTGRES_ENV] == postgres_url
        assert (session.redis_url(), session.postgres_url()) == (redis_url, postgres_url)
        servers = list(session.started)
        assert len(servers) == 2
    finally:
        session.close()
    assert REDIS_ENV not in os.environ and POSTGRES_ENV not in os.environ
    for server in servers:
        assert not server.folder.exists() and not _running_in(server.folder)
    assert not redis_answers(redis_url) and not postgres_answers(postgres_url)


def test_the_session_uses_the_configured_servers_and_starts_none(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(REDIS_ENV, DEAD_REDIS)
    monkeypatch.setenv(POSTGRES_ENV, DEAD_POSTGRES)
    session = SessionServers()
    assert (session.redis_url(), session.postgres_url()) == (DEAD_REDIS, DEAD_POSTGRES)
    assert session.started == []
    session.close()
    assert os.environ[REDIS_ENV] == DEAD_REDIS  # not its own to take back


def test_the_session_s_servers_answer(redis_url: str, postgres_admin_url: str) -> None:
    assert redis_answers(redis_url) and postgres_answers(postgres_admin_url)
