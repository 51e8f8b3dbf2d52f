"""Settings of the API process: the shared Settings plus what only the API reads."""

from __future__ import annotations

from pydantic import Field

from core.settings import Settings

__all__ = ["ApiSettings", "api_settings"]


class ApiSettings(Settings):
    """Settings, plus CORS, the request body limit and the /evaluate timeout."""

    cors_origins: str | None = Field(
        None,
        alias="GAITLAB_CORS_ORIGINS",
        description="comma-separated origins allowed by CORS; unset = no CORS at all",
    )
    max_body_bytes: int = Field(
        1 << 20, alias="GAITLAB_API_MAX_BODY", ge=1024, le=64 << 20, description="request bodies"
    )
    evaluate_timeout: float = Field(
        120.0, alias="GAITLAB_EVALUATE_TIMEOUT", gt=0, le=3600, description="s for POST /evaluate"
    )
    local_jobs: int = Field(
        1, alias="GAITLAB_API_LOCAL_JOBS", ge=1, le=64, description="API process pool without Redis"
    )

    @property
    def cors_list(self) -> list[str]:
        return [o.strip() for o in (self.cors_origins or "").split(",") if o.strip()]


def api_settings(settings: Settings | None = None) -> ApiSettings:
    """ApiSettings from the environment, keeping whatever `settings` already says."""
    if isinstance(settings, ApiSettings):
        return settings
    if settings is None:
        return ApiSettings()
    return ApiSettings(**settings.model_dump(by_alias=True, exclude_unset=True))
