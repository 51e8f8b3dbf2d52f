"""A discrete-event model of a run's wall time on W workers: the engine's rounds, cut into
jobs as scheduler.flight cuts them, run by a FIFO fleet, read by one polling coordinator;
and of several runs sharing one fleet (simulate_many)."""

from __future__ import annotations

import heapq
import itertools
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from scheduler.coordinator import DEEP_POLLS
from scheduler.flight import guided_sizes

__all__ = [
    "Costs",
    "Fleet",
    "Linear",
    "Part",
    "Round",
    "Shared",
    "Simulation",
    "simulate",
    "simulate_many",
]


@dataclass(frozen=True)
class Linear:
    """A cost a + b·n seconds."""

    fixed: float = 0.0
    each: float = 0.0

    def __call__(self, n: int) -> float:
        return self.fixed + self.each * n

    @staticmethod
    def fit(points: Sequence[tuple[int, float]]) -> Linear:
        """Least squares over (n, seconds); a constant when every n is the same."""
        if not points:
            return Linear()
        n = np.array([p[0] for p in points], dtype=float)
        s = np.array([p[1] for p in points], dtype=float)
        if np.ptp(n) == 0:
            return Linear(float(s.mean()), 0.0)
        each, fixed = np.polyfit(n, s, 1)
        return Linear(float(fixed), float(each))


@dataclass(frozen=True)
class Round:
    """One ask: its kind (f, i, r, s), the requests asked, the evaluations sent to the fleet
    (cache hits and repeats within the ask taken out), whether its tell ends a generation."""

    kind: str
    asked: int
    sent: int
    closes: bool = False


@dataclass(frozen=True)
class Costs:
    """The coordinator's seconds: before a round's jobs go out (engine.ask, the ask's rows,
    the submit), after its last result (engine.tell), per poll (its read and the write of
    what it brought, by outcomes), per generation's commit; its poll pace and batch size."""

    ask: Linear
    tell: Linear
    poll: Linear
    commit: float = 0.0
    poll_seconds: float = 0.2
    batch_size: int = 4


@dataclass(frozen=True)
class Fleet:
    """What a worker's seconds are drawn from: an evaluation's (the job's per-item figure),
    a job's own around them (RQ's work horse, the job function) and the worker's turn
    between two jobs (dequeue, fork). Empty samples cost nothing."""

    workers: int
    episodes: Sequence[float]
    overheads: Sequence[float] = ()
    gaps: Sequence[float] = ()
    # An evaluation's seconds by round kind, where they differ: on a machine with fewer
    # cores than workers, a round that keeps 5 workers busy runs each episode faster.
    by_kind: Mapping[str, Sequence[float]] = field(default_factory=dict)


@dataclass
class Part:
    """Workers' seconds of one kind of round, by what they did."""

    rounds: int = 0
    sent: int = 0
    wall: float = 0.0
    busy: float = 0.0  # evaluating (a job's whole time: its overhead too)
    coordinator: float = 0.0  # idle while the coordinator asks, tells and commits
    no_job: float = 0.0  # idle: the round had fewer jobs than workers
    tail: float = 0.0  # idle after its last job, waiting for the round's last job
    between: float = 0.0  # dequeue gaps, and waiting on the submit
    detection: float = 0.0  # after the last job's end, until the coordinator has read it


@dataclass
class Simulation:
    workers: int
    wall: float = 0.0
    sent: int = 0
    parts: dict[str, Part] = field(default_factory=dict)

    def ideal(self, episode: float) -> float:
        """Every evaluation sent, at `episode` s, spread evenly over the workers."""
        return self.sent * episode / self.workers


def _draw(rng: np.random.Generator, sample: np.ndarray, n: int) -> float:
    if not len(sample) or n == 0:
        return 0.0
    return float(sample[rng.integers(0, len(sample), n)].sum())


