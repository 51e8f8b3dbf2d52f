"""Test helpers for db/: a database handle and small builders of runs and generations."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import Engine, func, select
from sqlalchemy.orm import Session, sessionmaker

from db import queries
from db.engine import make_engine, make_sessionmaker, read_session, write_session
from db.models import Base, Run

__all__ = [
    "Db",
    "champion",
    "commit",
    "count",
    "get_run",
    "individuals",
    "new_run",
    "open_db",
    "running_run",
]


@dataclass
class Db:
    url: str
    engine: Engine
    factory: sessionmaker[Session]

    @property
    def dialect(self) -> str:
        return self.engine.dialect.name

    @contextmanager
    def write(self) -> Iterator[Session]:
        with write_session(self.factory) as session:
            yield session

    @contextmanager
    def read(self) -> Iterator[Session]:
        with read_session(self.factory) as session:
            yield session


def open_db(url: str) -> Db:
    engine = make_engine(url)
    return Db(url=url, engine=engine, factory=make_sessionmaker(engine))


def count(db: Db, model: type[Base], **where: Any) -> int:
    with db.read() as session:
        stmt = select(func.count()).select_from(model)
        for name, value in where.items():
            stmt = stmt.where(getattr(model, name) == value)
        return int(session.scalar(stmt) or 0)


def new_run(db: Db, *, name: str = "run", generations_total: int = 10, **kw: Any) -> int:
    with db.write() as session:
        run = queries.create_run(
            session=session,
            name=name,
            config={"preset": "demo", "population": {"f": 8, "s": 4}, "seed": 12345678901},
            generations_total=generations_total,
            **kw,
        )
        return run.id


def running_run(db: Db, *, owner: str = "coord-a", lease_seconds: float = 60.0) -> int:
    """A fresh run claimed by `owner` (the only queued run in a fresh database)."""
    run_id = new_run(db)
    with db.write() as session:
        run = queries.claim_run(session=session, owner=owner, lease_seconds=lease_seconds)
        assert run is not None and run.id == run_id
    return run_id


def individuals(n_f: int = 8, n_s: int = 4, *, generation: int = 0) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = [
        {
            "population": "f",
            "idx": i,
            "program": f"(+ x {i}.5)",
            "size": 3 + i % 5,
            "depth": 2,
            "fitness": 10.0 - i * 0.1,
            "link": i % n_s,
            "birth_generation": generation,
        }
        for i in range(n_f)
    ]
    rows += [
        {
            "population": "s",
            "idx": j,
            "program": f'{{"reversed": [false, true, false, true], "phases": [0, {j}, 0, 0]}}',
            "size": 8,
            "depth": 1,
            "fitness": 9.0 + j,
            "link": 2,
            "birth_generation": 0,
        }
        for j in range(n_s)
    ]
    return rows


def champion(fitness: float, *, generation: int | None = None) -> dict[str, Any]:
    data: dict[str, Any] = {
        "fitness": fitness,
        "programs": ["(sin x)", "(cos x)", "(* x 0.5)"],
        "function_set": "basic-v1",
        "sync": {"reversed": [False, True, False, True], "phases": [0.0, 0.5, 0.25, 0.75]},
        "result": {"distance": 1.5, "trajectory": [[0.0, 0.0, 0.0, 0.1]]},
    }
    if generation is not None:
        data["generation"] = generation
    return data


def commit(
    db: Db,
    run_id: int,
    generation: int,
    *,
    owner: str = "coord-a",
    best: float | None = None,
    n_f: int = 8,
    n_s: int = 4,
    now: datetime | None = None,
    **kw: Any,
) -> bool:
    """commit_generation with plausible content, in its own write session."""
    best = 5.0 - generation * 0.1 if best is None else best
    args: dict[str, Any] = {
        "stats": {"best_f": best, "mean_f": best + 2, "worst_f": best + 4, "tree_size_mean": 7.5},
        "individuals": individuals(n_f, n_s, generation=generation),
        "champion": champion(best),
        "engine_state": {"generation": generation + 1, "rng": [generation, 2**63 - 1]},
        "evaluations": n_f,
        "cache_hits": 1,
        "eval_seconds": 2.5,
        "seconds": 1.25,
    }
    args.update(kw)
    with db.write() as session:
        return queries.commit_generation(
            session=session, run_id=run_id, owner=owner, generation=generation, now=now, **args
        )


def get_run(db: Db, run_id: int) -> Run:
    with db.read() as session:
        run = queries.get_run(session=session, run_id=run_id)
        assert run is not None
        return run
