"""PostgreSQL stopped under a running `gaitlab serve`: every database-backed endpoint answers
503 problem+json with Retry-After, on the same kept-alive connection, and 200 again once
the cluster is back (a throwaway cluster of tests.db.pgcluster, stopped and started)."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from api.exceptions import DATABASE_RETRY_AFTER
from db.engine import make_engine, make_sessionmaker
from db.migrate import upgrade
from tests.api.seed import Seeder
from tests.db.pgcluster import PgCluster, pg_binary, pg_cluster
from tests.scheduler.fleet import GAITLAB, env_for, free_port, healthy, process, wait_for

pytestmark = [pytest.mark.postgres, pytest.mark.slow]  # a cluster and a server process


@pytest.fixture
def cluster() -> Iterator[PgCluster]:
    if pg_binary("initdb") is None or pg_binary("pg_ctl") is None:
        pytest.skip("PostgreSQL's initdb and pg_ctl are not installed")
    with pg_cluster() as started:
        yield started


def _local_port(response: httpx.Response) -> int:
    """The client's end of the TCP connection the response came on."""
    stream = response.extensions["network_stream"]
    return int(stream.get_extra_info("client_addr")[1])


def _unavailable(response: httpx.Response) -> None:
    assert response.status_code == 503, response.text
    assert response.headers["content-type"] == "application/problem+json"
    assert response.headers["retry-after"] == str(DATABASE_RETRY_AFTER)
    assert "close" not in response.headers.get("connection", "").lower()
    body = response.json()
    assert body["status"] == 503 and body["title"] == "Service Unavailable"
    assert body["instance"] == response.request.url.path
    assert "database" in body["detail"]


def test_the_api_answers_503_on_a_kept_alive_connection_while_postgres_is_stopped(
    cluster: PgCluster, tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    url = cluster.create_database(f"api_{uuid.uuid4().hex[:8]}")
    upgrade(url)
    engine = make_engine(url)
    run_id = Seeder(make_sessionmaker(engine)).finished_run()
    engine.dispose()
    port = free_port()
    api = f"http://127.0.0.1:{port}"
    serve = [GAITLAB, "serve", "--port", str(port), "--log-level", "warning"]
    log = tmp_path / "serve.log"
    with (
        process(serve, env_for(gaitlab_env, DATABASE_URL=url), log) as server,
        httpx.Client(base_url=api, timeout=30) as client,
    ):
        wait_for(lambda: healthy(api) or server.poll() is not None, 180, "the API to start")
        assert server.poll() is None, log.read_text()
        before = client.get(f"/runs/{run_id}")
        assert before.status_code == 200, before.text
        connection = _local_port(before)

        cluster.stop()
        answers = [
            client.get(f"/runs/{run_id}"),
            client.get("/runs"),
            client.get(f"/runs/{run_id}/generations"),
            client.post("/runs", json={"preset": "demo"}),
            client.get(f"/runs/{run_id}/champion"),
        ]
        for answer in answers:
            _unavailable(answer)
        assert client.get("/healthz").status_code == 503  # the probe says the same
        assert {_local_port(a) for a in answers} == {connection}  # never dropped

        cluster.start()
        after = client.get(f"/runs/{run_id}")
        assert after.status_code == 200, after.text
        assert after.json() == before.json()
        assert _local_port(after) == connection
    told = log.read_text()
    assert "Traceback" not in told, told
    assert "database unreachable on GET /runs" in told, told
