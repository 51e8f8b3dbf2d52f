"""the seed lives in the run's config only: drop runs.seed

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-16 15:00:00

The run's config (its JSON) already held the seed the run was created with, and the
coordinator read one copy while the column held another. SQLite >= 3.35 drops a column in
place, so no table is rebuilt (a rebuild would cascade-delete every run's rows).
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | Sequence[str] | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.drop_column("runs", "seed")


def downgrade() -> None:
    # The column comes back with a default (SQLite cannot drop one without a rebuild) and
    # each run's seed copied from its config.
    op.add_column("runs", sa.Column("seed", sa.BigInteger(), nullable=False, server_default="0"))
    connection = op.get_bind()
    for run_id, config in connection.execute(sa.text("SELECT id, config FROM runs")).all():
        data = json.loads(config) if isinstance(config, str) else dict(config or {})
        connection.execute(
            sa.text("UPDATE runs SET seed = :seed WHERE id = :id"),
            {"seed": int(data.get("seed", 0)), "id": run_id},
        )
