"""Every query of the system of record, keyword-only; None means "not found".

Queries never commit: run them inside `db.engine.write_session(...)` (anything that may
write) or `db.engine.read_session(...)` (reads); the `with` block is the transaction.
Domain violations raise `db.exceptions.IllegalTransition` / `LeaseLost`.
"""

from __future__ import annotations

from db.artifacts import get_artifact, put_artifact
from db.evaluations import (
    cache_fitness_many,
    cache_get_many,
    cache_put_many,
    cache_replace_many,
    count_evaluations,
    evaluations_of_run,
    kept_evaluations,
    record_evaluations,
    serve_from_cache,
)
from db.exports import iter_evaluations, iter_generations
from db.generations import (
    commit_generation,
    generations_since,
    get_champion,
    individuals_of,
    latest_engine_state,
)
from db.runs import (
    TRANSITIONS,
    Action,
    RunFilter,
    claim_run,
    count_runs,
    create_run,
    create_run_once,
    delete_run,
    delete_runs,
    get_run,
    get_run_by_idempotency_key,
    list_runs,
    release_run,
    renew_lease,
    request_status_change,
    runs_by_status,
    set_run_labels,
)

__all__ = [
    "TRANSITIONS",
    "Action",
    "RunFilter",
    "cache_fitness_many",
    "cache_get_many",
    "cache_put_many",
    "cache_replace_many",
    "claim_run",
    "commit_generation",
    "count_evaluations",
    "count_runs",
    "create_run",
    "create_run_once",
    "delete_run",
    "delete_runs",
    "evaluations_of_run",
    "generations_since",
    "get_artifact",
    "get_champion",
    "get_run",
    "get_run_by_idempotency_key",
    "individuals_of",
    "kept_evaluations",
    "iter_evaluations",
    "iter_generations",
    "latest_engine_state",
    "list_runs",
    "put_artifact",
    "record_evaluations",
    "release_run",
    "renew_lease",
    "request_status_change",
    "runs_by_status",
    "serve_from_cache",
    "set_run_labels",
]
