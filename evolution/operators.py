"""GP tree operators: ramped half-and-half, subtree crossover and mutation, static limit.

Written by hand rather than taken from `deap.gp` because DEAP's operators draw from
Python's global `random` module: that state cannot be saved with a run, and several runs
driven by one coordinator process would share (and perturb) it. Every function here takes
a `numpy.random.Generator` first, so a run's randomness is its own and persists with it.
The names follow DEAP's vocabulary (genHalfAndHalf, cxOnePoint, mutUniform, staticLimit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evolution.functions import VARIABLE, FunctionSet, get_function_set
from evolution.tree import Node, Tree, subtree_end

__all__ = [
    "Limits",
    "crossover_programs",
    "crossover_subtree",
    "generate_full",
    "generate_grow",
    "generate_half_and_half",
    "mutate_programs",
    "mutate_subtree",
    "random_program",
    "static_limit",
]

Program = tuple[Tree, ...]  # one tree per leg segment (thesis 5.1.1)


@dataclass(frozen=True)
class Limits:
    """Koza's static limits on every tree an operator returns (depth in edges)."""

    max_depth: int = 17
    max_size: int = 2000


def _terminal(rng: np.random.Generator, erc: tuple[float, float]) -> Node:
    # Two terminals, drawn equally often: the phase x and an ephemeral random constant.
    if rng.random() < 0.5:
        return VARIABLE
    return float(rng.uniform(erc[0], erc[1]))


def _generate(
    rng: np.random.Generator,
    fs: FunctionSet,
    min_depth: int,
    height: int,
    erc: tuple[float, float],
    grow: bool,
) -> Tree:
    # DEAP's `generate`: depth-first; a branch stops at `height` (full) or, once deeper
    # than min_depth, with the terminal ratio of the set (grow).
    primitives = fs.primitives
    terminal_ratio = 2 / (2 + len(primitives))
    nodes: list[Node] = []
    arities: list[int] = []
    depths: list[int] = []
    stack = [0]
    while stack:
        depth = stack.pop()
        depths.append(depth)
        stop = depth >= height or (grow and depth >= min_depth and rng.random() < terminal_ratio)
        if stop:
            nodes.append(_terminal(rng, erc))
            arities.append(0)
            continue
        primitive = primitives[int(rng.integers(0, len(primitives)))]
        nodes.append(primitive.name)
        arities.append(primitive.arity)
        stack.extend([depth + 1] * primitive.arity)
    # Symbols of the set, finite constants, one whole tree: valid as drawn.
    return Tree.assembled(tuple(nodes), fs.name, tuple(arities), tuple(depths))


def generate_full(
    rng: np.random.Generator,
    fs: FunctionSet,
    min_depth: int,
    max_depth: int,
    erc: tuple[float, float],
) -> Tree:
    """Every leaf at the same depth, drawn uniformly in [min_depth, max_depth] (thesis 4.2.2.1)."""
    height = int(rng.integers(min_depth, max_depth + 1))
    return _generate(rng, fs, min_depth, height, erc, grow=False)


def generate_grow(
    rng: np.random.Generator,
    fs: FunctionSet,
    min_depth: int,
    max_depth: int,
    erc: tuple[float, float],
) -> Tree:
    """Leaves anywhere between min_depth and a height drawn in [min_depth, max_depth] (4.2.2.2)."""
    height = int(rng.integers(min_depth, max_depth + 1))
    return _generate(rng, fs, min_depth, height, erc, grow=True)


def generate_half_and_half(
    rng: np.random.Generator,
    fs: FunctionSet,
    min_depth: int,
    max_depth: int,
    erc: tuple[float, float],
) -> Tree:
    """Ramped half-and-half: grow or full with equal probability (thesis 4.2.2.3, 5.1.3)."""
    if rng.random() < 0.5:
        return generate_grow(rng, fs, min_depth, max_depth, erc)
    return generate_full(rng, fs, min_depth, max_depth, erc)


