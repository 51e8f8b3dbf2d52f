"""The fleet across hosts: links that break for 30 s, a slow link, and the same run.

Four hosts on one machine, each a network namespace with its own address on a private
subnet (tests/hosts/netns.py): `core` runs PostgreSQL, the API and the coordinator,
`redis` runs Redis, `w1` and `w2` run one `gaitlab worker` each, and every process
reaches Redis and the database by those addresses, never by loopback. Each fault strikes
while both workers hold a batch (their jobs wait at a gate file until the fault is in
place); every run must end as the undisturbed run of the same seed does (the same
generations, champion and evaluations), with no process left hanging on a dead socket.
"""

from __future__ import annotations

import json
import shutil
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from dispatch.backends import LocalDispatcher
from tests.hosts import netns
from tests.hosts.services import (
    PYTHON,
    ROOT,
    base_env,
    create_database,
    python_on,
    start_postgres,
    start_redis,
    wait_until,
)
from tests.scheduler.fleet import GAITLAB, GATE_ENV, held_at_gate, tiny_config
from tests.scheduler.runs import create_run, drive, make_settings, outcome

pytestmark = [pytest.mark.slow, pytest.mark.hosts]

CUT = 30.0  # s a link stays down: longer than every socket timeout of the fleet
DELAY = 0.03  # s each way on the slow link
SEED = 3


