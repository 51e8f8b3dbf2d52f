"""Errors of the wiring: a part that cannot be built from the settings given."""

from __future__ import annotations

__all__ = ["RunHeld", "WiringError"]


class WiringError(ValueError):
    """A setting names no backend, or a backend lacks what it needs (REDIS_URL)."""


class RunHeld(RuntimeError):
    """Another coordinator holds the run's lease."""
