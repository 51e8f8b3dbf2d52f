"""The record of one health probe, shared by the database, queue and API checks."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TIMEOUT", "Check"]

TIMEOUT = 3.0  # seconds a probe may take; Docker's own healthcheck timeout is the outer bound


@dataclass(frozen=True)
class Check:
    """One probe: whether it passed and a line saying what was seen.

    The line does not name what was probed (its URL): the caller knows, and decides
    whether to show it (the CLI does; the API's public /healthz does not).
    """

    ok: bool
    detail: str

    @classmethod
    def failed(cls, error: BaseException) -> Check:
        """A failed probe: the error's type and its message, on one line."""
        text = " ".join(str(error).split())  # drivers' messages span several lines
        return cls(False, f"{type(error).__name__}: {text[:300]}")
