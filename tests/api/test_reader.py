"""gaitlab.app.reader.RunReader gives what the API's GET routes give, without HTTP."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from gaitlab.app.reader import RunMissing, RunReader
from tests.api.seed import Seeder


def test_the_reader_returns_the_apis_json(client: TestClient, seeder: Seeder) -> None:
    run_id = seeder.finished_run(generations=3)
    reader = RunReader(seeder.sessions)
    assert reader.run(run_id) == client.get(f"/runs/{run_id}").json()
    assert reader.generations(run_id) == client.get(f"/runs/{run_id}/generations").json()["items"]
    assert reader.trajectory(run_id) == client.get(f"/runs/{run_id}/champion/trajectory").json()


def test_a_missing_run_and_a_run_without_champion(seeder: Seeder) -> None:
    reader = RunReader(seeder.sessions)
    with pytest.raises(RunMissing):
        reader.run(999)
    run_id = seeder.run()
    assert reader.trajectory(run_id) is None
    assert reader.generations(run_id) == []


def test_the_reads_return_none_when_there_is_nothing_to_read(seeder: Seeder) -> None:
    from api.reads import read_run, read_trajectory
    from db.engine import read_session

    queued = seeder.run()
    with read_session(seeder.sessions) as session:
        assert read_run(session=session, run_id=999) is None
        assert read_trajectory(session=session, run_id=999) is None
        assert read_trajectory(session=session, run_id=queued) is None  # no champion yet
        detail = read_run(session=session, run_id=queued)
        assert detail is not None and detail.id == queued
