"""Settings from the environment (pydantic-settings), built in entry points only."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "load_settings"]


class Settings(BaseSettings):
    """Process configuration; every field can be set by its environment variable."""

    # Only the aliases are read: with populate_by_name, `home` would come from $HOME.
    model_config = SettingsConfigDict(env_file=".env", extra="ignore")

    home: Path = Field(Path("var"), alias="GAITLAB_HOME", description="data folder")
    database_url: str | None = Field(None, alias="DATABASE_URL")
    redis_url: str | None = Field(None, alias="REDIS_URL")
    api_token: str | None = Field(None, alias="GAITLAB_API_TOKEN")
    api_url: str = Field("http://127.0.0.1:8000", alias="GAITLAB_API")
    queue: str = Field("gaitlab", alias="GAITLAB_QUEUE")
    local_workers: int = Field(
        0,
        alias="GAITLAB_LOCAL_WORKERS",
        ge=0,
        le=256,
        description="local pool size; 0 = one per core",
    )
    lease_seconds: float = Field(30.0, alias="GAITLAB_LEASE_SECONDS", gt=1, le=3600)
    heartbeat_seconds: float = Field(5.0, alias="GAITLAB_HEARTBEAT_SECONDS", gt=0.1, le=600)
    poll_seconds: float = Field(0.2, alias="GAITLAB_POLL_SECONDS", gt=0.01, le=60)
    db_retry_seconds: float = Field(
        10.0,
        alias="GAITLAB_DB_RETRY_SECONDS",
        gt=0.01,
        le=600,
        description="the longest wait between two tries of a coordinator's database call "
        "while the database is unreachable (it waits as long as the outage lasts)",
    )

    @property
    def database(self) -> str:
        """The database URL: DATABASE_URL, else SQLite in the data folder."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.home / 'gaitlab.db').as_posix()}"


def load_settings(**overrides: object) -> Settings:
    return Settings(**overrides)  # type: ignore[arg-type]
