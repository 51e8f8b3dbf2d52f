"""SQLAlchemy 2 typed models: runs and everything a run owns, plus the shared result cache."""

from __future__ import annotations

import json
import zlib
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    CheckConstraint,
    DateTime,
    Dialect,
    Double,
    Enum,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    MetaData,
    SmallInteger,
    String,
    Text,
    TypeDecorator,
    text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from core.runs import RunStatus  # the run store's vocabulary; kept in runs.status here
from db.packing import pack_json, pack_text, unpack_json, unpack_text

__all__ = [
    "Artifact",
    "ArtifactStatus",
    "Base",
    "CacheEntry",
    "Champion",
    "EngineState",
    "Evaluation",
    "EvaluationStatus",
    "Generation",
    "HexKey",
    "Individual",
    "PackedJSON",
    "PackedText",
    "Run",
    "RunIds",
    "RunStatus",
    "SUMMARY_COLUMNS",
    "UTCDateTime",
    "Worker",
    "decode_state",
    "encode_state",
    "evaluation_id",
    "key_bytes",
    "split_evaluation_id",
    "summary_of",
    "summary_values",
    "utcnow",
]

# A result's summary (core.records.SUMMARY: what evaluation rows and cache entries keep of
# it) as typed columns, by summary key: three numbers and a flag take a tenth of the
# bytes their JSON took, on every row, and exports can filter on them in SQL.
SUMMARY_COLUMNS = {
    "status": "episode_status",
    "reason": "episode_reason",
    "distance": "distance",
    "mean_height": "mean_height",
    "flipped": "flipped",
}

# Named constraints, so later migrations (and SQLite batch mode) can refer to them.
NAMING_CONVENTION = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def utcnow() -> datetime:
    """The current time, timezone-aware, in UTC."""
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """Aware UTC datetimes on every dialect; SQLite stores them naive, in UTC."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError(f"naive datetime {value!r}: pass an aware datetime (utcnow())")
        value = value.astimezone(UTC)
        # Fixed-width naive UTC text sorts as time does, so lease comparisons work in SQL.
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value.astimezone(UTC)


class PackedText(TypeDecorator[str]):
    """Text kept packed (db.packing: deflate with a dictionary of gaitlab's words)."""

    impl = LargeBinary
    cache_ok = True

    def process_bind_param(self, value: str | None, dialect: Dialect) -> bytes | None:
        return None if value is None else pack_text(value)

    def process_result_value(self, value: bytes | None, dialect: Dialect) -> str | None:
        return None if value is None else unpack_text(value)


class PackedJSON(TypeDecorator[Any]):
    """A JSON value kept as packed compact text (db.packing)."""

    impl = LargeBinary
    cache_ok = True

    def process_bind_param(self, value: Any, dialect: Dialect) -> bytes | None:
        return None if value is None else pack_json(value)

    def process_result_value(self, value: bytes | None, dialect: Dialect) -> Any:
        return None if value is None else unpack_json(value)


class HexKey(TypeDecorator[str]):
    """A hex digest (a cache key) kept as its bytes: half the bytes in the row and in every
    index entry of it. Only lowercase hex of an even length goes in (what core.keys makes),
    so what comes out is the same string."""

    impl = LargeBinary
    cache_ok = True

    def process_bind_param(self, value: str | None, dialect: Dialect) -> bytes | None:
        return None if value is None else key_bytes(value)

    def process_result_value(self, value: bytes | None, dialect: Dialect) -> str | None:
        return None if value is None else bytes(value).hex()


def evaluation_id(run_id: int, request_id: str) -> str:
    """An evaluation's id: its run's and its request's, joined (the table's key is the two)."""
    return f"{run_id}:{request_id}"


def split_evaluation_id(evaluation: str) -> tuple[int, str]:
    """(run_id, request_id) of an evaluation id; ValueError if it is not one."""
    run, colon, request = evaluation.partition(":")
    if not colon or not run.isdigit() or not request:
        raise ValueError(f"evaluation id {evaluation!r}: not 'run_id:request_id'")
    return int(run), request


def key_bytes(key: str) -> bytes:
    """A hex key's bytes; ValueError for anything else (upper case, odd length, not hex)."""
    try:
        data = bytes.fromhex(key)
    except (ValueError, TypeError):
        data = None
    if data is None or data.hex() != key:
        raise ValueError(f"key {key!r}: a lowercase hex digest (as core.keys.cache_key makes)")
    return data


class EvaluationStatus(StrEnum):
    # An evaluation is written once, with its result or its failure: one waiting for its
    # result lives only on the queue and in its coordinator's flight (scheduler.flight).
    DONE = "done"
    FAILED = "failed"


class ArtifactStatus(StrEnum):
    RENDERING = "rendering"
    READY = "ready"
    FAILED = "failed"


def _string_enum(enum: type[StrEnum], name: str) -> Enum:
    # Stored as the member's value in a VARCHAR with a CHECK, never as a native PG enum:
    # adding a status later is then one CHECK change, not an ALTER TYPE.
    return Enum(
        enum,
        name=name,
        native_enum=False,
        create_constraint=True,
        length=16,
        values_callable=lambda members: [m.value for m in members],
        validate_strings=True,
    )


def _run_fk() -> Any:
    return ForeignKey("runs.id", ondelete="CASCADE")


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)


