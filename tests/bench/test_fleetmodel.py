"""bench/fleetsim.py's model of a run's wall time on hand-made cases with known answers,
and bench/fleetmodel.py's replay of the engine's rounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.fleetmodel import made_up_fitness, parts, replay_rounds
from bench.fleetsim import Costs, Fleet, Linear, Round, Shared, simulate, simulate_many
from core.presets import build_preset
from gaitlab.app.reproduction.plan import count_evaluations

FREE = Costs(ask=Linear(), tell=Linear(), poll=Linear(), poll_seconds=0.2, batch_size=1)


def run(rounds: list[Round], costs: Costs, workers: int, episodes: list[float]) -> float:
    return simulate(np.random.default_rng(0), rounds, costs, Fleet(workers, episodes)).wall


@pytest.mark.parametrize(("jobs", "workers"), [(10, 4), (16, 16), (17, 16), (3, 8), (1, 1)])
def test_equal_jobs_without_coordinator_take_ceil_of_jobs_per_worker(
    jobs: int, workers: int
) -> None:
    wall = run([Round("f", jobs, jobs)], FREE, workers, [2.5])
    assert wall == pytest.approx(math.ceil(jobs / workers) * 2.5)


@pytest.mark.parametrize("batch_size", [1, 4, 50])
def test_one_worker_takes_the_sum(batch_size: int) -> None:
    costs = Costs(Linear(), Linear(), Linear(), batch_size=batch_size)
    rounds = [Round("f", 7, 7), Round("s", 5, 3), Round("r", 9, 0)]
    assert run(rounds, costs, 1, [1.5]) == pytest.approx(10 * 1.5)


def test_a_round_waits_for_its_tail() -> None:
    # Three evaluations on two workers: guided self-scheduling cuts [2, 1]; the worker with
    # one evaluation idles through the other's second.
    sim = simulate(
        np.random.default_rng(0),
        [Round("f", 3, 3)],
        Costs(Linear(), Linear(), Linear(), batch_size=4),
        Fleet(2, [1.0]),
    )
    assert sim.wall == pytest.approx(2.0)
    part = sim.parts["f"]
    assert part.busy == pytest.approx(3.0) and part.tail == pytest.approx(1.0)
    assert sim.ideal(1.0) / sim.wall == pytest.approx(0.75)


def test_a_round_of_fewer_jobs_than_workers_leaves_the_rest_idle() -> None:
    sim = simulate(np.random.default_rng(0), [Round("s", 5, 5)], FREE, Fleet(8, [1.0]))
    assert sim.wall == pytest.approx(1.0)
    assert sim.parts["s"].no_job == pytest.approx(3.0)


def test_the_coordinator_works_between_rounds_with_the_fleet_idle() -> None:
    costs = Costs(Linear(1.0, 0.1), Linear(0.5), Linear(), commit=2.0, batch_size=1)
    sim = simulate(
        np.random.default_rng(0),
        [Round("f", 10, 4, closes=True)],
        costs,
        Fleet(4, [3.0]),
    )
    assert sim.wall == pytest.approx(1.0 + 1.0 + 3.0 + 0.5 + 2.0)
    assert sim.parts["f"].coordinator == pytest.approx(4 * 4.5)


def test_polls_come_at_their_pace_and_the_last_is_woken_by_the_round_end() -> None:
    # One 1-s job; polls of 0.05 s at 0, 0.3, 0.6, 0.9; the wait for the fifth ends as the
    # job does (dispatch.wake), and its read is the round's last 0.05 s.
    costs = Costs(Linear(), Linear(), Linear(0.05), poll_seconds=0.3, batch_size=1)
    sim = simulate(np.random.default_rng(0), [Round("f", 1, 1)], costs, Fleet(1, [1.0]))
    assert sim.wall == pytest.approx(1.05)
    assert sim.parts["f"].detection == pytest.approx(0.05)


def test_the_parts_add_up_to_the_fleets_time() -> None:
    rng = np.random.default_rng(5)
    costs = Costs(Linear(0.01, 1e-4), Linear(0.002, 1e-5), Linear(0.003, 1e-4), 0.5, 0.2, 4)
    fleet = Fleet(16, list(rng.uniform(0.3, 0.7, 50)), [0.01, 0.02], [0.001, 0.004])
    rounds = [Round("f", 500, 480), Round("s", 5, 5), Round("r", 2500, 2400, closes=True)]
    sim = simulate(np.random.default_rng(1), rounds, costs, fleet)
    total = sum(
        p.busy + p.coordinator + p.no_job + p.tail + p.between + p.detection
        for p in sim.parts.values()
    )
    assert total == pytest.approx(16 * sim.wall)
    again = simulate(np.random.default_rng(1), rounds, costs, fleet)
    assert again.wall == sim.wall  # the same draws, the same run


def test_a_linear_fit_recovers_its_line() -> None:
    fit = Linear.fit([(n, 0.002 + 0.0003 * n) for n in (1, 5, 20, 500)])
    assert fit.fixed == pytest.approx(0.002) and fit.each == pytest.approx(0.0003)
    assert Linear.fit([(3, 1.0), (3, 2.0)]) == Linear(1.5, 0.0)


def test_the_parts_of_a_recorded_round() -> None:
    # ask 0.1 s; _evaluate from 1.0, its submit ends at 1.2; two polls (their inner reads
    # at 1.3 and 1.6), the loop's turn ending at the next collect's call and at 1.8.
    events = [
        ("Coevolution.ask", "in", 0.9, 0.0, 0),
        ("Coevolution.ask", "out", 1.0, 0.0, 6),
        ("Coordinator._evaluate", "in", 1.0, 0.0, 6),
        ("RQDispatcher.submit_many", "in", 1.1, 0.0, 2),
        ("RQDispatcher.submit_many", "out", 1.2, 0.0, 0),
        ("RQDispatcher.collect", "in", 1.2, 0.0, 0),
        ("RQDispatcher._collect", "in", 1.3, 0.0, 0),
        ("RQDispatcher._collect", "out", 1.35, 0.0, 1),
        ("RQDispatcher.collect", "out", 1.35, 0.0, 1),
        ("RQDispatcher.collect", "in", 1.4, 0.0, 0),
        ("RQDispatcher._collect", "in", 1.6, 0.0, 0),
        ("RQDispatcher._collect", "out", 1.65, 0.0, 1),
        ("RQDispatcher.collect", "out", 1.65, 0.0, 1),
        ("Coordinator._evaluate", "out", 1.8, 0.0, 0),
        ("Coevolution.tell", "in", 1.8, 0.0, 6),
        ("Coevolution.tell", "out", 1.85, 0.0, 0),
    ]
    got = parts(events, 2)
    assert got["ask"] == [(6, pytest.approx(0.3))]
    assert [k for k, _ in got["poll"]] == [1, 1]
    assert [s for _, s in got["poll"]] == [pytest.approx(0.1), pytest.approx(0.2)]
    assert got["tell"] == [(6, pytest.approx(0.05))]


def test_the_replay_asks_what_the_engine_asks() -> None:
    config = build_preset("demo", {"generations": 5, "seed": 3})
    rounds = replay_rounds(config)
    assert sum(r.asked for r in rounds) == count_evaluations(config)
    assert sum(r.closes for r in rounds) == 5
    assert {r.kind for r in rounds} >= {"f", "s", "r"}
    assert all(0 <= r.sent <= r.asked for r in rounds)
    assert made_up_fitness("ab" * 8) == made_up_fitness("ab" * 8)


def test_episodes_are_drawn_by_round_kind_where_given() -> None:
    fleet = Fleet(2, [1.0], by_kind={"s": [0.25]})
    rounds = [Round("f", 2, 2), Round("s", 4, 4)]
    assert simulate(np.random.default_rng(0), rounds, FREE, fleet).wall == pytest.approx(1.5)


def shared(rounds: list[Round], costs: Costs, workers: int, runs: int) -> Shared:
    return simulate_many(np.random.default_rng(0), rounds, costs, Fleet(workers, [1.0]), runs)


def test_runs_of_small_rounds_fill_a_fleet_side_by_side() -> None:
    # Ten rounds of 5 one-evaluation jobs: one run keeps 5 of 20 workers busy for 10 s;
    # four runs keep all 20 busy for the same 10 s.
    rounds = [Round("s", 5, 5)] * 10
    alone, together = shared(rounds, FREE, 20, 1), shared(rounds, FREE, 20, 4)
    assert alone.wall == pytest.approx(10.0) and alone.ideal(1.0) / alone.wall == 0.25
    assert together.wall == pytest.approx(10.0) and together.ideal(1.0) / together.wall == 1.0
    assert together.ends == pytest.approx([10.0] * 4) and together.busy == pytest.approx(200)


def test_runs_beyond_the_fleet_queue_behind_each_other() -> None:
    # Two runs of one round of 4 jobs on 4 workers: the queue serves the first run's jobs
    # first, so the second run ends an episode later.
    sim = shared([Round("f", 4, 4)], FREE, 4, 2)
    assert sorted(sim.ends) == pytest.approx([1.0, 2.0]) and sim.wall == pytest.approx(2.0)


def test_each_run_pays_its_own_coordinator() -> None:
    costs = Costs(Linear(1.0), Linear(0.5), Linear(0.25), commit=2.0, batch_size=1)
    rounds = [Round("f", 2, 2, closes=True), Round("f", 2, 0)]
    # Per run: ask 1, jobs 1, read 0.25, tell 0.5 and commit 2; ask 1, nothing sent, a
    # read 0.25, tell 0.5: 6.5 s whether one run or three share the 6 workers.
    for runs in (1, 3):
        sim = shared(rounds, costs, 6, runs)
        assert sim.ends == pytest.approx([6.5] * runs) and sim.sent == 2 * runs


def test_one_run_alone_agrees_with_the_single_run_model() -> None:
    config = build_preset("demo", {"seed": 3})
    rounds = replay_rounds(config)
    costs = Costs(Linear(0.01, 0.001), Linear(0.005), Linear(0.001, 0.0005), 0.02, 0.2, 4)
    fleet = Fleet(4, [0.25, 0.3, 0.35])
    one = simulate(np.random.default_rng(1), rounds, costs, fleet).wall
    many = simulate_many(np.random.default_rng(1), rounds, costs, fleet, 1).wall
    # The single-run model also paces the polls between a round's ends.
    assert many == pytest.approx(one, rel=0.1)
