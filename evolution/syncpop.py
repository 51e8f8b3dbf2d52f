"""The EA-s population with its links from EA-f: insertion, replacement, re-linking (5.2-5.3)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from evolution.enginestate import ProgramMember, SyncMember
from evolution.exceptions import EngineError
from evolution.links import SyncStanding, sync_standing

__all__ = ["Evaluated", "SyncPopulation", "improve"]


@dataclass(frozen=True)
class Evaluated:
    """A told result: EA-f individual `program` paired with EA-s individual `uid`."""

    program: int
    uid: int
    value: float


def improve(programs: Sequence[ProgramMember], e: Evaluated) -> None:
    """Optimistic pairing (thesis 5.3.1): a better pair takes the link; a tie keeps it."""
    program = programs[e.program]
    if program.fitness is None or e.value < program.fitness:
        program.link, program.fitness = e.uid, e.value


class SyncPopulation:
    """EA-s members in birth order (so on any tie the older ranks first)."""

    def __init__(self, members: Iterable[SyncMember], orphan_penalty: float) -> None:
        self.penalty = orphan_penalty
        self.members: list[SyncMember] = []
        self._by_uid: dict[int, SyncMember] = {}
        self._reset(list(members))

    def _reset(self, members: list[SyncMember]) -> None:
        self.members = members
        self._by_uid = {m.uid: m for m in members}

    def __len__(self) -> int:
        return len(self.members)

    def __contains__(self, uid: object) -> bool:
        return uid in self._by_uid

    def member(self, uid: int) -> SyncMember:
        try:
            return self._by_uid[uid]
        except KeyError:
            raise EngineError(f"no EA-s individual with uid {uid}") from None

    def remember(self, uid: int, value: float) -> None:
        """Thesis 5.3.3: every evaluation of an EA-s individual may improve its best value."""
        member = self.member(uid)
        if member.remembered is None or value < member.remembered:
            member.remembered = value

    def standing(self, programs: Sequence[ProgramMember]) -> SyncStanding:
        """Fitness and rank of every member; links to a partner not (or no longer) here are
        left out, which is how a departing individual's EA-f individuals are set aside."""
        slot = {m.uid: j for j, m in enumerate(self.members)}
        linked = [(slot[p.link], p.fitness) for p in programs if p.link in slot]
        return sync_standing(
            [j for j, _ in linked],
            [v for _, v in linked],
            [m.remembered for m in self.members],
            self.penalty,
        )

    def insert_steady(
        self, member: SyncMember, results: Sequence[Evaluated], programs: Sequence[ProgramMember]
    ) -> SyncMember:
        """Add a newcomer, let it take the EA-f individuals it pairs better with, then remove
        the current worst (thesis 5.2.2, 5.2.6); returns the member removed."""
        for e in results:
            improve(programs, e)
        self._reset([*self.members, member])
        removed = self.members[self.standing(programs).worst]
        self._reset([m for m in self.members if m.uid != removed.uid])
        self.relink_stranded(programs)
        return removed

    def replace_generational(
        self,
        newcomers: list[SyncMember],
        results: Sequence[Evaluated],
        programs: Sequence[ProgramMember],
    ) -> None:
        """The whole population is replaced; each EA-f individual evaluated with a newcomer
        takes its best new pairing, the others go to the best newcomer."""
        self._reset(newcomers)
        fresh: set[int] = set()
        for e in results:
            program = programs[e.program]
            if e.program not in fresh or program.fitness is None or e.value < program.fitness:
                program.link, program.fitness = e.uid, e.value
                fresh.add(e.program)
        self.relink_stranded(programs)

    def relink_stranded(self, programs: Sequence[ProgramMember]) -> int:
        """EA-f individuals whose partner is gone move to the best remaining partner.

        Decided on what is already known (the standing), so no evaluation is spent; the
        moved individual keeps the fitness of its last measured pair until its offspring
        are evaluated in the next EA-f generation. Returns how many moved.
        """
        stranded = [p for p in programs if p.link not in self._by_uid]
        if stranded:
            best = self.members[self.standing(programs).best].uid
            for program in stranded:
                program.link = best
        return len(stranded)
