"""EA-s fitness from the links (thesis 5.3.3) and what happens when a partner is removed."""

from __future__ import annotations

import math
from fractions import Fraction

from evolution.enginestate import ProgramMember, SyncMember
from evolution.links import sync_standing
from evolution.sync import RationalSync
from evolution.syncpop import Evaluated, SyncPopulation, improve
from evolution.tree import Tree

X = (Tree(("x",)),)


def test_one_link_several_links_and_orphans() -> None:
    standing = sync_standing(
        link_slots=[0, 0, 1],
        program_fitness=[3.0, 1.0, 2.0],
        remembered=[0.5, 1.5, 0.7, None],
        penalty=10.0,
    )
    # linked twice → the best of them; once → that pair; orphan → remembered + penalty
    assert standing.fitness.tolist() == [1.0, 2.0, 10.7, math.inf]
    assert standing.linked.tolist() == [2, 1, 0, 0]
    assert standing.rank.tolist() == [0, 1, 2, 3]
    assert standing.best == 0 and standing.worst == 3


def test_orphans_lose_to_linked_individuals_whatever_the_penalty() -> None:
    standing = sync_standing([0], [5.0], remembered=[5.0, 0.1], penalty=0.0)
    assert standing.fitness.tolist() == [5.0, 0.1]
    assert standing.best == 0 and standing.worst == 1


def test_ties_rank_the_older_first() -> None:
    standing = sync_standing([0, 1], [2.0, 2.0], remembered=[2.0, 2.0, 1.0, 1.0], penalty=1.0)
    assert standing.rank.tolist() == [0, 1, 2, 3]


def test_a_linked_pair_not_yet_evaluated_counts_as_remembered() -> None:
    standing = sync_standing([0, 1], [None, 4.0], remembered=[0.3, 4.0], penalty=10.0)
    assert standing.fitness.tolist() == [0.3, 4.0]


def member(uid: int, remembered: float | None) -> SyncMember:
    genome = RationalSync((False,) * 4, (Fraction(uid % 11, 11),) * 4)
    return SyncMember(uid, genome, genome.reversed, (0.0,) * 4, remembered, 0)


def program(link: int, fitness: float | None) -> ProgramMember:
    return ProgramMember(X, ("x",), link, fitness, 0)


def test_newcomer_takes_better_pairs_and_the_worst_is_removed() -> None:
    population = SyncPopulation([member(0, 1.0), member(1, 2.0), member(2, 9.0)], 100.0)
    programs = [program(0, 1.0), program(1, 2.0), program(1, 3.0)]  # uid 2 is an orphan
    removed = population.insert_steady(
        member(3, 1.5), [Evaluated(2, 3, 1.5), Evaluated(0, 3, 1.0)], programs
    )
    assert removed.uid == 2  # the orphan goes first
    assert [p.link for p in programs] == [0, 1, 3]  # a tie (1.0) keeps the old link
    assert [p.fitness for p in programs] == [1.0, 2.0, 1.5]
    assert [m.uid for m in population.members] == [0, 1, 3]


def test_removing_a_linked_individual_relinks_to_the_best_remaining() -> None:
    population = SyncPopulation([member(0, 1.0), member(1, 5.0)], 100.0)
    programs = [program(0, 1.0), program(1, 5.0), program(1, 6.0)]
    removed = population.insert_steady(member(2, 0.5), [Evaluated(2, 2, 0.5)], programs)
    # all three are linked now; the worst linked one (uid 1, best pair 5.0) is replaced and
    # its remaining individual moves to the best partner, keeping its measured value
    assert removed.uid == 1
    assert [m.uid for m in population.members] == [0, 2]
    assert [(p.link, p.fitness) for p in programs] == [(0, 1.0), (2, 5.0), (2, 0.5)]


def test_an_orphaned_newcomer_is_replaced_at_once_when_everyone_else_is_linked() -> None:
    population = SyncPopulation([member(0, 1.0), member(1, 5.0)], 100.0)
    programs = [program(0, 1.0), program(1, 5.0)]
    removed = population.insert_steady(member(2, 7.0), [Evaluated(0, 2, 7.0)], programs)
    assert removed.uid == 2
    assert [p.link for p in programs] == [0, 1]


def test_stranded_individuals_move_to_the_best_partner_without_evaluation() -> None:
    population = SyncPopulation([member(0, 1.0), member(1, 2.0), member(2, 0.5)], 100.0)
    programs = [program(0, 1.0), program(1, 2.0), program(9, 7.0)]  # uid 9 is gone
    moved = population.relink_stranded(programs)
    assert moved == 1
    assert programs[2].link == 0 and programs[2].fitness == 7.0  # best *linked*, value kept


def test_generational_replacement_relinks_everyone() -> None:
    population = SyncPopulation([member(0, 1.0), member(1, 2.0)], 100.0)
    programs = [program(0, 1.0), program(1, 2.0), program(1, 3.0)]
    newcomers = [member(5, 4.0), member(6, 3.0)]
    results = [Evaluated(0, 5, 4.0), Evaluated(0, 6, 3.5), Evaluated(1, 6, 3.0)]
    population.replace_generational(newcomers, results, programs)
    assert [m.uid for m in population.members] == [5, 6]
    assert [(p.link, p.fitness) for p in programs] == [(6, 3.5), (6, 3.0), (6, 3.0)]


def test_improve_is_optimistic() -> None:
    programs = [program(0, 2.0)]
    improve(programs, Evaluated(0, 1, 3.0))
    assert programs[0].link == 0
    improve(programs, Evaluated(0, 1, 1.0))
    assert (programs[0].link, programs[0].fitness) == (1, 1.0)


def test_remember_keeps_the_best_value_ever() -> None:
    population = SyncPopulation([member(0, None)], 1.0)
    for value in (3.0, 1.0, 2.0):
        population.remember(0, value)
    assert population.member(0).remembered == 1.0
    assert population.standing([]).fitness.tolist() == [2.0]  # an orphan: 1.0 + penalty
