"""runs.tags + runs.note; run ids never reused after a delete (run_ids high-water mark)

Revision ID: 0004
Revises: 0003
Create Date: 2027-01-10 10:00:00

Tags (a JSON list of short strings) and a free-text note per run. SQLite hands a new row
the largest rowid + 1, so deleting the newest run let the next one take its id; the
runs table has no AUTOINCREMENT and rebuilding it (with foreign keys on) would cascade to
every child table. Instead a one-row table keeps the largest id ever given, which
`db.runs.create_run` advances in the transaction that inserts the run. PostgreSQL's
sequence never reuses an id: only SQLite reads the row.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | Sequence[str] | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.add_column(
        "runs", sa.Column("tags", sa.JSON(), nullable=False, server_default=sa.text("'[]'"))
    )
    op.add_column("runs", sa.Column("note", sa.Text(), nullable=True))
    op.create_table(
        "run_ids",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("high_water", sa.BigInteger(), nullable=False),
        sa.CheckConstraint("id = 1", name=op.f("ck_run_ids_one_row")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_run_ids")),
    )
    # The ids already deleted are lost to history; the largest one still present is not.
    op.execute("INSERT INTO run_ids (id, high_water) SELECT 1, COALESCE(MAX(id), 0) FROM runs")


def downgrade() -> None:
    op.drop_table("run_ids")
    op.drop_column("runs", "note")
    op.drop_column("runs", "tags")
