"""results' summaries in typed columns; no index on evaluations.cache_key

Revision ID: 0005
Revises: 0004
Create Date: 2027-01-20 10:00:00

Evaluation rows and cache entries kept a summary of each result (status, reason,
distance, mean height, fall flag) as JSON: about 100 bytes of text per row for three
numbers and a flag. They are columns now (episode_status, episode_reason, distance,
mean_height, flipped), copied from the JSON; evaluations.result is dropped, and
cache.result keeps only whole results (the few that may be a champion's, with their
trajectories), else NULL. Nothing read evaluations by cache_key: its index goes, and with
it an index entry per evaluation and per update of one (PostgreSQL). SQLite >= 3.35 drops
the column in place (no rebuild, nothing cascades).
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | Sequence[str] | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# Frozen copies, as in 0001: summary key -> column.
SUMMARY = {
    "status": "episode_status",
    "reason": "episode_reason",
    "distance": "distance",
    "mean_height": "mean_height",
    "flipped": "flipped",
}
_KEYS = ", ".join(f"'{k}'" for k in SUMMARY)


def _columns() -> list[sa.Column[object]]:
    return [
        sa.Column("episode_status", sa.String(16), nullable=True),
        sa.Column("episode_reason", sa.Text(), nullable=True),
        sa.Column("distance", sa.Double(), nullable=True),
        sa.Column("mean_height", sa.Double(), nullable=True),
        sa.Column("flipped", sa.Boolean(), nullable=True),
    ]


def _field(name: str, key: str) -> str:
    """SQL reading `key` of the JSON column `name` as its column's type."""
    if op.get_bind().dialect.name == "postgresql":
        text = f"(CAST({name} AS jsonb) ->> '{key}')"
        if key in ("distance", "mean_height"):
            return f"CAST({text} AS DOUBLE PRECISION)"
        if key == "flipped":
            return f"CAST({text} AS BOOLEAN)"
        return text
    value = f"json_extract({name}, '$.{key}')"
    return f"CAST({value} AS REAL)" if key in ("distance", "mean_height") else value


def _copy_summary(table: str) -> None:
    sets = ", ".join(f"{column} = {_field('result', key)}" for key, column in SUMMARY.items())
    op.execute(f"UPDATE {table} SET {sets} WHERE {_object('result')}")


def _object(name: str) -> str:
    """SQL true when the JSON column `name` holds an object (not NULL, nor JSON null)."""
    if op.get_bind().dialect.name == "postgresql":
        return f"json_typeof({name}) = 'object'"
    return f"json_type({name}) = 'object'"


def _beyond_summary(name: str) -> str:
    """SQL true when the JSON object `name` has a key besides the summary's."""
    if op.get_bind().dialect.name == "postgresql":
        keys = f"json_object_keys({name}) AS k"
        return f"EXISTS (SELECT 1 FROM {keys} WHERE k NOT IN ({_KEYS}))"
    return f"EXISTS (SELECT 1 FROM json_each({name}) WHERE key NOT IN ({_KEYS}))"


def upgrade() -> None:
    for column in _columns():
        op.add_column("evaluations", column)
    for column in _columns():
        op.add_column("cache", column)
    _copy_summary("evaluations")
    _copy_summary("cache")
    # CASE: PostgreSQL may test the EXISTS before the type, and a scalar has no keys.
    whole = f"CASE WHEN {_object('result')} THEN {_beyond_summary('result')} ELSE FALSE END"
    op.execute(f"UPDATE cache SET result = NULL WHERE result IS NOT NULL AND NOT ({whole})")
    op.drop_index(op.f("ix_evaluations_cache_key"), table_name="evaluations")
    op.drop_column("evaluations", "result")


def downgrade() -> None:
    op.add_column("evaluations", sa.Column("result", sa.JSON(), nullable=True))
    connection = op.get_bind()
    for table in ("evaluations", "cache"):
        columns = ", ".join(SUMMARY.values())
        key = "id" if table == "evaluations" else "key"
        rows = connection.execute(sa.text(f"SELECT {key}, {columns} FROM {table}")).all()
        # A whole result in the cache kept its summary keys: only a NULL one is refilled.
        where = "id = :key" if table == "evaluations" else "key = :key AND result IS NULL"
        stmt = sa.text(f"UPDATE {table} SET result = :result WHERE {where}").bindparams(
            sa.bindparam("result", type_=sa.JSON())
        )
        for row in rows:
            summary = {k: v for k, v in zip(SUMMARY, row[1:], strict=True) if v is not None}
            if "flipped" in summary:
                summary["flipped"] = bool(summary["flipped"])
            if summary:
                connection.execute(stmt, {"result": summary, "key": row[0]})
    op.create_index(op.f("ix_evaluations_cache_key"), "evaluations", ["cache_key"])
    for table in ("cache", "evaluations"):
        for column in reversed(list(SUMMARY.values())):
            op.drop_column(table, column)