def random_program(
    rng: np.random.Generator,
    fs: FunctionSet,
    segments: int,
    min_depth: int,
    max_depth: int,
    erc: tuple[float, float],
) -> Program:
    return tuple(
        generate_half_and_half(rng, fs, min_depth, max_depth, erc) for _ in range(segments)
    )


def _splice(tree: Tree, start: int, end: int, donor: Tree, at: int, until: int) -> Tree:
    """`tree` with its subtree [start, end) replaced by `donor`'s subtree [at, until).

    Both are valid trees over one function set, so the child is too: it is assembled from
    their arities and node depths (the donor's shifted to where its subtree now hangs)."""
    shift = tree.depths[start] - donor.depths[at]
    moved = donor.depths[at:until]
    if shift:
        moved = tuple(depth + shift for depth in moved)
    return Tree.assembled(
        tree.nodes[:start] + donor.nodes[at:until] + tree.nodes[end:],
        tree.function_set,
        tree.arities[:start] + donor.arities[at:until] + tree.arities[end:],
        tree.depths[:start] + moved + tree.depths[end:],
    )


def static_limit(child: Tree, parent: Tree, limits: Limits) -> Tree:
    """The child if within the limits, else the parent it was built on.

    DEAP's staticLimit swaps in a randomly chosen parent; here it is always the parent the
    child was built on (the one that received the subtree), which needs no random draw.
    """
    if child.depth > limits.max_depth or child.size > limits.max_size:
        return parent
    return child


def crossover_subtree(
    rng: np.random.Generator, a: Tree, b: Tree, limits: Limits = Limits()
) -> tuple[Tree, Tree]:
    """Swap uniformly chosen subtrees (any node, the root included; thesis 4.2.4).

    Returns (a with b's subtree, b with a's subtree); the parents are left unchanged, and a
    child over the limits is replaced by its own parent.
    """
    if a.function_set != b.function_set:
        raise ValueError("crossover of trees over different function sets")
    points = rng.random(2)
    i = int(points[0] * a.size)
    j = int(points[1] * b.size)
    i_end = subtree_end(a, i)
    j_end = subtree_end(b, j)
    child_a = _splice(a, i, i_end, b, j, j_end)
    child_b = _splice(b, j, j_end, a, i, i_end)
    return static_limit(child_a, a, limits), static_limit(child_b, b, limits)


def mutate_subtree(
    rng: np.random.Generator, tree: Tree, erc: tuple[float, float], limits: Limits = Limits()
) -> Tree:
    """Replace a uniformly chosen node by a grown subtree no taller than the one it replaces.

    Thesis 6.2.1: 'a new randomly generated tree of the same maximal height as was the
    maximal height of the original sub-tree'. Depth cannot grow; size is still limited.
    """
    fs = get_function_set(tree.function_set)
    start = int(rng.random() * tree.size)
    end = subtree_end(tree, start)
    height = max(tree.depths[start:end]) - tree.depths[start]
    new = _generate(rng, fs, 0, height, erc, grow=True)
    return static_limit(_splice(tree, start, end, new, 0, new.size), tree, limits)


def crossover_programs(
    rng: np.random.Generator, a: Program, b: Program, limits: Limits = Limits()
) -> tuple[Program, Program]:
    """Tree by tree: segment j of one parent only ever meets segment j of the other."""
    pairs = [crossover_subtree(rng, x, y, limits) for x, y in zip(a, b, strict=True)]
    return tuple(p[0] for p in pairs), tuple(p[1] for p in pairs)


def mutate_programs(
    rng: np.random.Generator, program: Program, erc: tuple[float, float], limits: Limits = Limits()
) -> Program:
    """Mutate one segment's tree, chosen uniformly (thesis 6.2.1: 'the selected tree')."""
    segment = int(rng.integers(0, len(program)))
    trees = list(program)
    trees[segment] = mutate_subtree(rng, trees[segment], erc, limits)
    return tuple(trees)
