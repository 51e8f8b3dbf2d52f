"""cache keys as their bytes: evaluations.cache_key and cache.key

Revision ID: 0007
Revises: 0006
Create Date: 2027-02-01 11:00:00

A cache key is a hex digest (32 characters from core.keys): 33 bytes of text in every
evaluation row (twice over on PostgreSQL until a vacuum: the version its result replaces
keeps it too), in every cache row and in every entry of the cache's primary key. As its
16 bytes (db.models.HexKey) it takes half. PostgreSQL converts in place (decode / encode
'hex'); SQLite rebuilds both tables and converts the rows here, in chunks (no table refers
to evaluations, nor to the cache, so nothing cascades).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007"
down_revision: str | Sequence[str] | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# (table, its key, the key column)
COLUMNS = (("evaluations", "id", "cache_key"), ("cache", "key", "key"))
CHUNK = 2000


def _rewrite(
    table: str,
    key: str,
    column: str,
    convert: Callable[[object], object],
    written: sa.types.TypeEngine[object],
) -> None:
    """Every row's `column` through `convert`, bound as `written`, CHUNK rows at a time.
    Rows are read by rowid (SQLite only), since `key` may be the column rewritten."""
    connection = op.get_bind()
    select = sa.text(
        f"SELECT rowid, {column} FROM {table} WHERE rowid > :after ORDER BY rowid LIMIT {CHUNK}"
    )
    update = sa.text(f"UPDATE {table} SET {column} = :value WHERE rowid = :row").bindparams(
        sa.bindparam("value", type_=written)
    )
    rows = connection.execute(select, {"after": -1}).all()
    while rows:
        connection.execute(update, [{"row": r, "value": convert(v)} for r, v in rows])
        rows = connection.execute(select, {"after": rows[-1][0]}).all()


def _hex_bytes(value: object) -> bytes:
    text = bytes(value).decode("ascii") if isinstance(value, bytes | memoryview) else str(value)
    data = bytes.fromhex(text)
    if data.hex() != text:
        raise ValueError(f"cache key {text!r} is not a lowercase hex digest")
    return data


def upgrade() -> None:
    postgres = op.get_bind().dialect.name == "postgresql"
    for table, key, column in COLUMNS:
        with op.batch_alter_table(table) as batch:
            batch.alter_column(
                column,
                type_=sa.LargeBinary(),
                existing_type=sa.String(64),
                postgresql_using=f"decode({column}, 'hex')" if postgres else None,
            )
        if not postgres:  # the rebuilt table kept the text
            _rewrite(table, key, column, _hex_bytes, sa.LargeBinary())


def downgrade() -> None:
    postgres = op.get_bind().dialect.name == "postgresql"
    for table, key, column in reversed(COLUMNS):
        if not postgres:
            _rewrite(table, key, column, lambda v: bytes(v).hex(), sa.String(64))  # type: ignore[arg-type]
        with op.batch_alter_table(table) as batch:
            batch.alter_column(
                column,
                type_=sa.String(64),
                existing_type=sa.LargeBinary(),
                postgresql_using=f"encode({column}, 'hex')" if postgres else None,
            )
