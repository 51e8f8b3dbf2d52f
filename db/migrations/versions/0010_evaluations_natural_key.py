"""evaluations keyed by (run_id, request_id), workers by number, cache keys of 15 bytes

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-24 08:00:00

What the coordinator writes for every evaluation, made smaller (bench/scale's bytes per
evaluation on PostgreSQL):

- An evaluation's id was its run and request id joined ("7:g0003.f.0012"): the two columns
  beside it said the same again. The pair becomes the primary key and the id column goes.
  The (run_id, status) index goes too: the key leads with run_id, and the only count by
  status over every run (/metrics) reads a partial index of the failed rows (a handful)
  beside the key's count of them all.
- An evaluation's cache key goes: nothing read it from the row, and the payload and the
  run's setup make it again (core.keys.cache_key).
- A cache key is the first 15 bytes of its SHA-256 (core.keys.CACHE_KEY_LENGTH, 30 hex
  digits, from 16 bytes): with its length byte a key is then 16, and an entry of the
  cache's primary key on PostgreSQL 24 bytes, not 32. The cache's keys are cut to their
  first 15 bytes here, as the new ones are made: the cache keeps its hits.
- A worker's name (RQ's are 32 hex digits) was written on every evaluation it simulated:
  the names go in a table of their own, `workers`, and a row keeps the 4-byte number.
- The cache's created_at goes: nothing read it, and with nine columns PostgreSQL's null
  bitmap takes two bytes and a row's header 32 instead of 24.
- Columns the configuration bounds below 32,768 take two bytes: an evaluation's attempts
  (at most 20), an individual's index, depth and link (populations of at most 20,000 and
  5,000, trees at most 30 deep).
- PostgreSQL pads a fixed-width column to its alignment after a variable-width one: the
  three tables written for every evaluation (evaluations, cache, individuals) are rebuilt
  there with their 8-byte columns first, then the 4-, 2- and 1-byte ones, then the
  variable ones, which need no padding.

SQLite keeps evaluations and individuals WITHOUT ROWID, their rows in their keys'
b-trees; its cache stays a rowid table (a champion's whole result can be tens of kB) and
SQLite pads nothing, so the cache is not rebuilt there. Down, the id and its index and
the workers' names come back (the evaluations' cache keys empty), and the cache's entries
take the time of the downgrade; the keys stay 15 bytes (the 16th is gone), so an earlier
gaitlab, whose keys are 16, starts its cache over.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0010"
down_revision: str | Sequence[str] | None = "0009"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

STATUSES = "status IN ('done', 'failed')"
STAMP = sa.DateTime(timezone=True)


def _evaluation_columns(with_id: bool) -> list[sa.Column]:
    """The evaluation columns, 8-byte ones first; down, 0009's: the id first, the worker's
    name in place of its number."""
    fixed8 = [
        sa.Column("fitness", sa.Double()),
        sa.Column("finished_at", STAMP),
        sa.Column("seconds", sa.Double()),
        sa.Column("distance", sa.Double()),
        sa.Column("mean_height", sa.Double()),
        sa.Column("enqueued_at", STAMP),
    ]
    fixed4 = [
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("worker_id", sa.Integer()),
        sa.Column("attempts", sa.SmallInteger(), nullable=False),
        sa.Column("cached", sa.Boolean(), nullable=False),
        sa.Column("flipped", sa.Boolean()),
    ]
    varying = [
        sa.Column("request_id", sa.String(100), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("episode_status", sa.String(16)),
        sa.Column("payload", sa.LargeBinary(), nullable=False),
        sa.Column("episode_reason", sa.Text()),
        sa.Column("error", sa.Text()),
    ]
    if not with_id:
        return fixed8 + fixed4 + varying
    by_name = {c.name: c for c in fixed8 + fixed4 + varying}
    by_name["worker"] = sa.Column("worker", sa.String(200))
    by_name["attempts"] = sa.Column("attempts", sa.Integer(), nullable=False)
    by_name["cache_key"] = sa.Column("cache_key", sa.LargeBinary(), nullable=False)
    return [sa.Column("id", sa.String(100), nullable=False)] + [by_name[n] for n in _OLD_ORDER]


_OLD_ORDER = (
    "run_id", "generation", "request_id", "cache_key", "payload", "status", "cached",
    "fitness", "attempts", "worker", "error", "enqueued_at", "finished_at", "seconds",
    "episode_status", "episode_reason", "distance", "mean_height", "flipped",
)  # fmt: skip
_CACHE_NEW = (
    "fitness", "distance", "mean_height", "flipped", "key", "episode_status", "episode_reason",
    "result",
)  # fmt: skip
_CACHE_OLD = (
    "key", "fitness", "result", "created_at", "episode_status", "episode_reason", "distance",
    "mean_height", "flipped",
)  # fmt: skip


def _cache_columns(order: Sequence[str]) -> list[sa.Column]:
    columns = {
        "key": sa.Column("key", sa.LargeBinary(), nullable=False),
        "fitness": sa.Column("fitness", sa.Double(), nullable=False),
        "result": sa.Column("result", sa.JSON()),
        "created_at": sa.Column("created_at", STAMP, nullable=False),
        "episode_status": sa.Column("episode_status", sa.String(16)),
        "episode_reason": sa.Column("episode_reason", sa.Text()),
        "distance": sa.Column("distance", sa.Double()),
        "mean_height": sa.Column("mean_height", sa.Double()),
        "flipped": sa.Column("flipped", sa.Boolean()),
    }
    return [columns[n] for n in order]


def _postgres() -> bool:
    return op.get_bind().dialect.name == "postgresql"


def _rebuild(
    table: str,
    columns: list[sa.Column],
    *constraints: sa.Constraint,
    made: dict[str, str] | None = None,
    **options: object,
) -> None:
    """`table` made again with `columns` (in that order) and `constraints`, its rows copied
    by name, a column of `made` from its SQL expression instead; `options` the new table's
    dialect options. PostgreSQL's index names are the schema's: the old table's primary key
    and indexes are renamed out of the way first (they go with it)."""
    bind = op.get_bind()
    if _postgres():
        for index in sa.inspect(bind).get_indexes(table):
            op.execute(f'ALTER INDEX "{index["name"]}" RENAME TO "{index["name"]}_old"')
        primary = sa.inspect(bind).get_pk_constraint(table)["name"]
        op.execute(f'ALTER TABLE "{table}" RENAME CONSTRAINT "{primary}" TO "{primary}_old"')
    op.create_table(f"{table}_rebuilt", *columns, *constraints, **options)
    made = made or {}
    names = ", ".join(f'"{c.name}"' for c in columns)
    values = ", ".join(made.get(c.name, f'"{c.name}"') for c in columns)
    op.execute(f'INSERT INTO "{table}_rebuilt" ({names}) SELECT {values} FROM "{table}"')
    op.drop_table(table)
    op.rename_table(f"{table}_rebuilt", table)


def _evaluation_constraints(*, workers: bool) -> list[sa.Constraint]:
    named = [
        sa.ForeignKeyConstraint(
            ["worker_id"], ["workers.id"], name=op.f("fk_evaluations_worker_id_workers")
        )
    ]
    return [
        *(named if workers else []),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_evaluations_run_id_runs"), ondelete="CASCADE"
        ),
        sa.CheckConstraint(STATUSES, name=op.f("ck_evaluations_evaluation_status")),
    ]


_INDIVIDUALS_NEW = (
    "fitness", "run_id", "generation", "size", "birth_generation", "idx", "depth", "link",
    "population", "program",
)  # fmt: skip
_INDIVIDUALS_OLD = (
    "run_id", "generation", "population", "idx", "program", "size", "depth", "fitness", "link",
    "birth_generation",
)  # fmt: skip


def _individual_columns(order: Sequence[str], *, small: bool) -> list[sa.Column]:
    """The individual columns in `order`; `small`: idx, depth and link of two bytes (the
    configuration bounds them below 32,768), else of four, as in 0009."""
    narrow = sa.SmallInteger() if small else sa.Integer()
    columns = {
        "run_id": sa.Column("run_id", sa.Integer(), nullable=False),
        "generation": sa.Column("generation", sa.Integer(), nullable=False),
        "population": sa.Column("population", sa.String(1), nullable=False),
        "idx": sa.Column("idx", narrow, nullable=False),
        "program": sa.Column("program", sa.LargeBinary(), nullable=False),
        "size": sa.Column("size", sa.Integer()),
        "depth": sa.Column("depth", narrow),
        "fitness": sa.Column("fitness", sa.Double()),
        "link": sa.Column("link", narrow),
        "birth_generation": sa.Column("birth_generation", sa.Integer()),
    }
    return [columns[n] for n in order]


def _individual_constraints() -> list[sa.Constraint]:
    return [
        sa.PrimaryKeyConstraint(
            "run_id", "generation", "population", "idx", name=op.f("pk_individuals")
        ),
        sa.CheckConstraint("population IN ('f', 's')", name=op.f("ck_individuals_population")),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f("fk_individuals_run_id_runs"), ondelete="CASCADE"
        ),
    ]


# A cache key's first 15 bytes (core.keys.CACHE_KEY_LENGTH: 30 hex digits, from 32).
SHORT_KEY = "substr({0}, 1, 15)"
FAILED = sa.text("status = 'failed'")


WORKER_ID = "(SELECT w.id FROM workers w WHERE w.name = evaluations.worker)"
WORKER_NAME = "(SELECT w.name FROM workers w WHERE w.id = evaluations.worker_id)"


def upgrade() -> None:
    op.create_table(
        "workers",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(200), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_workers")),
        sa.UniqueConstraint("name", name=op.f("uq_workers_name")),
    )
    op.execute(
        "INSERT INTO workers (name) SELECT DISTINCT worker FROM evaluations"
        " WHERE worker IS NOT NULL ORDER BY worker"
    )
    _rebuild(
        "evaluations",
        _evaluation_columns(with_id=False),
        sa.PrimaryKeyConstraint("run_id", "request_id", name=op.f("pk_evaluations")),
        *_evaluation_constraints(workers=True),
        made={"worker_id": WORKER_ID},
        sqlite_with_rowid=False,
    )
    _failed_index()
    _rebuild(
        "individuals",
        _individual_columns(_INDIVIDUALS_NEW, small=True),
        *_individual_constraints(),
        sqlite_with_rowid=False,
    )
    if _postgres():
        _rebuild(
            "cache",
            _cache_columns(_CACHE_NEW),
            sa.PrimaryKeyConstraint("key", name=op.f("pk_cache")),
            made={"key": SHORT_KEY.format('"key"')},
        )
    else:
        op.execute('UPDATE cache SET "key" = ' + SHORT_KEY.format('"key"'))
        with op.batch_alter_table("cache") as batch:
            batch.drop_column("created_at")


def _failed_index() -> None:
    op.create_index(
        op.f("ix_evaluations_failed"),
        "evaluations",
        ["run_id"],
        postgresql_where=FAILED,
        sqlite_where=FAILED,
    )


def downgrade() -> None:
    # The keys stay 15 bytes (the 16th is gone): an earlier gaitlab's cache starts over.
    # The cache's entries had no time of their own here: they take the downgrade's.
    op.drop_index(op.f("ix_evaluations_failed"), "evaluations")
    _rebuild(
        "individuals",
        _individual_columns(_INDIVIDUALS_OLD, small=False),
        *_individual_constraints(),
        sqlite_with_rowid=False,
    )
    if _postgres():
        _rebuild(
            "cache",
            _cache_columns(_CACHE_OLD),
            sa.PrimaryKeyConstraint("key", name=op.f("pk_cache")),
            made={"created_at": "CURRENT_TIMESTAMP"},
        )
    else:
        with op.batch_alter_table("cache") as batch:
            batch.add_column(
                sa.Column(
                    "created_at", STAMP, nullable=False, server_default=sa.text("CURRENT_TIMESTAMP")
                )
            )
    _rebuild(
        "evaluations",
        _evaluation_columns(with_id=True),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_evaluations")),
        *_evaluation_constraints(workers=False),
        made={
            "id": "CAST(run_id AS VARCHAR) || ':' || request_id",
            "worker": WORKER_NAME,
            # Not kept here: an empty key (nothing read it there either).
            "cache_key": "''::bytea" if _postgres() else "X''",
        },
    )
    op.create_index(op.f("ix_evaluations_run_id_status"), "evaluations", ["run_id", "status"])
    op.drop_table("workers")
