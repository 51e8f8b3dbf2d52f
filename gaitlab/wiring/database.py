"""Open a database: migrate it to the newest schema, return its sessionmaker."""

from __future__ import annotations

from sqlalchemy.orm import Session, sessionmaker

__all__ = ["open_database"]


def open_database(url: str) -> sessionmaker[Session]:
    """Migrate the database at `url` to the newest schema and return a sessionmaker."""
    from db.engine import make_engine, make_sessionmaker
    from db.migrate import upgrade

    upgrade(url)
    return make_sessionmaker(make_engine(url))