@pytest.fixture(scope="module")
def network(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    reason = netns.available()
    if reason is not None:
        print(f"SKIPPED the partition tests: {reason}")
        pytest.skip(reason)
    folder = tmp_path_factory.mktemp("hosts")
    net = netns.Network(["core", "redis", "w1", "w2"])
    pg_folder = None
    try:
        redis_url = start_redis(net["redis"], folder)
        server_url, pg_folder = start_postgres(net["core"], folder / "postgres.log")
        database_url = create_database(net["core"], server_url, "gaitlab")
        env = base_env(DATABASE_URL=database_url, GAITLAB_HOME=str(folder / "home"))
        net["core"].run([GAITLAB, "db", "upgrade"], env=env, cwd=ROOT)
        api = f"http://{net['core'].address}:8000"
        net["core"].popen(
            [GAITLAB, "serve", "--host", net["core"].address, "--port", "8000"],
            env=env,
            log=folder / "api.log",
            cwd=ROOT,
        )
        healthz = [PYTHON, "-c", f"import httpx; httpx.get('{api}/healthz').raise_for_status()"]
        wait_until(lambda: _succeeds(net["w1"], healthz, env), 60, "the API, seen from w1")
        yield {"net": net, "redis": redis_url, "server": server_url, "env": env, "dir": folder}
    finally:
        net.close()
        if pg_folder is not None:
            shutil.rmtree(pg_folder, ignore_errors=True)


def _succeeds(host: netns.Host, argv: list[str], env: dict[str, str]) -> bool:
    try:
        host.run(argv, env=env, cwd=ROOT, timeout=30)
    except AssertionError:
        return False
    return True


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The undisturbed run of the seed, on the local backend, as JSON reads it back."""
    tmp = tmp_path_factory.mktemp("reference")
    url = f"sqlite:///{tmp / 'reference.db'}"
    run_id = create_run(url, tiny_config(SEED))
    assert drive(url, run_id, LocalDispatcher(2), make_settings(tmp)) == "finished"
    return json.loads(json.dumps(outcome(url, run_id), default=str))


class Fleet:
    """One test's queue, workers on w1 and w2, and runs driven from `core`."""

    def __init__(self, network: dict[str, Any], tmp: Path, redis_for_workers: str) -> None:
        self.net: netns.Network = network["net"]
        self.tmp = tmp
        self.gate = tmp / "gate"
        self.queue = f"gaitlab-hosts-{uuid.uuid4().hex[:8]}"
        # A database of its own: the same seed in a database that ran it is all cache hits.
        core = self.net["core"]
        database = create_database(core, network["server"], self.queue.replace("-", "_"))
        core.run([GAITLAB, "db", "upgrade"], env={**network["env"], "DATABASE_URL": database})
        self.env = {
            **network["env"],
            "DATABASE_URL": database,
            "REDIS_URL": network["redis"],
            "GAITLAB_QUEUE": self.queue,
            GATE_ENV: str(self.gate),
        }
        worker_env = {**self.env, "REDIS_URL": redis_for_workers}
        self.workers = {
            name: self.net[name].popen(
                [GAITLAB, "worker", "--name", f"{name}-{self.queue}"],
                env=worker_env,
                log=tmp / f"{name}.log",
                cwd=ROOT,
            )
            for name in ("w1", "w2")
        }
        wait_until(lambda: len(self.workers_seen()) == 2, 120, "both workers registered")

    def workers_seen(self) -> dict[str, Any]:
        return dict(python_on(self.net["core"], self.env, "workers"))

    def start_run(self, seed: int = SEED) -> tuple[int, Any]:
        config = self.tmp / f"config-{seed}.json"
        config.write_text(tiny_config(seed).model_dump_json())
        run_id = int(python_on(self.net["core"], self.env, "create", str(config))["run_id"])
        coordinator = self.net["core"].popen(
            [PYTHON, "-m", "tests.hosts.probe", "drive", str(run_id), "--home", str(self.tmp)],
            env=self.env,
            log=self.tmp / f"coordinator-{run_id}.log",
            cwd=ROOT,
        )
        return run_id, coordinator

    def finish(self, run_id: int, coordinator: Any, timeout: float = 300) -> dict[str, Any]:
        try:
            coordinator.wait(timeout=timeout)
        except Exception as exc:  # noqa: BLE001 - say where it hung
            log = (self.tmp / f"coordinator-{run_id}.log").read_text(errors="replace")
            raise AssertionError(f"the coordinator did not finish: {log[-3000:]}") from exc
        assert coordinator.returncode == 0, (self.tmp / f"coordinator-{run_id}.log").read_text()
        return dict(python_on(self.net["core"], self.env, "outcome", str(run_id)))


def _same_run(result: dict[str, Any], reference: dict[str, Any]) -> None:
    assert result["status"] == "finished", result["reason"]
    for key in ("stats", "champion", "evaluations", "generation"):
        assert result[key] == reference[key], key
    assert result["not_done"] == 0


def _fault(fleet: Fleet, reference: dict[str, Any], cut: str) -> None:
    """Both horses at the gate, `cut`'s link down, the gate opened; 30 s later the link is
    back, and the run ends as the undisturbed one."""
    fleet.gate.touch()
    run_id, coordinator = fleet.start_run()
    wait_until(lambda: len(held_at_gate(fleet.gate)) == 2, 120, "both horses at the gate")
    fleet.net.cut(cut)
    fleet.gate.unlink()
    time.sleep(CUT)  # the fault itself
    fleet.net.mend(cut)
    _same_run(fleet.finish(run_id, coordinator), reference)
    for name, proc in fleet.workers.items():
        assert proc.poll() is None, f"{name} exited: {(fleet.tmp / f'{name}.log').read_text()}"


@pytest.fixture
def fleet(network: dict[str, Any], tmp_path: Path) -> Iterator[Fleet]:
    fleet = Fleet(network, tmp_path, network["redis"])
    try:
        yield fleet
    finally:
        for proc in fleet.workers.values():
            netns._stop(proc)


def test_a_worker_cut_off_mid_batch_comes_back_and_takes_jobs_again(
    fleet: Fleet, reference: dict[str, Any]
) -> None:
    """w1's result of its batch is late by the cut: the coordinator backs it up on w2 and
    uses one of the two results (or neither); w1 then works for the next run."""
    _fault(fleet, reference, "w1")
    done_before = fleet.workers_seen()[f"w1-{fleet.queue}"]["done"]
    run_id, coordinator = fleet.start_run(seed=SEED + 1)
    assert fleet.finish(run_id, coordinator)["status"] == "finished"
    assert fleet.workers_seen()[f"w1-{fleet.queue}"]["done"] > done_before


def test_the_coordinators_host_cut_from_redis(fleet: Fleet, reference: dict[str, Any]) -> None:
    _fault(fleet, reference, "core")


def test_the_redis_host_cut_from_everyone(fleet: Fleet, reference: dict[str, Any]) -> None:
    _fault(fleet, reference, "redis")


def test_workers_behind_a_slow_link(
    network: dict[str, Any], tmp_path: Path, reference: dict[str, Any]
) -> None:
    """The workers reach Redis through a proxy that delays every byte by 30 ms each way."""
    redis_host = network["net"]["redis"]
    redis_host.popen(
        [
            PYTHON,
            "-m",
            "tests.hosts.delay",
            f"{redis_host.address}:6380",
            f"{redis_host.address}:6379",
            str(DELAY),
        ],
        env=base_env(),
        log=tmp_path / "delay.log",
        cwd=ROOT,
    )
    slow = f"redis://{redis_host.address}:6380/0"
    fleet = Fleet(network, tmp_path, slow)
    try:
        run_id, coordinator = fleet.start_run()
        _same_run(fleet.finish(run_id, coordinator), reference)
    finally:
        for proc in fleet.workers.values():
            netns._stop(proc)
    assert "delaying" in (tmp_path / "delay.log").read_text()