class Run(Base):
    __tablename__ = "runs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    preset: Mapped[str | None] = mapped_column(String(64))
    config: Mapped[dict[str, Any]] = mapped_column(JSON)
    status: Mapped[RunStatus] = mapped_column(
        _string_enum(RunStatus, "run_status"), index=True, default=RunStatus.QUEUED
    )
    reason: Mapped[str | None] = mapped_column(Text)
    generation: Mapped[int] = mapped_column(Integer, default=0)
    generations_total: Mapped[int] = mapped_column(Integer)
    best_fitness: Mapped[float | None] = mapped_column(Double)
    evaluations_done: Mapped[int] = mapped_column(Integer, default=0)
    cache_hits: Mapped[int] = mapped_column(Integer, default=0)
    eval_seconds: Mapped[float] = mapped_column(Double, default=0.0)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, onupdate=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    lease_owner: Mapped[str | None] = mapped_column(String(200))
    lease_expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    # POST /runs with an Idempotency-Key: the key, and the digest of the body it came with.
    idempotency_key: Mapped[str | None] = mapped_column(String(200), unique=True, index=True)
    idempotency_digest: Mapped[str | None] = mapped_column(String(64))
    # The user's labels: short tags (a JSON list of strings) and a free-text note.
    tags: Mapped[list[str]] = mapped_column(JSON, default=list, server_default=text("'[]'"))
    note: Mapped[str | None] = mapped_column(Text)

    @property
    def seed(self) -> int:
        """The run's seed: the one in its config (the config defines the run)."""
        return int(self.config.get("seed", 0))

    @property
    def evaluations_budget(self) -> int | None:
        """The evaluations the run ends at (evolution.max_evaluations), if it has a budget."""
        budget = self.config.get("evolution", {}).get("max_evaluations")
        return None if budget is None else int(budget)


