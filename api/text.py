"""Text the database can store: request strings without NUL or lone surrogates.

PostgreSQL's text and JSON types refuse U+0000 ("text fields cannot contain NUL (0x00)
bytes") and UTF-8 cannot encode a lone surrogate (`"\\ud800"` is valid JSON): either would
be a 500 at the INSERT. These types refuse them at validation, a 422 naming the field.
"""

from __future__ import annotations

import re
from typing import Annotated, Any

from pydantic import AfterValidator, GetJsonSchemaHandler, JsonValue
from pydantic_core import PydanticCustomError

__all__ = ["NO_NUL", "NoNulPattern", "StorableJson", "StoredText", "storable"]

_UNSTORABLE = re.compile("[\x00\ud800-\udfff]")
# What the schema can say of it (JSON Schema's regex cannot name a lone surrogate, and a
# JSON generator does not make one unless asked): no NUL.
NO_NUL = "^[^\\x00]*$"


def _problem(value: str) -> str | None:
    found = _UNSTORABLE.search(value)
    if found is None:
        return None
    char = found.group()
    what = "a NUL character" if char == "\x00" else f"a lone surrogate (U+{ord(char):04X})"
    return f"{what} at position {found.start()}"


def _first(value: Any, path: str) -> tuple[str, str] | None:
    """(where, what) of the first string (key or value) the database cannot store."""
    if isinstance(value, str):
        problem = _problem(value)
        return (path, problem) if problem else None
    if isinstance(value, dict):
        for key, item in value.items():
            where = f"{path}.{key}" if path else str(key)
            if isinstance(key, str) and (problem := _problem(key)):
                return (where, f"its key has {problem}")
            if found := _first(item, where):
                return found
    elif isinstance(value, list | tuple):
        for index, item in enumerate(value):
            if found := _first(item, f"{path}[{index}]" if path else f"[{index}]"):
                return found
    return None


def storable(value: Any) -> Any:
    """`value` unchanged, or a 422 error naming the first text the database cannot store."""
    found = _first(value, "")
    if found is None:
        return value
    where, what = found
    at = f" (at {where})" if where else ""
    raise PydanticCustomError(
        "text_not_storable",
        "text cannot contain NUL characters or lone surrogates: found {what}{at}",
        {"what": what, "at": at},
    )


class NoNulPattern:
    """Documents the rule in the JSON schema as a `pattern` (the validator enforces it)."""

    def __get_pydantic_json_schema__(self, schema: Any, handler: GetJsonSchemaHandler) -> Any:
        out = handler(schema)
        out.setdefault("pattern", NO_NUL)
        return out


StoredText = Annotated[str, AfterValidator(storable), NoNulPattern()]
StorableJson = Annotated[JsonValue, AfterValidator(storable)]
