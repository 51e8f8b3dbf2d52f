"""The errors of the evolution package, one class per kind of failure the caller can act on."""

from __future__ import annotations

from typing import Any

from body.exceptions import GaitlabError

__all__ = [
    "EngineError",
    "EvolutionError",
    "InvalidTreeError",
    "ProgramSyntaxError",
    "SyncSpecError",
    "UnknownFunctionSetError",
]


class EvolutionError(GaitlabError):
    """Base class of every error raised by the evolution package."""


class UnknownFunctionSetError(EvolutionError, KeyError):
    """A function set name that is not registered."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class InvalidTreeError(EvolutionError, ValueError):
    """A prefix array that is not a well-formed tree over its function set."""


class ProgramSyntaxError(EvolutionError, ValueError):
    """LISP text that does not parse; carries the 1-based line and column of the fault."""

    def __init__(self, reason: str, *, line: int, column: int) -> None:
        self.reason = reason
        self.line = line
        self.column = column
        super().__init__(f"line {line}, column {column}: {reason}")

    def __reduce__(self) -> tuple[Any, ...]:
        # Keyword-only arguments defeat Exception's pickling; errors cross process pools.
        return (_rebuild, (type(self), self.reason, {"line": self.line, "column": self.column}))


class SyncSpecError(EvolutionError, ValueError):
    """A malformed `dir:phase,...` synchronisation spec; carries the 1-based column."""

    def __init__(self, reason: str, *, column: int) -> None:
        self.reason = reason
        self.column = column
        super().__init__(f"column {column}: {reason}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (type(self), self.reason, {"column": self.column}))


class EngineError(EvolutionError, RuntimeError):
    """The ask/tell protocol was broken (unknown or missing ids, bad values, bad state)."""


def _rebuild(cls: type[Exception], reason: str, fields: dict[str, int]) -> Exception:
    return cls(reason, **fields)