class RunIds(Base):
    """One row: the largest run id ever given, so a deleted run's id is never given again
    (SQLite would hand out the largest remaining id + 1; see db.runs.create_run)."""

    __tablename__ = "run_ids"
    __table_args__ = (CheckConstraint("id = 1", name="one_row"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    high_water: Mapped[int] = mapped_column(BigInteger)


class Generation(Base):
    __tablename__ = "generations"

    run_id: Mapped[int] = mapped_column(_run_fk(), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    stats: Mapped[dict[str, Any]] = mapped_column(JSON)
    best_f: Mapped[float | None] = mapped_column(Double)
    mean_f: Mapped[float | None] = mapped_column(Double)
    worst_f: Mapped[float | None] = mapped_column(Double)
    best_s: Mapped[float | None] = mapped_column(Double)
    mean_s: Mapped[float | None] = mapped_column(Double)
    worst_s: Mapped[float | None] = mapped_column(Double)
    tree_size_mean: Mapped[float | None] = mapped_column(Double)
    evaluations: Mapped[int] = mapped_column(Integer, default=0)
    cache_hits: Mapped[int] = mapped_column(Integer, default=0)
    seconds: Mapped[float] = mapped_column(Double, default=0.0)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class Individual(Base):
    __tablename__ = "individuals"
    # Keyed by where it stands: (run_id, generation, population) leads the primary key, so
    # it is also the index individuals_of() reads through; no surrogate id, no other index.
    # On SQLite the rows live in the key's b-tree (WITHOUT ROWID): one tree, not two. On
    # PostgreSQL the columns stand in migration 0010's order (no padding).
    __table_args__ = (
        CheckConstraint("population IN ('f', 's')", name="population"),
        {"sqlite_with_rowid": False},
    )

    run_id: Mapped[int] = mapped_column(_run_fk(), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    population: Mapped[str] = mapped_column(String(1), primary_key=True)
    # Two bytes where the configuration bounds the value (evolution.config: a population
    # of at most 20,000, trees at most 30 deep, an EA-s population of at most 5,000).
    idx: Mapped[int] = mapped_column(SmallInteger, primary_key=True)
    program: Mapped[str] = mapped_column(PackedText)
    size: Mapped[int | None] = mapped_column(Integer)
    depth: Mapped[int | None] = mapped_column(SmallInteger)
    fitness: Mapped[float | None] = mapped_column(Double)
    link: Mapped[int | None] = mapped_column(SmallInteger)
    birth_generation: Mapped[int | None] = mapped_column(Integer)


class _Summary:
    """The typed columns of a result's summary (SUMMARY_COLUMNS), on evaluations and cache."""

    episode_status: Mapped[str | None] = mapped_column(String(16))  # "ok", "unstable"
    episode_reason: Mapped[str | None] = mapped_column(Text)
    distance: Mapped[float | None] = mapped_column(Double)
    mean_height: Mapped[float | None] = mapped_column(Double)
    flipped: Mapped[bool | None] = mapped_column(Boolean)

    @property
    def summary(self) -> dict[str, Any] | None:
        """The summary as its dict (the keys that have a value), None if there is none."""
        return summary_of(getattr(self, c) for c in SUMMARY_COLUMNS.values())


class Worker(Base):
    """A worker's name, once: evaluation rows refer to it by its number."""

    __tablename__ = "workers"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)


class Evaluation(_Summary, Base):
    __tablename__ = "evaluations"
    # Keyed by run and request id: the key leads with run_id, so it is also the index
    # "evaluations of a run" read through. The one other index holds the failed rows alone
    # (a handful): with the key's count of all rows it gives the counts by status over
    # every run (/metrics) without reading the table. On SQLite the rows live in the key's
    # b-tree (WITHOUT ROWID). On PostgreSQL the table's columns stand in migration 0010's
    # order (8-byte ones first: no padding).
    __table_args__ = (
        Index(
            "ix_evaluations_failed",
            "run_id",
            postgresql_where=text("status = 'failed'"),
            sqlite_where=text("status = 'failed'"),
        ),
        {"sqlite_with_rowid": False},
    )

    run_id: Mapped[int] = mapped_column(_run_fk(), primary_key=True)
    request_id: Mapped[str] = mapped_column(String(100), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer)
    # No cache key: the pair's (core.keys.cache_key of the payload and the run's setup) is
    # made again wherever it is wanted; kept, it was 16 bytes on every row.
    payload: Mapped[dict[str, Any]] = mapped_column(PackedJSON)
    status: Mapped[EvaluationStatus] = mapped_column(
        _string_enum(EvaluationStatus, "evaluation_status"), default=EvaluationStatus.DONE
    )
    cached: Mapped[bool] = mapped_column(Boolean, default=False)
    fitness: Mapped[float | None] = mapped_column(Double)
    attempts: Mapped[int] = mapped_column(SmallInteger, default=0)  # dispatch: at most 20
    # The worker that simulated it, by its number in `workers` (4 bytes, not its name's
    # 20-40 on every row); `worker` is the name, loaded with the row.
    worker_id: Mapped[int | None] = mapped_column(ForeignKey("workers.id"))
    error: Mapped[str | None] = mapped_column(Text)
    enqueued_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    seconds: Mapped[float | None] = mapped_column(Double)

    simulated_by: Mapped[Worker | None] = relationship(lazy="joined", viewonly=True)

    @property
    def worker(self) -> str | None:
        """The name of the worker that simulated it (None: served from the cache, or never
        simulated)."""
        return None if self.simulated_by is None else self.simulated_by.name

    @property
    def id(self) -> str:
        """The evaluation's id outside the database: "run_id:request_id"."""
        return evaluation_id(self.run_id, self.request_id)

    @property
    def result(self) -> dict[str, Any] | None:
        """What the row keeps of its result: the summary (no trajectory, no terms)."""
        return self.summary


class CacheEntry(_Summary, Base):
    """A pair's measured result by content hash; shared by every run.

    Every entry keeps its result's summary in typed columns; `result` holds the whole
    result (trajectories, terms) only for the few that may be a champion's, else NULL.
    """

    __tablename__ = "cache"

    key: Mapped[str] = mapped_column(HexKey, primary_key=True)
    fitness: Mapped[float] = mapped_column(Double)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    # No created_at: nothing read it, and a ninth column would make PostgreSQL's null
    # bitmap two bytes and the row's header 32 bytes instead of 24 (migration 0010).

    @property
    def whole(self) -> dict[str, Any] | None:
        """The whole result where it is kept, else the summary."""
        return self.result if self.result is not None else self.summary


class Champion(Base):
    __tablename__ = "champions"

    run_id: Mapped[int] = mapped_column(_run_fk(), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer)
    fitness: Mapped[float] = mapped_column(Double)
    programs: Mapped[list[str]] = mapped_column(JSON)
    function_set: Mapped[str] = mapped_column(String(64))
    sync: Mapped[dict[str, Any]] = mapped_column(JSON)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, onupdate=utcnow)


class EngineState(Base):
    """The co-evolution engine's state after a generation: what a resume restores."""

    __tablename__ = "engine_states"

    run_id: Mapped[int] = mapped_column(_run_fk(), primary_key=True)
    generation: Mapped[int] = mapped_column(Integer, primary_key=True)
    state: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class Artifact(Base):
    """A rendered product of a run (kind 'video': the champion's video), cached for the API."""

    __tablename__ = "artifacts"

    run_id: Mapped[int] = mapped_column(_run_fk(), primary_key=True)
    kind: Mapped[str] = mapped_column(String(32), primary_key=True)
    status: Mapped[ArtifactStatus] = mapped_column(_string_enum(ArtifactStatus, "artifact_status"))
    data: Mapped[bytes | None] = mapped_column(LargeBinary)
    media_type: Mapped[str | None] = mapped_column(String(100))
    error: Mapped[str | None] = mapped_column(Text)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, onupdate=utcnow)


def summary_values(result: Mapping[str, Any] | None) -> dict[str, Any]:
    """A result's summary keys as column values (None where it has none)."""
    result = result or {}
    values: dict[str, Any] = {c: result.get(k) for k, c in SUMMARY_COLUMNS.items()}
    if values["flipped"] is not None:
        values["flipped"] = bool(values["flipped"])
    for column in ("distance", "mean_height"):
        value = values[column]
        if value is not None:
            values[column] = float(value)
    return values


def summary_of(values: Iterable[Any]) -> dict[str, Any] | None:
    """The summary dict of column values in SUMMARY_COLUMNS' order; None if all are None."""
    found = {k: v for k, v in zip(SUMMARY_COLUMNS, values, strict=True) if v is not None}
    return found or None


def encode_state(state: dict[str, Any]) -> bytes:
    """An engine state as zlib-compressed JSON (floats round-trip exactly through repr)."""
    return zlib.compress(json.dumps(state, separators=(",", ":")).encode("utf-8"), 6)


def decode_state(data: bytes) -> dict[str, Any]:
    state = json.loads(zlib.decompress(data).decode("utf-8"))
    if not isinstance(state, dict):
        raise ValueError("an engine state must decode to a JSON object")
    return state
