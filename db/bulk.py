"""The coordinator's statements per evaluation at the driver: one executemany each.

Every poll inserts dozens of evaluation rows with their results and caches them; through
SQLAlchemy's compiled statements each row's parameters are built and type-processed in
Python (tens of microseconds a row, more than everything else the coordinator does for an
evaluation). Here the SQL text is fixed per dialect and the
values are handed to the driver already in the form the models' column types would bind
them (db.models: UTCDateTime as naive UTC text on SQLite, booleans as 0/1 there, JSON as
compact text, packed JSON as db.packing's bytes, hex keys as their bytes, enums as their
values), so a row costs a tuple. Only these few statements live here; tests/db runs them
on SQLite and PostgreSQL against the ORM's reading of them.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from functools import cache, lru_cache
from typing import Any

from sqlalchemy.orm import Session

from db._sql import chunked
from db.models import (
    SUMMARY_COLUMNS,
    EvaluationStatus,
    evaluation_id,
    key_bytes,
    split_evaluation_id,
)
from db.packing import pack_json, pack_text

__all__ = [
    "EVALUATION_COLUMNS",
    "INDIVIDUAL_COLUMNS",
    "Driver",
    "driver",
    "json_text",
    "whole_or_none",
]

# Every column of an evaluation row, in the order the insert binds them.
EVALUATION_COLUMNS = (
    "run_id",
    "generation",
    "request_id",
    "payload",
    "status",
    "cached",
    "fitness",
    "attempts",
    "worker_id",
    "error",
    "enqueued_at",
    "finished_at",
    "seconds",
    *SUMMARY_COLUMNS.values(),
)
# Every column of an individual row but its id, in the order the insert binds them.
INDIVIDUAL_COLUMNS = (
    "run_id",
    "generation",
    "population",
    "idx",
    "program",
    "size",
    "depth",
    "fitness",
    "link",
    "birth_generation",
)
_CACHE_COLUMNS = ("key", "fitness", "result", *SUMMARY_COLUMNS.values())
_NO_SUMMARY = (None,) * len(SUMMARY_COLUMNS)


def json_text(value: Any) -> str | None:
    """JSON as the database keeps it: compact; None stays SQL NULL."""
    return None if value is None else json.dumps(value, separators=(",", ":"))


def whole_or_none(result: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """What cache.result keeps of a result: all of it if it holds more than the summary
    (trajectories, terms: the whole result a champion needs), else nothing."""
    if not result or all(k in SUMMARY_COLUMNS for k in result):
        return None
    return dict(result)


@dataclass(frozen=True)
class Driver:
    """One dialect's placeholders and value forms, and the statements built with them."""

    dialect: str
    mark: str  # the driver's placeholder: sqlite3 "?", psycopg "%s"

    def marks(self, count: int) -> str:
        return ", ".join([self.mark] * count)

    def stamp(self, value: datetime | None) -> Any:
        if value is None or self.dialect != "sqlite":
            return value
        return _sqlite_stamp(value)

    def flag(self, value: Any) -> Any:
        if value is None:
            return None
        return int(bool(value)) if self.dialect == "sqlite" else bool(value)

    def _summary(self, result: Mapping[str, Any] | None) -> tuple[Any, ...]:
        # summary_values' columns, as a tuple in SUMMARY_COLUMNS' order (a hot path).
        if not result:
            return _NO_SUMMARY
        distance, height = result.get("distance"), result.get("mean_height")
        return (
            result.get("status"),
            result.get("reason"),
            None if distance is None else float(distance),
            None if height is None else float(height),
            self.flag(result.get("flipped")),
        )

    # -- evaluations ------------------------------------------------------------------
    def kept_evaluations(
        self, session: Session, ids: Iterable[str]
    ) -> dict[str, tuple[float | None, bool, float | None]]:
        """(fitness, cached, seconds) of the recorded evaluations among `ids` (each
        "run_id:request_id"), by id."""
        by_run: dict[int, list[str]] = {}
        for evaluation in ids:
            run_id, request_id = split_evaluation_id(evaluation)
            by_run.setdefault(run_id, []).append(request_id)
        found: dict[str, tuple[float | None, bool, float | None]] = {}
        for run_id, requests in by_run.items():
            for chunk in chunked(requests):
                sql = (
                    "SELECT request_id, fitness, cached, seconds FROM evaluations "
                    f"WHERE run_id = {self.mark} AND request_id IN ({self.marks(len(chunk))})"
                )
                for request, fitness, cached, seconds in _rows(session, sql, (run_id, *chunk)):
                    found[evaluation_id(run_id, str(request))] = (fitness, bool(cached), seconds)
        return found

    def insert_evaluations(self, session: Session, rows: Sequence[Mapping[str, Any]]) -> int:
        """Rows with every column of db.evaluations' row shape (and `result`, the summary),
        in one executemany; a (run_id, request_id) already present is left as it is.
        Returns the rows inserted."""
        if not rows:
            return 0
        workers = self.worker_ids(session, {r["worker"] for r in rows if r["worker"]})
        sql = (
            f"INSERT INTO evaluations ({', '.join(EVALUATION_COLUMNS)}) "
            f"VALUES ({self.marks(len(EVALUATION_COLUMNS))}) "
            "ON CONFLICT (run_id, request_id) DO NOTHING"
        )
        values = [
            (
                r["run_id"],
                r["generation"],
                r["request_id"],
                pack_json(r["payload"]),
                EvaluationStatus(r["status"]).value,
                self.flag(r["cached"]),
                r["fitness"],
                r["attempts"],
                workers.get(r["worker"]) if r["worker"] else None,
                r["error"],
                self.stamp(r["enqueued_at"]),
                self.stamp(r["finished_at"]),
                r["seconds"],
                *self._summary(r.get("result")),
            )
            for r in rows
        ]
        return _many(session, sql, values)

    def worker_ids(self, session: Session, names: Iterable[str]) -> dict[str, int]:
        """The numbers of the workers `names` in the workers table, the names not there
        yet added (a name another writer adds meanwhile is found, not added twice)."""
        wanted = sorted(set(names))
        found = self._workers(session, wanted)
        missing = [n for n in wanted if n not in found]
        if missing:
            _many(
                session,
                f"INSERT INTO workers (name) VALUES ({self.mark}) ON CONFLICT (name) DO NOTHING",
                [(n,) for n in missing],
            )
            found.update(self._workers(session, missing))
        return found

    def _workers(self, session: Session, names: Sequence[str]) -> dict[str, int]:
        found: dict[str, int] = {}
        for chunk in chunked(names):
            sql = f"SELECT name, id FROM workers WHERE name IN ({self.marks(len(chunk))})"
            found.update((str(n), int(i)) for n, i in _rows(session, sql, tuple(chunk)))
        return found

    # -- individuals ----------------------------------------------------------------------
    def insert_individuals(self, session: Session, rows: Sequence[Mapping[str, Any]]) -> None:
        """A generation's population: rows with every column of INDIVIDUAL_COLUMNS, their
        values already plain (db.generations builds them), the program packed here."""
        if not rows:
            return
        sql = (
            f"INSERT INTO individuals ({', '.join(INDIVIDUAL_COLUMNS)}) "
            f"VALUES ({self.marks(len(INDIVIDUAL_COLUMNS))})"
        )
        values = [
            (
                r["run_id"],
                r["generation"],
                r["population"],
                r["idx"],
                pack_text(r["program"]),
                r["size"],
                r["depth"],
                r["fitness"],
                r["link"],
                r["birth_generation"],
            )
            for r in rows
        ]
        _many(session, sql, values)

    # -- the cache ----------------------------------------------------------------------
    def cache_fitness(self, session: Session, keys: Iterable[str]) -> dict[str, float]:
        found: dict[str, float] = {}
        for chunk in chunked(keys):
            sql = f"SELECT key, fitness FROM cache WHERE key IN ({self.marks(len(chunk))})"
            params = tuple(key_bytes(k) for k in chunk)
            found.update((bytes(k).hex(), float(f)) for k, f in _rows(session, sql, params))
        return found

    def insert_cache(self, session: Session, rows: Sequence[Mapping[str, Any]]) -> None:
        """Cache rows (key, fitness, result); a key already cached keeps its."""
        if not rows:
            return
        sql = (
            f"INSERT INTO cache ({', '.join(_CACHE_COLUMNS)}) "
            f"VALUES ({self.marks(len(_CACHE_COLUMNS))}) ON CONFLICT (key) DO NOTHING"
        )
        values = [
            (
                key_bytes(r["key"]),
                r["fitness"],
                json_text(whole_or_none(r.get("result"))),
                *self._summary(r.get("result")),
            )
            for r in rows
        ]
        _many(session, sql, values)


@lru_cache(maxsize=16)
def _sqlite_stamp(value: datetime) -> str:
    # SQLAlchemy's SQLite DATETIME text of the naive UTC time (db.models.UTCDateTime); a
    # statement's rows share one `now`, formatted once.
    utc = value.astimezone(UTC)
    return f"{utc:%Y-%m-%d %H:%M:%S}.{utc.microsecond:06d}"


@cache
def _driver(dialect: str) -> Driver:
    if dialect == "sqlite":
        return Driver(dialect, "?")
    if dialect == "postgresql":
        return Driver(dialect, "%s")
    raise NotImplementedError(f"dialect {dialect!r}: gaitlab supports sqlite and postgresql")


def driver(session: Session) -> Driver:
    """The statements for the dialect `session` is bound to."""
    return _driver(session.get_bind().dialect.name)


def _rows(session: Session, sql: str, params: tuple[Any, ...]) -> list[Any]:
    return list(session.connection().exec_driver_sql(sql, params).all())


def _many(session: Session, sql: str, values: list[tuple[Any, ...]]) -> int:
    # The driver's executemany: sqlite3 and psycopg both sum the rows it changed.
    return int(session.connection().exec_driver_sql(sql, values).rowcount)
