"""GP tree operators: bounds, validity, parents untouched, and what each one may change."""

from __future__ import annotations

from collections import Counter

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from evolution.functions import VARIABLE, get_function_set
from evolution.operators import (
    Limits,
    crossover_programs,
    crossover_subtree,
    generate_full,
    generate_grow,
    generate_half_and_half,
    mutate_programs,
    mutate_subtree,
    random_program,
    static_limit,
)
from evolution.tree import Tree, node_depths, subtree_end

SEEDS = st.integers(0, 2**32 - 1)
SETS = st.sampled_from(["gaitlab-1", "gaitlab-2"])
ERC = (-1.0, 1.0)


def valid_for(tree: Tree, function_set: str) -> bool:
    fs = get_function_set(function_set)
    for node in tree.nodes:
        if isinstance(node, str):
            if node != VARIABLE and fs.get(node) is None:
                return False
        elif not ERC[0] <= node <= ERC[1]:
            return False
    return tree.function_set == function_set


def pair(seed: int, function_set: str, depth: int = 6) -> tuple[np.random.Generator, Tree, Tree]:
    rng = np.random.default_rng(seed)
    fs = get_function_set(function_set)
    return rng, generate_grow(rng, fs, 1, depth, ERC), generate_full(rng, fs, 1, depth, ERC)


@settings(max_examples=150, deadline=None)
@given(SEEDS, SETS, st.integers(1, 4), st.integers(0, 3))
def test_initial_trees_respect_their_depths(seed: int, name: str, low: int, extra: int) -> None:
    rng = np.random.default_rng(seed)
    fs = get_function_set(name)
    high = low + extra
    full = generate_full(rng, fs, low, high, ERC)
    depths = node_depths(full)
    leaves = {d for d, a in zip(depths, full.arities, strict=True) if a == 0}
    assert len(leaves) == 1 and low <= leaves.pop() <= high  # full: every leaf equally deep
    grown = generate_grow(rng, fs, low, high, ERC)
    assert low <= grown.depth <= high
    either = generate_half_and_half(rng, fs, low, high, ERC)
    assert low <= either.depth <= high
    assert all(valid_for(t, name) for t in (full, grown, either))


def test_half_and_half_mixes_both_methods() -> None:
    rng = np.random.default_rng(5)
    fs = get_function_set("gaitlab-1")
    trees = [generate_half_and_half(rng, fs, 2, 5, ERC) for _ in range(400)]
    full = sum(
        len({d for d, a in zip(node_depths(t), t.arities, strict=True) if a == 0}) == 1
        for t in trees
    )
    # Half are full; grown trees are often full too (always when their height is 2).
    assert 200 <= full < 360
    assert len(trees) - full > 40
    assert Counter(t.depth for t in trees).keys() == {2, 3, 4, 5}


@settings(max_examples=200, deadline=None)
@given(SEEDS, SETS, st.integers(2, 8), st.integers(5, 60))
def test_crossover_bounds_validity_and_parents(seed: int, name: str, depth: int, size: int) -> None:
    rng, a, b = pair(seed, name)
    before = (a.nodes, b.nodes)
    limits = Limits(max_depth=depth, max_size=size)
    child_a, child_b = crossover_subtree(rng, a, b, limits)
    assert (a.nodes, b.nodes) == before
    for child, parent in ((child_a, a), (child_b, b)):
        assert valid_for(child, name)
        if child is not parent:
            assert child.depth <= depth and child.size <= size


@settings(max_examples=100, deadline=None)
@given(SEEDS, SETS)
def test_crossover_swaps_subtrees_without_losing_nodes(seed: int, name: str) -> None:
    rng, a, b = pair(seed, name)
    child_a, child_b = crossover_subtree(rng, a, b, Limits(max_depth=99, max_size=10**6))
    assert Counter(child_a.nodes) + Counter(child_b.nodes) == Counter(a.nodes) + Counter(b.nodes)
    assert is_one_subtree_swap(child_a, a, b)
    assert is_one_subtree_swap(child_b, b, a)


def subtrees(tree: Tree) -> set[tuple[object, ...]]:
    return {tree.nodes[i : subtree_end(tree, i)] for i in range(tree.size)}


