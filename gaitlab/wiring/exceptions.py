"""Errors of the wiring: a part that cannot be built from the settings given."""

from __future__ import annotations

from body.exceptions import GaitlabError

__all__ = ["RunHeld", "WiringError"]


class WiringError(GaitlabError, ValueError):
    """A setting names no backend, or a backend lacks what it needs (REDIS_URL)."""


class RunHeld(GaitlabError, RuntimeError):
    """Another coordinator holds the run's lease."""
