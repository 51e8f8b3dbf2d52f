"""Schemathesis hooks of the API's contract tests (SCHEMATHESIS_HOOKS=<this module>).

Every valid Idempotency-Key schemathesis generates is made unique: a key reused with
another body is a 422 by design (a rule across requests no schema can state), and
hypothesis draws short keys such as "0" again and again. Invalid keys are kept, so their
bounds are still tested.

The runs of GAITLAB_TEST_SEEDED_RUNS (comma-separated ids: a finished, a paused and a
cancelled run, tests.api.seed.Seeder.every_state) are what a GET's valid `run_id` draws
besides its own value, so reads reach the states only a pause or a cancel makes. Writes
keep their drawn ids: a seeded run stays in its state for the whole run.
"""

from __future__ import annotations

import os
import re
import uuid
from typing import Any

import schemathesis
from hypothesis import strategies as st

HEADER = "Idempotency-Key"
SEEDED = "GAITLAB_TEST_SEEDED_RUNS"
_VALID = re.compile(r"[\x21-\x7e]{1,200}")
_RUN_IDS = range(1, 2**31)  # api.deps.RunId


def fresh_key(case: Any) -> None:
    headers = case.headers or {}
    key = headers.get(HEADER)
    if isinstance(key, str) and _VALID.fullmatch(key):
        headers[HEADER] = f"{uuid.uuid4()}"


@schemathesis.hook
def before_call(context: Any, case: Any, kwargs: Any) -> None:
    fresh_key(case)


def seeded_runs(path_parameters: dict[str, Any] | None, method: str) -> st.SearchStrategy[Any]:
    """The parameters as drawn, or with a seeded run's id for a GET's valid `run_id`."""
    seeded = [int(i) for i in os.environ.get(SEEDED, "").split(",") if i]
    run_id = (path_parameters or {}).get("run_id")
    valid = isinstance(run_id, int) and not isinstance(run_id, bool) and run_id in _RUN_IDS
    if not seeded or method.upper() != "GET" or not valid:
        return st.just(path_parameters)
    drawn = dict(path_parameters or {})
    return st.sampled_from([run_id, *seeded]).map(lambda i: {**drawn, "run_id": i})


@schemathesis.hook
def flatmap_path_parameters(context: Any, path_parameters: dict[str, Any] | None) -> Any:
    operation = context.operation
    return seeded_runs(path_parameters, operation.method if operation is not None else "")
