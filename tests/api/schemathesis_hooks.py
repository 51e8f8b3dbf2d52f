"""Schemathesis hooks of the API's contract tests (SCHEMATHESIS_HOOKS=<this module>).

Every valid Idempotency-Key schemathesis generates is made unique: a key reused with
another body is a 422 by design (a rule across requests no schema can state), and
hypothesis draws short keys such as "0" again and again. Invalid keys are kept, so their
bounds are still tested.
"""

from __future__ import annotations

import re
import uuid
from typing import Any

import schemathesis

HEADER = "Idempotency-Key"
_VALID = re.compile(r"[\x21-\x7e]{1,200}")


def fresh_key(case: Any) -> None:
    headers = case.headers or {}
    key = headers.get(HEADER)
    if isinstance(key, str) and _VALID.fullmatch(key):
        headers[HEADER] = f"{uuid.uuid4()}"


@schemathesis.hook
def before_call(context: Any, case: Any, kwargs: Any) -> None:
    fresh_key(case)
