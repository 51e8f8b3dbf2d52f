"""evaluations.payload and individuals.program kept packed (db.packing)

Revision ID: 0006
Revises: 0005
Create Date: 2027-02-01 10:00:00

A pair's JSON (about 430 bytes) and an EA-f program (about 275) were half of PostgreSQL's
bytes per evaluation, twice over for an evaluation row: the version its result replaces
keeps the text too. Both columns become binary, in db.packing's form (a tag byte, then
deflate with a preset dictionary of gaitlab's words, or the text as it is), which takes
about 60 % off a pair and 50 % off a program. The rows are converted here, in chunks; the
packed form is frozen (a new dictionary gets a new tag), so this migration can use
db.packing itself.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import sqlalchemy as sa
from alembic import op

from db.packing import pack_text, unpack_text

revision: str = "0006"
down_revision: str | Sequence[str] | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# (table, its key, the packed column, that column's type before)
COLUMNS: tuple[tuple[str, str, str, sa.types.TypeEngine[object]], ...] = (
    ("evaluations", "id", "payload", sa.JSON()),
    ("individuals", "id", "program", sa.Text()),
)
CHUNK = 2000


def _text(value: str | bytes) -> str:
    # SQLite's table copy keeps the text a column held; PostgreSQL's USING gives its bytes.
    return bytes(value).decode("utf-8") if isinstance(value, bytes | memoryview) else value


def _rewrite(
    table: str,
    key: str,
    column: str,
    convert: Callable[[object], object],
    written: sa.types.TypeEngine[object],
) -> None:
    """Every row's `column` through `convert`, bound as `written`, CHUNK rows at a time."""
    connection = op.get_bind()
    select = sa.text(
        f"SELECT {key}, {column} FROM {table} WHERE {key} > :after ORDER BY {key} LIMIT {CHUNK}"
    )
    first = sa.text(f"SELECT {key}, {column} FROM {table} ORDER BY {key} LIMIT {CHUNK}")
    update = sa.text(f"UPDATE {table} SET {column} = :value WHERE {key} = :key").bindparams(
        sa.bindparam("value", type_=written)
    )
    rows = connection.execute(first).all()
    while rows:
        connection.execute(update, [{"key": k, "value": convert(v)} for k, v in rows])
        rows = connection.execute(select, {"after": rows[-1][0]}).all()


def upgrade() -> None:
    postgres = op.get_bind().dialect.name == "postgresql"
    for table, key, column, _ in COLUMNS:
        # SQLite cannot change a column's type in place: the table is rebuilt (no table
        # refers to evaluations or individuals, so nothing cascades).
        with op.batch_alter_table(table) as batch:
            batch.alter_column(
                column,
                type_=sa.LargeBinary(),
                postgresql_using=f"convert_to({column}::text, 'UTF8')" if postgres else None,
            )
        _rewrite(table, key, column, lambda v: pack_text(_text(v)), sa.LargeBinary())  # type: ignore[arg-type]


def downgrade() -> None:
    postgres = op.get_bind().dialect.name == "postgresql"
    for table, key, column, before in reversed(COLUMNS):
        if postgres:  # the text's bytes, then the type from them
            unpacked = lambda v: unpack_text(bytes(v)).encode("utf-8")  # noqa: E731
            _rewrite(table, key, column, unpacked, sa.LargeBinary())  # type: ignore[arg-type]
            using = f"convert_from({column}, 'UTF8')"
            if isinstance(before, sa.JSON):
                using = f"CAST({using} AS json)"
            op.alter_column(table, column, type_=before, postgresql_using=using)
        else:  # SQLite keeps text in a BLOB column, and its table copy keeps it as text
            _rewrite(table, key, column, lambda v: unpack_text(bytes(v)), sa.Text())  # type: ignore[arg-type]
            with op.batch_alter_table(table) as batch:
                batch.alter_column(column, type_=before)
