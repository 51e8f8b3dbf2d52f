"""Process bodies for the concurrency tests: a coordinator-like writer and an API-like client.

They run in spawned processes, so they take a URL, open their own engine, and return plain
data (an error is returned as text, never raised across the process boundary).
"""

from __future__ import annotations

import time
import traceback
from typing import Any

from db import queries
from db.engine import make_engine, make_sessionmaker, read_session, write_session
from db.models import RunStatus
from tests.db.helpers import champion, individuals

__all__ = ["api_client", "claimer", "coordinator"]

EVALUATIONS_PER_GENERATION = 200


def coordinator(url: str, run_id: int, seconds: float) -> dict[str, Any]:
    """Claim the run and commit generations (evaluations, cache, results) until time is up."""
    engine = make_engine(url)
    factory = make_sessionmaker(engine)
    generations = 0
    try:
        with write_session(factory) as session:
            run = queries.claim_run(session=session, owner="coord", lease_seconds=60)
            assert run is not None and run.id == run_id, "the coordinator's run was not claimable"
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            g = generations
            rows: list[dict[str, Any]] = [
                {
                    "id": f"{run_id}:g{g:04d}.f.{i:04d}",
                    "run_id": run_id,
                    "generation": g,
                    "request_id": f"g{g:04d}.f.{i:04d}",
                    "cache_key": f"{g:032x}{i:032x}",
                    "payload": {"programs": ["(sin x)"] * 3, "phases": [0.0, 0.5, 0.25, 0.75]},
                }
                for i in range(EVALUATIONS_PER_GENERATION)
            ]
            with write_session(factory) as session:
                hits, _ = queries.serve_from_cache(session=session, rows=rows)
                assert not hits
            with write_session(factory) as session:
                queries.record_evaluations(
                    session=session,
                    rows=[{**r, "fitness": 1.0, "worker": "w", "seconds": 0.01} for r in rows],
                )
                queries.cache_put_many(
                    session=session, rows=[{"key": r["cache_key"], "fitness": 1.0} for r in rows]
                )
            with write_session(factory) as session:
                assert queries.renew_lease(
                    session=session, run_id=run_id, owner="coord", lease_seconds=60
                )
            with write_session(factory) as session:
                queries.commit_generation(
                    session=session,
                    run_id=run_id,
                    owner="coord",
                    generation=g,
                    stats={"best_f": 5.0 - g * 0.01},
                    individuals=individuals(300, 40, generation=g),
                    champion=champion(5.0 - g * 0.01),
                    engine_state={"g": g, "blob": "x" * 5000},
                    evaluations=EVALUATIONS_PER_GENERATION,
                    cache_hits=0,
                    eval_seconds=2.0,
                    seconds=0.1,
                )
            generations += 1
        return {"generations": generations, "error": None}
    except Exception:
        return {"generations": generations, "error": traceback.format_exc()}
    finally:
        engine.dispose()


def api_client(url: str, watched: int, seconds: float) -> dict[str, Any]:
    """Create runs and walk them through pause/resume/cancel, reading the watched run.

    Also reports the slowest write ("slowest", seconds): the time spent queueing for the
    SQLite write lock behind the coordinator.
    """
    engine = make_engine(url)
    factory = make_sessionmaker(engine)
    created: list[int] = []
    reads = 0
    slowest = 0.0
    try:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            started = time.monotonic()
            with write_session(factory) as session:
                run = queries.create_run(
                    session=session, name="api", config={}, generations_total=5
                )
                created.append(run.id)
            slowest = max(slowest, time.monotonic() - started)
            for action in ("pause", "resume", "cancel"):
                started = time.monotonic()
                with write_session(factory) as session:
                    queries.request_status_change(session=session, run_id=run.id, action=action)
                slowest = max(slowest, time.monotonic() - started)
            with read_session(factory) as session:
                watched_run = queries.get_run(session=session, run_id=watched)
                assert watched_run is not None
                queries.generations_since(session=session, run_id=watched, since=-1)
                queries.evaluations_of_run(session=session, run_id=watched, limit=50)
                queries.get_champion(session=session, run_id=watched)
                queries.list_runs(session=session, limit=20)
                queries.runs_by_status(session=session)
                reads += 1
        return {"created": created, "reads": reads, "slowest": slowest, "error": None}
    except Exception:
        error = traceback.format_exc()
        return {"created": created, "reads": reads, "slowest": slowest, "error": error}
    finally:
        engine.dispose()


def claimer(url: str, owner: str, start_at: float) -> list[int]:
    """Claim runs until none is left; starts at the same wall-clock instant as its peers."""
    engine = make_engine(url)
    factory = make_sessionmaker(engine)
    claimed: list[int] = []
    try:
        time.sleep(max(0.0, start_at - time.time()))
        while True:
            with write_session(factory) as session:
                run = queries.claim_run(session=session, owner=owner, lease_seconds=60)
                if run is None:
                    return claimed
                assert run.status == RunStatus.RUNNING
                claimed.append(run.id)
    finally:
        engine.dispose()