def simulate(
    rng: np.random.Generator, rounds: Sequence[Round], costs: Costs, fleet: Fleet
) -> Simulation:
    """The wall time of `rounds`, one after another (each waits for its last result), on
    `fleet`. A round: the ask's cost, its evaluations cut by scheduler.flight.guided_sizes
    and taken in queue order by the first free worker; the coordinator polls every
    poll_seconds (DEEP_POLLS times less often while more than twice the fleet's jobs are
    out), its wait cut short as the round's last job ends (dispatch.wake); then the tell,
    and the commit when the round ends a generation."""
    w = max(1, fleet.workers)
    episodes, overheads, gaps_drawn = (
        np.asarray(s, dtype=float) for s in (fleet.episodes, fleet.overheads, fleet.gaps)
    )
    kinds = {k: np.asarray(v, dtype=float) for k, v in fleet.by_kind.items() if len(v)}
    sim = Simulation(w)
    t, polled = 0.0, -math.inf
    for r in rounds:
        part = sim.parts.setdefault(r.kind, Part())
        part.rounds += 1
        part.sent += r.sent
        sim.sent += r.sent
        begun = t
        serial = costs.ask(r.asked)
        t += serial
        submitted = t
        drawn = kinds.get(r.kind, episodes)
        sizes = guided_sizes(r.sent, costs.batch_size, w)
        free = [(submitted, i) for i in range(w)]
        last: dict[int, float] = {}
        ends: list[float] = []
        busy = gaps = 0.0
        for size in sizes:
            at, i = heapq.heappop(free)
            gap = _draw(rng, gaps_drawn, 1)
            own = _draw(rng, overheads, 1) + _draw(rng, drawn, size)
            end = at + gap + own
            gaps += gap
            busy += own
            last[i] = end
            ends.append(end)
            heapq.heappush(free, (end, i))
        ends.sort()
        done_at = ends[-1] if ends else submitted
        taken = 0
        while taken < len(ends):
            wait = costs.poll_seconds * (DEEP_POLLS if len(ends) - taken > 2 * w else 1)
            due = max(t, min(polled + wait, done_at))
            polled = due
            k = 0
            while taken + k < len(ends) and ends[taken + k] <= due:
                k += 1
            taken += k
            t = due + costs.poll(k)
        read = t
        after = costs.tell(r.asked) + (costs.commit if r.closes else 0.0)
        t += after
        serial += after
        wall = t - begun
        part.wall += wall
        part.busy += busy
        part.between += gaps
        part.coordinator += w * serial
        part.no_job += (w - len(last)) * (read - submitted)
        part.tail += sum(done_at - end for end in last.values())
        part.detection += len(last) * (read - done_at)
        sim.wall += wall
    return sim


@dataclass
class Shared:
    """Several runs on one fleet: when the last ended, and what the fleet did meanwhile."""

    workers: int
    runs: int
    wall: float = 0.0
    sent: int = 0
    busy: float = 0.0  # the workers' seconds in jobs
    ends: list[float] = field(default_factory=list)  # each run's end

    def ideal(self, episode: float) -> float:
        """Every evaluation of every run, at `episode` s, spread evenly over the workers."""
        return self.sent * episode / self.workers


def simulate_many(
    rng: np.random.Generator, rounds: Sequence[Round], costs: Costs, fleet: Fleet, runs: int
) -> Shared:
    """`runs` runs of `rounds` started together on one fleet, each driven by its own
    coordinator (as scheduler replicas drive runs side by side): a run's ask, then its
    round's jobs (cut by guided_sizes for the whole fleet) at the back of one FIFO queue
    that the first free worker takes from, then, when its round's last job ends, one
    poll's read (the wake ends its wait), its tell and its commit. The polls between a
    round's first and last end are left out: they cost the coordinator, not the fleet
    (under 0.2 % of a run in `simulate`)."""
    w = max(1, fleet.workers)
    episodes, overheads, gaps_drawn = (
        np.asarray(s, dtype=float) for s in (fleet.episodes, fleet.overheads, fleet.gaps)
    )
    shared = Shared(w, runs)
    position = [0] * runs  # each run's round
    out = [0] * runs  # each run's jobs not yet ended
    queue: deque[tuple[int, int]] = deque()  # (run, evaluations)
    idle = list(range(w))
    events: list[tuple[float, int, str, int]] = []
    order = itertools.count()

    def at(time: float, kind: str, who: int) -> None:
        heapq.heappush(events, (time, next(order), kind, who))

    def serve(now: float) -> None:
        while idle and queue:
            run, size = queue.popleft()
            worker = idle.pop()
            own = _draw(rng, overheads, 1) + _draw(rng, episodes, size)
            shared.busy += own
            at(now + _draw(rng, gaps_drawn, 1) + own, "end", worker * runs + run)

    for run in range(runs):
        at(costs.ask(rounds[0].asked), "submit", run)
    while events:
        now, _, kind, who = heapq.heappop(events)
        if kind == "submit":
            r = rounds[position[who]]
            shared.sent += r.sent
            sizes = guided_sizes(r.sent, costs.batch_size, w)
            out[who] = len(sizes)
            queue.extend((who, size) for size in sizes)
            if not sizes:
                at(now + costs.poll(0), "read", who)
            serve(now)
        elif kind == "end":
            worker, run = divmod(who, runs)
            idle.append(worker)
            out[run] -= 1
            if out[run] == 0:
                at(now + costs.poll(1), "read", run)
            serve(now)
        else:  # read: the round's results are in
            r = rounds[position[who]]
            done = now + costs.tell(r.asked) + (costs.commit if r.closes else 0.0)
            position[who] += 1
            if position[who] < len(rounds):
                at(done + costs.ask(rounds[position[who]].asked), "submit", who)
            else:
                shared.ends.append(done)
                shared.wall = max(shared.wall, done)
    return shared
