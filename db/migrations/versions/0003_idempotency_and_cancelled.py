"""runs.idempotency_key + idempotency_digest; evaluations may end cancelled

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16 14:45:00

A POST /runs retried with the same Idempotency-Key returns the run the first request
made (the digest of the first body tells a retry from a different request under the same
key). An evaluation whose run was paused or cancelled before its result was counted ends
`cancelled` instead of staying `queued` for good.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | Sequence[str] | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# Frozen copies of the vocabularies, as in 0001.
BEFORE = ("pending", "queued", "done", "failed")
AFTER = ("pending", "queued", "done", "failed", "cancelled")


def _vocabulary(values: Sequence[str]) -> str:
    return "status IN (" + ", ".join(f"'{v}'" for v in values) + ")"


def _evaluation_statuses(values: Sequence[str]) -> None:
    # SQLite cannot alter a CHECK: the evaluations table is rebuilt (no table refers to
    # it, so nothing cascades); PostgreSQL swaps the constraint in place.
    name = op.f("ck_evaluations_evaluation_status")
    with op.batch_alter_table("evaluations") as batch:
        batch.drop_constraint(name, type_="check")
        batch.create_check_constraint(name, _vocabulary(values))


def upgrade() -> None:
    op.add_column("runs", sa.Column("idempotency_key", sa.String(200), nullable=True))
    op.add_column("runs", sa.Column("idempotency_digest", sa.String(64), nullable=True))
    op.create_index(op.f("ix_runs_idempotency_key"), "runs", ["idempotency_key"], unique=True)
    _evaluation_statuses(AFTER)


def downgrade() -> None:
    op.execute("UPDATE evaluations SET status = 'failed' WHERE status = 'cancelled'")
    _evaluation_statuses(BEFORE)
    op.drop_index(op.f("ix_runs_idempotency_key"), table_name="runs")
    op.drop_column("runs", "idempotency_digest")
    op.drop_column("runs", "idempotency_key")
