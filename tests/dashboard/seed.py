"""A long run written straight into the database, the way the coordinator commits one."""

from __future__ import annotations

import math

from db import queries
from db.engine import make_engine, make_sessionmaker, write_session
from db.migrate import upgrade
from tests.api.seed import CHAMPION, tiny_config

__all__ = ["OWNER", "seed_long_run"]

OWNER = "seeded-coordinator"


def _trajectory(steps: int = 101) -> list[list[float]]:
    """A crab-like path: sideways with a slight turn (thesis Fig. 7.7), [t, x, y, z]."""
    rows = []
    for k in range(steps):
        t = 10.0 * k / (steps - 1)
        rows.append([t, 0.02 * t * t, 0.16 * t + 0.02 * math.sin(3 * t), 0.125])
    return rows


def _stats(g: int, linked: int) -> dict[str, float | int]:
    best = 3.0 * math.exp(-g / 250) + 0.4
    return {
        "f_best": best,
        "f_mean": best * 1.8 + 0.2 * math.sin(g / 7),
        "f_worst": best * 4 + 40 * (g % 17 == 0),
        "s_best": best,
        "s_mean": best * 1.5,
        "s_worst": best * 3 + 1000 * (linked < 40),
        "size_mean": 12 + 20 * (1 - math.exp(-g / 300)),
        "size_max": 40 + g // 10,
        "s_linked": linked,
        "s_orphans": 40 - linked,
        "evaluations": 540,
    }


def seed_long_run(database_url: str, generations: int = 1000, *, total: int = 1200) -> int:
    """A running run holding `generations` committed generations and a champion."""
    upgrade(database_url)
    engine = make_engine(database_url)
    sessions = make_sessionmaker(engine)
    config = tiny_config(generations=total, name="long crab-walk", seed=11)
    try:
        with write_session(sessions) as session:
            run = queries.create_run(
                session=session,
                name=config.name,
                preset="crab-walk",
                config=config.model_dump(mode="json"),
                generations_total=total,
            )
            run_id = int(run.id)
        with write_session(sessions) as session:
            assert queries.claim_run(session=session, owner=OWNER, lease_seconds=3600)
        trajectory = _trajectory()
        champion = {
            "fitness": 0.41,
            "programs": CHAMPION["programs"],
            "function_set": CHAMPION["function_set"],
            "sync": {
                "representation": "rational",
                "genome": {},
                "reversed": CHAMPION["reversed"],
                "phases": CHAMPION["phases"],
                "spec": "+:0,+:1/2,-:1/4,-:3/4",
            },
            "result": {
                "status": "ok",
                "terms": {"distance": 0.33, "lateral": 0.05, "posture": 0.03, "drift": 0.0},
                "distance": 1.62,
                "distance_straight": 2.59,
                "mean_height": 0.124,
                "flipped": False,
                "trajectory": trajectory,
            },
        }
        with write_session(sessions) as session:
            for g in range(generations):
                linked = min(40, 8 + g // 20)
                queries.commit_generation(
                    session=session,
                    run_id=run_id,
                    owner=OWNER,
                    generation=g,
                    stats=_stats(g, linked),
                    individuals=[],
                    champion=champion if g == generations - 1 else None,
                    engine_state={"generation": g},
                    evaluations=540,
                    cache_hits=30 + g % 50,
                    eval_seconds=540 * 0.3,
                    seconds=12.0,
                    keep_states=1,
                )
        return run_id
    finally:
        engine.dispose()
