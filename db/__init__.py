"""The system of record: SQLAlchemy models, sessions, queries and migrations."""
