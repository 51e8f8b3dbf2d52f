"""Read queries the API needs that db.queries does not offer (aggregates for views, metrics).

Keyword-only and None/empty for "nothing", like db.queries; the lead may move them there.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import datetime

import numpy as np
from sqlalchemy import and_, func, or_, select
from sqlalchemy.orm import Session

from db.models import (
    Evaluation,
    EvaluationStatus,
    Generation,
    Individual,
    Run,
    RunStatus,
    Worker,
)

__all__ = [
    "count_evaluations_in",
    "driving_seconds",
    "evaluation_totals",
    "evaluations_by_status",
    "evaluations_by_worker",
    "linked_sync_stats",
    "live_leases",
    "unclaimed_runs",
]


def driving_seconds(*, session: Session, run_ids: Iterable[int]) -> dict[int, float]:
    """Wall seconds of each run's committed generations: the time a coordinator drove it."""
    ids = list(run_ids)
    if not ids:
        return {}
    stmt = (
        select(Generation.run_id, func.sum(Generation.seconds))
        .where(Generation.run_id.in_(ids))
        .group_by(Generation.run_id)
    )
    return {int(run_id): float(total or 0.0) for run_id, total in session.execute(stmt)}


def count_evaluations_in(*, session: Session, run_id: int, generation: int | None = None) -> int:
    stmt = select(func.count()).select_from(Evaluation).where(Evaluation.run_id == run_id)
    if generation is not None:
        stmt = stmt.where(Evaluation.generation == generation)
    return int(session.scalar(stmt) or 0)


def evaluation_totals(*, session: Session) -> tuple[int, int, float]:
    """(evaluations, cache hits, simulator seconds) summed over every run in the database."""
    row = session.execute(
        select(
            func.coalesce(func.sum(Run.evaluations_done), 0),
            func.coalesce(func.sum(Run.cache_hits), 0),
            func.coalesce(func.sum(Run.eval_seconds), 0.0),
        )
    ).one()
    return int(row[0]), int(row[1]), float(row[2])


def evaluations_by_worker(*, session: Session, names: Iterable[str]) -> dict[str, int]:
    """Evaluations each worker simulated (not served from the cache), by worker name."""
    wanted = list(names)
    if not wanted:
        return {}
    stmt = (
        select(Worker.name, func.count())
        .join(Evaluation, Evaluation.worker_id == Worker.id)
        .where(
            Worker.name.in_(wanted),
            Evaluation.cached.is_(False),
            Evaluation.status == EvaluationStatus.DONE,
        )
        .group_by(Worker.name)
    )
    counts = dict.fromkeys(wanted, 0)
    for worker, count in session.execute(stmt):
        counts[str(worker)] = int(count)
    return counts


def evaluations_by_status(*, session: Session) -> dict[EvaluationStatus, int]:
    """How many evaluations are in each status, over every run (every status, 0 included).

    Read from two counts the indexes answer (a row is done or failed): every row, through
    the primary key, and the failed ones, through their partial index."""
    total = int(session.scalar(select(func.count()).select_from(Evaluation)) or 0)
    failed = int(
        session.scalar(
            select(func.count())
            .select_from(Evaluation)
            .where(Evaluation.status == EvaluationStatus.FAILED)
        )
        or 0
    )
    return {EvaluationStatus.DONE: total - failed, EvaluationStatus.FAILED: failed}


def linked_sync_stats(
    *, session: Session, run_id: int, first: int, last: int
) -> dict[int, tuple[float, float]]:
    """(mean, worst) of the EA-s fitness over the genomes some EA-f individual
    links to, per generation first..last, from the stored populations.

    An orphan's fitness is its remembered best plus the orphan penalty (sync.orphan_penalty,
    1000 by default): averaged in, the mean and the worst say more about the penalty than about the
    population. A generation without stored individuals is left out.
    """
    links = (
        select(Individual.generation, Individual.link)
        .where(
            Individual.run_id == run_id,
            Individual.population == "f",
            Individual.generation.between(first, last),
            Individual.link.is_not(None),
        )
        .distinct()
        .subquery()
    )
    # The values, not SQL's AVG: PostgreSQL and SQLite sum in different orders and
    # precisions, and the same run must read the same on both. numpy's mean over the
    # population in index order is how evolution.stats takes the engine's own mean.
    stmt = (
        select(Individual.generation, Individual.fitness)
        .join(
            links,
            and_(links.c.generation == Individual.generation, links.c.link == Individual.idx),
        )
        .where(
            Individual.run_id == run_id,
            Individual.population == "s",
            Individual.generation.between(first, last),
            Individual.fitness.is_not(None),
        )
        .order_by(Individual.generation, Individual.idx)
    )
    by_generation: dict[int, list[float]] = {}
    for generation, fitness in session.execute(stmt):
        by_generation.setdefault(int(generation), []).append(float(fitness))
    return {g: (float(np.mean(values)), max(values)) for g, values in by_generation.items()}


def live_leases(*, session: Session, now: datetime) -> list[Run]:
    """Running runs whose coordinator's lease has not expired: the coordinators alive."""
    stmt = (
        select(Run)
        .where(Run.status == RunStatus.RUNNING, Run.lease_expires_at > now)
        .order_by(Run.id)
    )
    return list(session.scalars(stmt))


def unclaimed_runs(*, session: Session, before: datetime) -> list[Run]:
    """Runs no coordinator has taken since `before`: queued since then (an idle coordinator
    claims within a poll), or running on a lease that expired by then (its coordinator
    died and none took the run over). Oldest first."""
    stmt = (
        select(Run)
        .where(
            or_(
                and_(Run.status == RunStatus.QUEUED, Run.updated_at < before),
                and_(
                    Run.status == RunStatus.RUNNING,
                    or_(
                        Run.lease_expires_at < before,
                        and_(Run.lease_expires_at.is_(None), Run.updated_at < before),
                    ),
                ),
            )
        )
        .order_by(Run.created_at, Run.id)
        .limit(100)
    )
    return list(session.scalars(stmt))
