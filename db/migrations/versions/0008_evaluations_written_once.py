"""evaluations are written once: done or failed, never pending, queued or cancelled

Revision ID: 0008
Revises: 0007
Create Date: 2027-02-08 10:00:00

An evaluation waiting for its result lives only on the queue (Redis) and in its
coordinator's flight; the database records it once, with its result or its failure. The
rows that waited (pending, queued) or were withdrawn (cancelled) go: a run driven again
rebuilds what it waits for from its engine state, as after a crash. The CHECK keeps the
two statuses left (SQLite rebuilds the table; nothing refers to it). Down, the two
statuses are all there is: the wider vocabulary comes back empty.
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0008"
down_revision: str | Sequence[str] | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# Frozen copies of the vocabularies, as in 0001 and 0003.
BEFORE = ("pending", "queued", "done", "failed", "cancelled")
AFTER = ("done", "failed")


def _vocabulary(values: Sequence[str]) -> str:
    return "status IN (" + ", ".join(f"'{v}'" for v in values) + ")"


def _evaluation_statuses(values: Sequence[str]) -> None:
    name = op.f("ck_evaluations_evaluation_status")
    with op.batch_alter_table("evaluations") as batch:
        batch.drop_constraint(name, type_="check")
        batch.create_check_constraint(name, _vocabulary(values))


def upgrade() -> None:
    op.execute("DELETE FROM evaluations WHERE status NOT IN ('done', 'failed')")
    _evaluation_statuses(AFTER)


def downgrade() -> None:
    _evaluation_statuses(BEFORE)