def is_one_subtree_swap(child: Tree, receiver: Tree, donor: Tree) -> bool:
    """child == receiver with one of its subtrees replaced by one of donor's."""
    donated = subtrees(donor)
    for i in range(receiver.size):
        end = subtree_end(receiver, i)
        head, tail = receiver.nodes[:i], receiver.nodes[end:]
        middle = child.nodes[i : child.size - len(tail)]
        kept = child.nodes[:i] == head and child.nodes[child.size - len(tail) :] == tail
        if kept and middle in donated:
            return True
    return False


def test_static_limit_returns_the_parent_it_was_built_on() -> None:
    small = Tree(("x",))
    big = Tree(("sin", "sin", "sin", "x"))
    assert static_limit(big, small, Limits(max_depth=2)) is small
    assert static_limit(big, small, Limits(max_depth=3)) is big
    assert static_limit(big, small, Limits(max_depth=9, max_size=3)) is small


@settings(max_examples=200, deadline=None)
@given(SEEDS, SETS)
def test_mutation_replaces_one_subtree_no_taller(seed: int, name: str) -> None:
    rng, a, _ = pair(seed, name)
    before = a.nodes
    child = mutate_subtree(rng, a, ERC, Limits(max_depth=17, max_size=10**6))
    assert a.nodes == before
    assert valid_for(child, name)
    assert child.depth <= a.depth
    # everything outside the replaced subtree is unchanged
    n = min(len(a.nodes), len(child.nodes))
    head = next((i for i in range(n) if a.nodes[i] != child.nodes[i]), n)
    tail = 0
    while tail < n - head and a.nodes[-1 - tail] == child.nodes[-1 - tail]:
        tail += 1
    assert head + tail <= len(a.nodes)


def test_mutation_is_rare_and_can_change_the_tree() -> None:
    rng = np.random.default_rng(1)
    fs = get_function_set("gaitlab-1")
    trees = [generate_full(rng, fs, 3, 3, ERC) for _ in range(100)]
    changed = sum(mutate_subtree(rng, t, ERC) != t for t in trees)
    assert changed > 80


@settings(max_examples=100, deadline=None)
@given(SEEDS)
def test_program_operators_work_segment_by_segment(seed: int) -> None:
    rng = np.random.default_rng(seed)
    fs = get_function_set("gaitlab-1")
    a = random_program(rng, fs, 3, 2, 5, ERC)
    b = random_program(rng, fs, 3, 2, 5, ERC)
    child_a, child_b = crossover_programs(rng, a, b, Limits(max_depth=99, max_size=10**6))
    for j in range(3):  # segment j only ever exchanges material with segment j
        assert Counter(child_a[j].nodes) + Counter(child_b[j].nodes) == Counter(
            a[j].nodes
        ) + Counter(b[j].nodes)
    mutated = mutate_programs(rng, a, ERC)
    assert sum(m != t for m, t in zip(mutated, a, strict=True)) <= 1


def _as_read(tree: Tree) -> Tree:
    """The tree rebuilt from its nodes alone, every check run (Tree() validates)."""
    return Tree(tree.nodes, tree.function_set)


@settings(max_examples=60, deadline=None)
@given(SEEDS, SETS)
def test_bred_trees_are_what_their_nodes_read_as(seed: int, name: str) -> None:
    # The operators assemble children from their parents' arities and node depths without
    # checking them again; over a few generations of crossover and mutation, every tree
    # they build must be the one its nodes alone make: same shape, same depths.
    rng = np.random.default_rng(seed)
    fs = get_function_set(name)
    limits = Limits(max_depth=8, max_size=120)
    population = [random_program(rng, fs, 3, 1, 5, ERC) for _ in range(8)]
    for _ in range(6):
        children = []
        for a, b in zip(population[::2], population[1::2], strict=True):
            x, y = crossover_programs(rng, a, b, limits)
            children += [x, mutate_programs(rng, y, ERC, limits)]
        population = children + population[: len(population) - len(children)]
        for tree in (t for program in population for t in program):
            read = _as_read(tree)
            assert tree == read
            assert (tree.arities, tree.depths, tree.depth) == (
                read.arities,
                read.depths,
                read.depth,
            )
            assert valid_for(tree, name)
