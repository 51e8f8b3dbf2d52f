"""Errors of the physics package."""

from __future__ import annotations

from body.exceptions import GaitlabError

__all__ = ["SimError", "TargetsError", "UnknownTaskError"]


class SimError(GaitlabError):
    """Base class of the errors sim raises on purpose."""


class TargetsError(SimError, ValueError):
    """A joint-target array of the wrong shape, type or with non-finite values."""


class UnknownTaskError(SimError, KeyError):
    """A task preset name that does not exist."""

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0]) if self.args else ""
