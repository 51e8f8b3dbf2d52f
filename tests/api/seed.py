"""Runs in the states the API shows, made the way the coordinator makes them (db.queries)."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from core.config import ExperimentConfig
from core.keys import cache_key, setup_digest
from core.presets import build_preset
from core.records import EvaluationSetup
from db import queries
from db.engine import write_session
from tests.api.series import seeded_generation

__all__ = ["CHAMPION", "TINY", "Seeder", "tiny_config"]

TINY: dict[str, Any] = {
    "programs.population": 6,
    "generations": 2,
    "sync.population": 4,
    "sync.start_generation": 1,
    "sync.offspring": 2,
    "coevolution.relink_every": 2,
    "coevolution.relink_candidates": 2,
    "sim.duration": 0.5,
}

CHAMPION = {
    "programs": ["(sin x)", "(* 0.5 (cos x))", "(- (* 0.3 x) 0.9)"],
    "function_set": "gaitlab-1",
    "reversed": [False, False, True, True],
    "phases": [0.0, 0.5, 0.25, 0.75],
}


def tiny_config(**overrides: Any) -> ExperimentConfig:
    return build_preset("demo", {**TINY, **overrides})


@lru_cache(maxsize=4)
def _measured(setup_json: str) -> tuple[float, dict[str, Any]]:
    """The champion pair really simulated (0.5 s), as a worker would return it."""
    import json

    from worker.jobs import evaluate_batch

    payload = {"setup": json.loads(setup_json), "items": [{"id": "c", **CHAMPION}]}
    item = evaluate_batch(payload)["results"][0]
    measurements = dict(item["measurements"])
    measurements["status"] = item["status"]
    return float(item["fitness"]), measurements


class Seeder:
    """Writes runs, generations, evaluations and champions through db.queries."""

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self.sessions = sessions

    def run(self, config: ExperimentConfig | None = None, *, preset: str | None = "demo") -> int:
        config = config or tiny_config()
        with write_session(self.sessions) as session:
            run = queries.create_run(session=session, **config.run_fields(preset))
            return int(run.id)

    def claim(self, owner: str = "test-coordinator") -> int:
        with write_session(self.sessions) as session:
            run = queries.claim_run(session=session, owner=owner, lease_seconds=600)
            assert run is not None
            return int(run.id)

    def generation(
        self,
        run_id: int,
        generation: int,
        *,
        owner: str = "test-coordinator",
        champion: bool = True,
        evaluations: int = 3,
    ) -> None:
        """Commit one generation with `evaluations` done evaluations and a real champion;
        its statistics and populations follow the curve of the run's seed (tests.api.series),
        falling towards the champion pair's real fitness."""
        with write_session(self.sessions) as session:
            run = queries.get_run(session=session, run_id=run_id)
            assert run is not None
            config = ExperimentConfig.model_validate(run.config)
        setup = EvaluationSetup.from_config(config).to_payload()
        fitness, measured = _measured(_json(setup))
        seeded = seeded_generation(
            config.seed,
            generation,
            floor=fitness,
            programs=config.evolution.programs.population,
            sync=config.evolution.sync.population,
            evaluations=evaluations,
            penalty=config.evolution.sync.orphan_penalty,
        )
        rows = _evaluation_rows(setup, run_id, generation, evaluations)
        summary = {k: v for k, v in measured.items() if "trajectory" not in k}
        with write_session(self.sessions) as session:
            queries.record_evaluations(
                session=session,
                rows=[
                    {
                        **r,
                        "fitness": fitness + i,
                        "result": summary,
                        "worker": "test-worker",
                        "seconds": 0.25,
                        "cached": i > 0,
                    }
                    for i, r in enumerate(rows)
                ],
            )
            best = {
                "generation": generation,
                "fitness": seeded.best,
                "programs": CHAMPION["programs"],
                "function_set": CHAMPION["function_set"],
                "sync": {
                    "representation": "rational",
                    "genome": {},
                    "reversed": CHAMPION["reversed"],
                    "phases": CHAMPION["phases"],
                    "spec": "+:0,+:1/2,-:1/4,-:3/4",
                },
                "result": measured,
            }
            queries.commit_generation(
                session=session,
                run_id=run_id,
                owner=owner,
                generation=generation,
                stats=seeded.stats,
                individuals=seeded.individuals,
                champion=best if champion else None,
                engine_state={"generation": generation},
                evaluations=evaluations,
                cache_hits=evaluations - 1,
                eval_seconds=0.25 * evaluations,
                seconds=2.0,
            )

    def open_generation(
        self, run_id: int, generation: int, *, evaluations: int = 3, done: int = 2
    ) -> None:
        """Ask one generation's `evaluations` pairs and record the results of the first
        `done` of them, as a coordinator has when a pause or a cancel comes mid-generation:
        the rest were in flight, which leaves no row (they live in Redis and in the
        coordinator's memory until their results come)."""
        with write_session(self.sessions) as session:
            run = queries.get_run(session=session, run_id=run_id)
            assert run is not None
            setup = EvaluationSetup.from_config(ExperimentConfig.model_validate(run.config))
            rows = _evaluation_rows(setup.to_payload(), run_id, generation, evaluations)
            queries.record_evaluations(
                session=session,
                rows=[
                    {**r, "fitness": 3.0 + i, "seconds": 0.25} for i, r in enumerate(rows[:done])
                ],
            )

    def finish(self, run_id: int, owner: str = "test-coordinator") -> None:
        from db.models import RunStatus

        with write_session(self.sessions) as session:
            assert queries.release_run(
                session=session, run_id=run_id, owner=owner, status=RunStatus.FINISHED
            )

    def stopped_run(self, action: str, generations: int = 2) -> int:
        """A run driven through `generations` generations with the next one asked, then
        paused or cancelled (`action`): its champion and generations stay, and of the
        asked generation the results that came before the stop."""
        run_id = self.run()
        assert self.claim() == run_id
        for g in range(generations):
            self.generation(run_id, g)
        self.open_generation(run_id, generations)
        with write_session(self.sessions) as session:
            queries.request_status_change(session=session, run_id=run_id, action=action)  # type: ignore[arg-type]
        return run_id

    def every_state(self) -> dict[str, int]:
        """One run in each state a user can see: finished, paused, cancelled (each with
        generations and a champion; the stopped ones with part of a generation) and queued
        (nothing yet); the run ids by status."""
        return {
            "finished": self.finished_run(),
            "paused": self.stopped_run("pause"),
            "cancelled": self.stopped_run("cancel"),
            "queued": self.run(),
        }

    def finished_run(self, generations: int = 2) -> int:
        """A run claimed, driven through `generations` generations and finished."""
        run_id = self.run()
        assert self.claim() == run_id
        for g in range(generations):
            self.generation(run_id, g)
        self.finish(run_id)
        return run_id


def _evaluation_rows(
    setup: dict[str, Any], run_id: int, generation: int, evaluations: int
) -> list[dict[str, Any]]:
    digest = setup_digest(setup)
    rows = []
    for i in range(evaluations):
        pair = {"id": f"g{generation}-{i}", **CHAMPION}
        rows.append(
            {
                "id": f"{run_id}:g{generation}-{i}",
                "run_id": run_id,
                "generation": generation,
                "request_id": f"g{generation}-{i}",
                "cache_key": cache_key(digest, pair),
                "payload": pair,
            }
        )
    return rows


def _json(data: Any) -> str:
    import json

    return json.dumps(data, sort_keys=True)
