"""Alembic migrations run programmatically: no alembic.ini needed, safe from many processes."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Connection, func, select

from db.engine import SQLITE_BEGIN, make_engine, normalise_url

__all__ = [
    "MIGRATIONS_DIR",
    "alembic_config",
    "current",
    "downgrade",
    "head",
    "revision",
    "upgrade",
]

MIGRATIONS_DIR = Path(__file__).resolve().parent / "migrations"

# Key of the PostgreSQL advisory lock held while migrating (any fixed 64-bit number).
_PG_LOCK_KEY = 0x6761_6974_6C61_62  # "gaitlab"


def alembic_config(url: str | None = None) -> Config:
    """The Alembic configuration that an alembic.ini would hold, built in code."""
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    # Files named like versions/0002_add_thing.py, in the order of their numbers.
    config.set_main_option("file_template", "%%(rev)s_%%(slug)s")
    config.set_main_option("path_separator", "os")
    if url is not None:
        # ConfigParser interpolation would read a "%" in a password as a reference.
        config.set_main_option("sqlalchemy.url", normalise_url(url).replace("%", "%%"))
    return config


def _locked(connection: Connection) -> None:
    # On SQLite the transaction's BEGIN IMMEDIATE already serialises migrators.
    if connection.dialect.name == "postgresql":
        connection.execute(select(func.pg_advisory_xact_lock(_PG_LOCK_KEY)))


def _run(url: str, action: str, revision: str) -> None:
    engine = make_engine(url)
    try:
        with engine.connect() as connection, connection.begin():
            _locked(connection)
            config = alembic_config(url)
            config.attributes["connection"] = connection
            if action == "upgrade":
                command.upgrade(config, revision)
            else:
                command.downgrade(config, revision)
    finally:
        engine.dispose()


def upgrade(url: str, *, revision: str = "head") -> None:
    """Migrate the database at `url` up to `revision`, in one locked transaction.

    Several processes may call it at once: the first migrates, the others wait for the
    lock and then find nothing to do.
    """
    _run(url, "upgrade", revision)


def downgrade(url: str, *, revision: str) -> None:
    """Migrate down to `revision` ("base" drops everything)."""
    _run(url, "downgrade", revision)


def current(url: str) -> str | None:
    """The database's revision, or None for a database never migrated."""
    engine = make_engine(url)
    try:
        with engine.connect().execution_options(**{SQLITE_BEGIN: "DEFERRED"}) as connection:
            return MigrationContext.configure(connection).get_current_revision()
    finally:
        engine.dispose()


def head() -> str:
    """The newest revision the shipped migrations know."""
    revision = ScriptDirectory.from_config(alembic_config()).get_current_head()
    if revision is None:
        raise RuntimeError(f"no migrations found in {MIGRATIONS_DIR}")
    return revision


def revision(url: str, *, message: str, autogenerate: bool = True) -> Path:
    """Write the next migration (0002, 0003, ...) into db/migrations/versions.

    With `autogenerate`, its body is the difference between the models and the database
    at `url`, which must be at head. Read and edit the file before committing it.
    """
    next_id = f"{int(head()) + 1:04d}"
    script = command.revision(
        alembic_config(url), message=message, autogenerate=autogenerate, rev_id=next_id
    )
    if script is None or isinstance(script, list):
        raise RuntimeError("alembic wrote no single revision")
    return Path(script.path)
