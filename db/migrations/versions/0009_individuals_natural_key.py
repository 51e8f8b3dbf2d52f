"""individuals keyed by (run_id, generation, population, idx): no surrogate id

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-24 02:00:00

An individual was keyed twice: by a surrogate BIGINT id nothing reads, and by the unique
(run_id, generation, population, idx) that every query of a population goes through. The
unique key becomes the primary key and the id goes, with its index: 8 bytes a row and an
index entry (about 35 bytes a row on PostgreSQL) fewer. SQLite rebuilds the table WITHOUT
ROWID, its rows in the key's b-tree (one tree instead of two); nothing refers to
individuals. Down, the id comes back, numbered anew.
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0009"
down_revision: str | Sequence[str] | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

KEY = ("run_id", "generation", "population", "idx")
UNIQUE = "uq_individuals_run_id_generation_population_idx"
# The columns but the id, in the table's order.
COLUMNS = (*KEY, "program", "size", "depth", "fitness", "link", "birth_generation")
SQLITE_TABLE = """
CREATE TABLE individuals_keyed (
    run_id INTEGER NOT NULL,
    generation INTEGER NOT NULL,
    population VARCHAR(1) NOT NULL,
    idx INTEGER NOT NULL,
    program BLOB NOT NULL,
    size INTEGER,
    depth INTEGER,
    fitness DOUBLE,
    link INTEGER,
    birth_generation INTEGER,
    CONSTRAINT pk_individuals PRIMARY KEY (run_id, generation, population, idx),
    CONSTRAINT ck_individuals_population CHECK (population IN ('f', 's')),
    CONSTRAINT fk_individuals_run_id_runs FOREIGN KEY(run_id) REFERENCES runs (id)
        ON DELETE CASCADE
) WITHOUT ROWID
"""


def upgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.drop_constraint(UNIQUE, "individuals", type_="unique")
        op.drop_constraint("pk_individuals", "individuals", type_="primary")
        op.drop_column("individuals", "id")
        op.create_primary_key("pk_individuals", "individuals", list(KEY))
        return
    columns = ", ".join(COLUMNS)
    op.execute(SQLITE_TABLE)
    op.execute(f"INSERT INTO individuals_keyed ({columns}) SELECT {columns} FROM individuals")
    op.drop_table("individuals")
    op.rename_table("individuals_keyed", "individuals")


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.drop_constraint("pk_individuals", "individuals", type_="primary")
        op.execute("ALTER TABLE individuals ADD COLUMN id BIGSERIAL")
        op.create_primary_key("pk_individuals", "individuals", ["id"])
        op.create_unique_constraint(UNIQUE, "individuals", list(KEY))
        return
    # The table of 0008: its id an INTEGER PRIMARY KEY, numbered as the rows go in.
    columns = ", ".join(COLUMNS)
    op.execute(
        SQLITE_TABLE.replace("WITHOUT ROWID", "")
        .replace(
            "run_id INTEGER NOT NULL,", "id INTEGER NOT NULL,\n    run_id INTEGER NOT NULL,", 1
        )
        .replace(
            "PRIMARY KEY (run_id, generation, population, idx)",
            f"PRIMARY KEY (id),\n    CONSTRAINT {UNIQUE} UNIQUE ({', '.join(KEY)})",
        )
    )
    op.execute(
        f"INSERT INTO individuals_keyed ({columns}) SELECT {columns} FROM individuals "
        f"ORDER BY {', '.join(KEY)}"
    )
    op.drop_table("individuals")
    op.rename_table("individuals_keyed", "individuals")
