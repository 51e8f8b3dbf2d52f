"""The co-evolution of EA-f programs and EA-s synchronisation as an ask/tell engine (thesis 5.3).

Round structure of EA-f generation g (each round is one ask → tell; all ids of a round
must be told at once, in any order):

1. `f`  every EA-f individual with its linked EA-s individual (g0007.f.0123); with a
        fixed program, generation 0 has an `i` round instead (g0000.i.012: every initial
        EA-s individual with the program) and later generations have none;
2. `r`  when g > 0 and g % relink_every == 0: each EA-f individual with relink_candidates
        other EA-s individuals (g0020.r.0123.c2); the best pairing is kept (thesis 5.3.1);
3. `s`  when EA-s breeds: new EA-s individuals, each with the best, the worst and
        random_partners random EA-f individuals (g0021.s.012.p3); steady state in rounds
        of sync.steady_batch newcomers, generational in one round.

The next EA-f generation is bred by the first ask() of generation g + 1, so state() and
population_snapshot() taken right after the completing tell show the evaluated generation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

import numpy as np

from evolution.breeding import Parent, breed_programs
from evolution.config import EvolutionConfig
from evolution.enginestate import (
    STATE_FORMAT,
    Counters,
    ProgramMember,
    Round,
    SyncMember,
    programs_from_json,
    programs_to_json,
    rng_from_json,
    rng_to_json,
    round_from_json,
    round_to_json,
    sync_from_json,
    sync_to_json,
    told_values,
)
from evolution.exceptions import EngineError
from evolution.functions import get_function_set
from evolution.lisp import format_tree, read_program_file
from evolution.operators import random_program
from evolution.planning import Item, offspring_items, relink_items
from evolution.records import Champion, GenerationReport, PairRequest
from evolution.snapshot import population_rows
from evolution.stats import generation_stats
from evolution.sync import SyncGenome
from evolution.syncpop import Evaluated, SyncPopulation, improve

__all__ = ["Champion", "Coevolution", "GenerationReport", "PairRequest"]


class Coevolution:
    """Two populations, their links, and what to evaluate next; see the module docstring."""

    def __init__(self, config: EvolutionConfig, seed: int) -> None:
        self._setup(config, seed)
        self._rng = np.random.default_rng(self.seed)
        p, s = config.programs, config.sync
        if s.enabled:
            genomes = [self._codec.random(self._rng) for _ in range(s.population)]
        else:  # one-leg experiment: every leg forward, in phase 0
            genomes = [self._codec.identity()]
        self._sync = SyncPopulation(
            [self._member(uid, g, None) for uid, g in enumerate(genomes)], s.orphan_penalty
        )
        self._n.next_uid = len(genomes)
        if config.fixed_program is not None:
            programs = [
                read_program_file(
                    config.fixed_program, function_set=p.function_set, segments=p.segments
                ).programs
            ]
        else:  # ramped half-and-half (thesis 5.1.3)
            fs, erc = get_function_set(p.function_set), (p.erc_low, p.erc_high)
            programs = [
                random_program(self._rng, fs, p.segments, p.init_min_depth, p.init_max_depth, erc)
                for _ in range(p.population)
            ]
        links = self._rng.integers(0, len(genomes), size=len(programs))  # random (5.3.1)
        self._programs = [
            ProgramMember(t, tuple(format_tree(x) for x in t), int(u), None, 0)
            for t, u in zip(programs, links, strict=True)
        ]

    def _setup(self, config: EvolutionConfig, seed: int) -> None:
        self.config = config
        self.seed = int(seed)
        self._codec = config.sync.codec()
        self._fixed = config.fixed_program is not None
        self._n = Counters()
        self._pending: Round | None = None
        self._champion: Champion | None = None

    @property
    def generation(self) -> int:
        """Completed EA-f generations."""
        return self._n.generation

    @property
    def finished(self) -> bool:
        return self._n.finished

    @property
    def evaluations_used(self) -> int:
        return self._n.evaluations

    def champion(self) -> Champion | None:
        return self._champion

    def ask(self) -> list[PairRequest]:
        """The outstanding round; the same list until it is told; [] once finished."""
        if self._n.finished:
            return []
        if self._pending is None:
            self._pending = self._plan()
        return list(self._pending.requests)

    def tell(self, fitness: Mapping[str, float]) -> GenerationReport | None:
        """Results for exactly the outstanding ids (finite numbers, lower is better)."""
        if self._n.finished:
            raise EngineError("the run is finished: nothing is outstanding")
        if self._pending is None:
            raise EngineError("nothing is outstanding: call ask() first")
        pending = self._pending
        values = told_values(pending.ids, fitness)
        results = [Evaluated(f, u, v) for (f, u), v in zip(pending.targets, values, strict=True)]
        self._crown(pending, values)
        self._n.evaluations += len(values)
        self._n.generation_evaluations += len(values)
        if pending.kind == "s":
            self._tell_offspring(pending, results)
        for e in results if pending.kind != "s" else ():
            self._sync.remember(e.uid, e.value)
            if pending.kind == "f":
                self._programs[e.program].fitness = e.value
            else:  # "r" and "i": keep the best pairing seen
                improve(self._programs, e)
        self._pending = None
        following = self._following(pending.kind)
        if following is not None:
            self._n.stage = following
            return None
        return self._close_generation()

    def state(self) -> dict[str, Any]:
        """Everything needed to continue bit for bit, as plain JSON."""
        return {
            "format": STATE_FORMAT,
            "config": self.config.model_dump(mode="json"),
            "seed": self.seed,
            "rng": rng_to_json(self._rng),
            "counters": asdict(self._n),
            "programs": programs_to_json(self._programs),
            "sync": sync_to_json(self._sync.members, self._codec),
            "pending": round_to_json(self._pending, self._codec),
            "champion": None if self._champion is None else self._champion.to_dict(),
        }

    @classmethod
    def restore(cls, state: Mapping[str, Any]) -> Coevolution:
        """The engine state() described; it continues exactly as the original would."""
        if state.get("format") != STATE_FORMAT:
            raise EngineError(f"not a {STATE_FORMAT} state: {state.get('format')!r}")
        engine = cls.__new__(cls)
        engine._setup(EvolutionConfig.model_validate(state["config"]), int(state["seed"]))
        engine._rng = rng_from_json(state["rng"])
        engine._n = Counters.from_json(state["counters"])
        function_set = engine.config.programs.function_set
        engine._programs = programs_from_json(state["programs"], function_set)
        engine._sync = SyncPopulation(
            sync_from_json(state["sync"], engine._codec), engine.config.sync.orphan_penalty
        )
        if state["champion"] is not None:
            engine._champion = Champion.from_dict(state["champion"])
        pending = round_from_json(state["pending"], engine._codec)
        if pending is not None:
            kind, ids, targets, offspring = pending
            items = [(i, f, u) for i, (f, u) in zip(ids, targets, strict=True)]
            engine._pending = engine._round(kind, items, offspring)
        return engine

    def population_snapshot(self) -> list[dict[str, Any]]:
        """One row per EA-f individual, then one per EA-s individual (for persistence)."""
        function_set = self.config.programs.function_set
        return population_rows(self._programs, self._sync, self._codec, function_set)

    # -- planning ---------------------------------------------------------------------
    def _plan(self) -> Round:
        if self._n.stage == "start":
            if not self._fixed and self._n.generation > 0:
                self._breed_programs()
            self._n.bred = 0
            self._n.stage = ("i" if self._n.generation == 0 else "s") if self._fixed else "f"
        g = f"g{self._n.generation:04d}"
        members = self._sync.members
        if self._n.stage == "f":
            return self._round(
                "f", [(f"{g}.f.{i:04d}", i, p.link) for i, p in enumerate(self._programs)], {}
            )
        if self._n.stage == "i":
            return self._round(
                "i", [(f"{g}.i.{j:03d}", 0, m.uid) for j, m in enumerate(members)], {}
            )
        if self._n.stage == "r":
            wanted = self.config.coevolution.relink_candidates
            uids = [m.uid for m in members]
            return self._round("r", relink_items(self._rng, g, self._programs, uids, wanted), {})
        s = self.config.sync
        target = self._offspring_target()
        count = target if s.model == "generational" else min(s.steady_batch, target - self._n.bred)
        items, offspring = offspring_items(
            self._rng,
            g,
            self._programs,
            self._sync,
            self._codec,
            s,
            count=count,
            first_ordinal=self._n.bred,
            first_uid=self._n.next_uid,
        )
        self._n.next_uid += count
        self._n.bred += count
        return self._round("s", items, offspring)

    def _round(self, kind: str, items: list[Item], offspring: dict[int, SyncGenome]) -> Round:
        function_set = self.config.programs.function_set
        decoded = {uid: self._codec.decode(g) for uid, g in offspring.items()}
        requests = []
        for rid, program, uid in items:
            if uid in decoded:
                reversed_, phases = decoded[uid]
            else:
                member = self._sync.member(uid)
                reversed_, phases = member.reversed, member.phases
            lisp = self._programs[program].lisp
            requests.append(PairRequest(rid, lisp, function_set, reversed_, phases))
        return Round(
            kind,
            tuple(i for i, _, _ in items),
            tuple((f, u) for _, f, u in items),
            offspring,
            tuple(requests),
        )

    def _following(self, kind: str) -> str | None:
        s, g = self.config.sync, self._n.generation
        if kind == "f":
            every = self.config.coevolution.relink_every
            if s.enabled and len(self._sync) > 1 and every and g > 0 and g % every == 0:
                return "r"
        if kind in ("f", "r"):  # EA-s stays random until start_generation (thesis 5.3.2)
            due = g >= s.start_generation and (g - s.start_generation) % s.breed_every == 0
            return "s" if s.enabled and due else None
        if kind == "s" and self._n.bred < self._offspring_target():
            return "s"
        return None

    def _offspring_target(self) -> int:
        # A fixed program breeds sync.population newcomers per generation in either model,
        # so generations of the sync experiment cost the same evaluations in both.
        s = self.config.sync
        return s.population if s.model == "generational" or self._fixed else s.offspring

    # -- taking results in ------------------------------------------------------------
    def _crown(self, pending: Round, values: list[float]) -> None:
        for request, (_, uid), value in zip(pending.requests, pending.targets, values, strict=True):
            if self._champion is not None and value >= self._champion.fitness:
                continue
            offspring = pending.offspring
            genome = offspring[uid] if uid in offspring else self._sync.member(uid).genome
            self._champion = Champion(
                request.programs,
                request.function_set,
                request.reversed,
                request.phases,
                self._codec.representation,
                self._codec.to_json(genome),
                value,
                self._n.generation,
                request.id,
            )

    def _tell_offspring(self, pending: Round, results: list[Evaluated]) -> None:
        by_uid: dict[int, list[Evaluated]] = {uid: [] for uid in pending.offspring}
        for e in results:
            by_uid[e.uid].append(e)
        newcomers = [
            self._member(uid, genome, min(e.value for e in by_uid[uid]))
            for uid, genome in pending.offspring.items()
        ]
        if self.config.sync.model == "generational":
            self._sync.replace_generational(newcomers, results, self._programs)
            return
        for member in newcomers:
            self._sync.insert_steady(member, by_uid[member.uid], self._programs)

    def _close_generation(self) -> GenerationReport:
        trees = [t for p in self._programs for t in p.trees]
        champion = None if self._champion is None else self._champion.fitness
        stats = generation_stats(
            program_fitness=[p.fitness for p in self._programs],
            tree_sizes=[t.size for t in trees],
            tree_depths=[t.depth for t in trees],
            standing=self._sync.standing(self._programs),
            evaluations=self._n.generation_evaluations,
            evaluations_total=self._n.evaluations,
            champion=champion,
        )
        report = GenerationReport(
            self._n.generation, stats, self._n.generation_evaluations, self._n.evaluations, champion
        )
        self._n.generation += 1
        self._n.generation_evaluations = 0
        self._n.stage = "start"
        budget = self.config.max_evaluations
        self._n.finished = self._n.generation >= self.config.generations or (
            budget is not None and self._n.evaluations >= budget
        )
        return report

    def _breed_programs(self) -> None:
        parents = [
            Parent(p.trees, p.link, np.inf if p.fitness is None else p.fitness)
            for p in self._programs
        ]
        children = []
        for c in breed_programs(self._rng, parents, self.config.programs):
            origin = self._programs[c.parent]
            lisp = tuple(  # unchanged trees keep their text
                text if tree is old else format_tree(tree)
                for tree, old, text in zip(c.trees, origin.trees, origin.lisp, strict=True)
            )
            children.append(ProgramMember(c.trees, lisp, c.link, None, self._n.generation))
        self._programs = children

    def _member(self, uid: int, genome: SyncGenome, remembered: float | None) -> SyncMember:
        reversed_, phases = self._codec.decode(genome)
        return SyncMember(uid, genome, reversed_, phases, remembered, self._n.generation)
