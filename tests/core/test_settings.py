"""Settings come from the GAITLAB_* variables only."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.settings import load_settings


def test_home_is_not_taken_from_the_users_home(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("GAITLAB_HOME", raising=False)
    monkeypatch.delenv("DATABASE_URL", raising=False)
    monkeypatch.setenv("HOME", "/somewhere/else")
    monkeypatch.setenv("QUEUE", "not-this-one")
    settings = load_settings()
    assert settings.home == Path("var")
    assert settings.database == "sqlite:///var/gaitlab.db"
    assert settings.queue == "gaitlab"


def test_environment_variables_set_each_field(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GAITLAB_HOME", "/data")
    monkeypatch.setenv("GAITLAB_QUEUE", "q2")
    monkeypatch.setenv("REDIS_URL", "redis://r:6379/1")
    assert load_settings().database == "sqlite:////data/gaitlab.db"
    monkeypatch.setenv("DATABASE_URL", "postgresql://db/gaitlab")
    settings = load_settings()
    assert settings.database == "postgresql://db/gaitlab"
    assert (settings.queue, settings.redis_url) == ("q2", "redis://r:6379/1")
