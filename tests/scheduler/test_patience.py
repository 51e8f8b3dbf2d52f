"""scheduler.patience: a store call waits out an unreachable database, logged once each way;
any other error passes at once; a stopping coordinator gives up the wait."""

from __future__ import annotations

import logging
import sqlite3
from typing import Any

import psycopg
import pytest
from sqlalchemy import exc

from core.outages import Backoff
from scheduler.exceptions import DatabaseUnreachable
from scheduler.patience import PatientStore


def _down() -> exc.OperationalError:
    return exc.OperationalError("UPDATE runs", {}, psycopg.OperationalError("connection refused"))


class Flaky:
    """A store whose renew fails with `errors` in turn, then answers True."""

    def __init__(self, *errors: BaseException) -> None:
        self.errors = list(errors)
        self.calls = 0

    def renew(self, **_: Any) -> bool:
        self.calls += 1
        if self.errors:
            raise self.errors.pop(0)
        return True


def _patient(inner: Flaky, **extra: Any) -> tuple[PatientStore, list[float]]:
    waits: list[float] = []
    store = PatientStore(
        inner,  # type: ignore[arg-type]
        backoff=Backoff(0.5, 2.0),
        sleep=waits.append,
        **extra,
    )
    return store, waits


def test_a_call_waits_out_the_outage_told_once_each_way(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger="gaitlab.scheduler")
    locked = exc.OperationalError("BEGIN", {}, sqlite3.OperationalError("database is locked"))
    inner = Flaky(*[_down() for _ in range(5)], locked)
    store, waits = _patient(inner)
    assert store.renew(run_id=1, owner="me", lease_seconds=5) is True
    assert inner.calls == 7 and waits == [0.5, 1.0, 2.0, 2.0, 2.0, 2.0]
    told = [r.getMessage() for r in caplog.records if r.name == "gaitlab.scheduler"]
    assert len(told) == 2, told
    assert told[0].startswith("database unreachable (") and "waits" in told[0]
    assert told[1].startswith("database answers again after")
    # The next outage starts its backoff afresh.
    inner.errors = [_down()]
    assert store.renew(run_id=1, owner="me", lease_seconds=5) and waits[-1] == 0.5


@pytest.mark.parametrize(
    "error",
    [
        exc.OperationalError("SELECT", {}, sqlite3.OperationalError("no such table: runs")),
        exc.IntegrityError("INSERT", {}, sqlite3.IntegrityError("UNIQUE constraint failed")),
        ValueError("a bug"),
    ],
    ids=["bad-sql", "integrity", "bug"],
)
def test_other_errors_pass_at_once(error: BaseException) -> None:
    store, waits = _patient(Flaky(error))
    with pytest.raises(type(error)):
        store.renew(run_id=1, owner="me", lease_seconds=5)
    assert waits == []


def test_a_stopping_coordinator_gives_up_the_wait() -> None:
    store, waits = _patient(Flaky(_down(), _down()), stopping=lambda: True)
    with pytest.raises(DatabaseUnreachable, match="connection refused"):
        store.renew(run_id=1, owner="me", lease_seconds=5)
    assert waits == []


def test_every_call_of_the_store_protocol_waits_out_an_outage() -> None:
    """PatientStore passes each RunStore call through, with the protocol's signature: a
    call added to the protocol and not here would skip the patience."""
    import inspect

    from scheduler.store import RunStore

    calls = [n for n, v in vars(RunStore).items() if callable(v) and not n.startswith("_")]
    assert calls
    for name in calls:
        ours = getattr(PatientStore, name, None)
        assert ours is not None, name
        assert inspect.signature(ours) == inspect.signature(getattr(RunStore, name)), name
