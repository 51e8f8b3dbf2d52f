"""initial schema: runs, generations, individuals, evaluations, cache, champions, states, artifacts

Revision ID: 0001
Revises:
Create Date: 2026-12-14 20:30:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.schema import SchemaItem

revision: str = "0001"
down_revision: str | Sequence[str] | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# Frozen copies of the model's vocabularies: a later change gets its own migration.
RUN_STATUSES = ("queued", "running", "paused", "cancelled", "finished", "failed")
EVALUATION_STATUSES = ("pending", "queued", "done", "failed")
ARTIFACT_STATUSES = ("rendering", "ready", "failed")


def _timestamp(name: str, *, nullable: bool = False) -> sa.Column[object]:
    return sa.Column(name, sa.DateTime(timezone=True), nullable=nullable)


def _status(table: str, constraint: str, values: Sequence[str]) -> list[SchemaItem]:
    listed = ", ".join(f"'{v}'" for v in values)
    return [
        sa.Column("status", sa.String(16), nullable=False),
        sa.CheckConstraint(f"status IN ({listed})", name=op.f(f"ck_{table}_{constraint}")),
    ]


def _run_fk(table: str) -> list[SchemaItem]:
    return [
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(
            ["run_id"], ["runs.id"], name=op.f(f"fk_{table}_run_id_runs"), ondelete="CASCADE"
        ),
    ]


def upgrade() -> None:
    op.create_table(
        "runs",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("preset", sa.String(64), nullable=True),
        sa.Column("config", sa.JSON(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        *_status("runs", "run_status", RUN_STATUSES),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("generations_total", sa.Integer(), nullable=False),
        sa.Column("best_fitness", sa.Double(), nullable=True),
        sa.Column("evaluations_done", sa.Integer(), nullable=False),
        sa.Column("cache_hits", sa.Integer(), nullable=False),
        sa.Column("eval_seconds", sa.Double(), nullable=False),
        _timestamp("created_at"),
        _timestamp("updated_at"),
        _timestamp("started_at", nullable=True),
        _timestamp("finished_at", nullable=True),
        sa.Column("lease_owner", sa.String(200), nullable=True),
        _timestamp("lease_expires_at", nullable=True),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_runs")),
    )
    op.create_index(op.f("ix_runs_status"), "runs", ["status"])

    op.create_table(
        "generations",
        *_run_fk("generations"),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("stats", sa.JSON(), nullable=False),
        *(
            sa.Column(name, sa.Double(), nullable=True)
            for name in ("best_f", "mean_f", "worst_f", "best_s", "mean_s", "worst_s")
        ),
        sa.Column("tree_size_mean", sa.Double(), nullable=True),
        sa.Column("evaluations", sa.Integer(), nullable=False),
        sa.Column("cache_hits", sa.Integer(), nullable=False),
        sa.Column("seconds", sa.Double(), nullable=False),
        _timestamp("created_at"),
        sa.PrimaryKeyConstraint("run_id", "generation", name=op.f("pk_generations")),
    )

    op.create_table(
        "individuals",
        sa.Column("id", sa.BigInteger().with_variant(sa.Integer(), "sqlite"), nullable=False),
        *_run_fk("individuals"),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("population", sa.String(1), nullable=False),
        sa.Column("idx", sa.Integer(), nullable=False),
        sa.Column("program", sa.Text(), nullable=False),
        sa.Column("size", sa.Integer(), nullable=True),
        sa.Column("depth", sa.Integer(), nullable=True),
        sa.Column("fitness", sa.Double(), nullable=True),
        sa.Column("link", sa.Integer(), nullable=True),
        sa.Column("birth_generation", sa.Integer(), nullable=True),
        sa.CheckConstraint("population IN ('f', 's')", name=op.f("ck_individuals_population")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_individuals")),
        sa.UniqueConstraint(
            "run_id",
            "generation",
            "population",
            "idx",
            name=op.f("uq_individuals_run_id_generation_population_idx"),
        ),
    )

    op.create_table(
        "evaluations",
        sa.Column("id", sa.String(100), nullable=False),
        *_run_fk("evaluations"),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("request_id", sa.String(100), nullable=False),
        sa.Column("cache_key", sa.String(64), nullable=False),
        sa.Column("payload", sa.JSON(), nullable=False),
        *_status("evaluations", "evaluation_status", EVALUATION_STATUSES),
        sa.Column("cached", sa.Boolean(), nullable=False),
        sa.Column("fitness", sa.Double(), nullable=True),
        sa.Column("result", sa.JSON(), nullable=True),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("worker", sa.String(200), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        _timestamp("enqueued_at", nullable=True),
        _timestamp("finished_at", nullable=True),
        sa.Column("seconds", sa.Double(), nullable=True),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_evaluations")),
    )
    op.create_index(op.f("ix_evaluations_cache_key"), "evaluations", ["cache_key"])
    op.create_index(op.f("ix_evaluations_run_id_status"), "evaluations", ["run_id", "status"])

    op.create_table(
        "cache",
        sa.Column("key", sa.String(64), nullable=False),
        sa.Column("fitness", sa.Double(), nullable=False),
        sa.Column("result", sa.JSON(), nullable=True),
        _timestamp("created_at"),
        sa.PrimaryKeyConstraint("key", name=op.f("pk_cache")),
    )

    op.create_table(
        "champions",
        *_run_fk("champions"),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("fitness", sa.Double(), nullable=False),
        sa.Column("programs", sa.JSON(), nullable=False),
        sa.Column("function_set", sa.String(64), nullable=False),
        sa.Column("sync", sa.JSON(), nullable=False),
        sa.Column("result", sa.JSON(), nullable=True),
        _timestamp("updated_at"),
        sa.PrimaryKeyConstraint("run_id", name=op.f("pk_champions")),
    )

    op.create_table(
        "engine_states",
        *_run_fk("engine_states"),
        sa.Column("generation", sa.Integer(), nullable=False),
        sa.Column("state", sa.LargeBinary(), nullable=False),
        _timestamp("created_at"),
        sa.PrimaryKeyConstraint("run_id", "generation", name=op.f("pk_engine_states")),
    )

    op.create_table(
        "artifacts",
        *_run_fk("artifacts"),
        sa.Column("kind", sa.String(32), nullable=False),
        *_status("artifacts", "artifact_status", ARTIFACT_STATUSES),
        sa.Column("data", sa.LargeBinary(), nullable=True),
        sa.Column("media_type", sa.String(100), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        _timestamp("updated_at"),
        sa.PrimaryKeyConstraint("run_id", "kind", name=op.f("pk_artifacts")),
    )


def downgrade() -> None:
    for table in (
        "artifacts",
        "engine_states",
        "champions",
        "cache",
        "evaluations",
        "individuals",
        "generations",
    ):
        op.drop_table(table)
    op.drop_index(op.f("ix_runs_status"), table_name="runs")
    op.drop_table("runs")
