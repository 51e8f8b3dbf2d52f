"""DEAP's `gp` module on the symbolic-regression problems, with gaitlab's function set mirrored.

The primitives are numpy kernels, so a DEAP program is evaluated vectorised over the
points like gaitlab's; protected division and the ephemeral constants copy gaitlab-1's
(evolution.functions, evolution.operators) rather than import them, so that the agreement
of the two fitness functions is a finding (tests/bench/test_symbreg.py), not a given.
"""

from __future__ import annotations

import operator
import random
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from deap import algorithms, base, creator, gp, tools

from bench.symbreg_problems import Problem, Tracker, score

__all__ = [
    "ERC_RANGE",
    "PSET",
    "DeapSettings",
    "deap_to_lisp",
    "deap_values",
    "run_deap",
]

# gaitlab's ERC range, ProgramsConfig's default erc_low, erc_high: uniform in [-1, 1].
ERC_RANGE = (-1.0, 1.0)
_PDIV_EPSILON = 1e-6  # gaitlab-1's "/": 1 where |divisor| < 1e-6, else the IEEE quotient


def pdiv(a: Any, b: Any) -> Any:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    with np.errstate(all="ignore"):
        return np.where(np.abs(b) < _PDIV_EPSILON, 1.0, a / b)


def _erc() -> float:
    return random.uniform(*ERC_RANGE)


def _pset() -> gp.PrimitiveSet:
    pset = gp.PrimitiveSet("MAIN", 1)
    # gaitlab-1 in its order: + - * / sin cos (evolution.functions); terminals x and an ERC,
    # so DEAP's terminal ratio 2/8 and its 1/2 choice between x and an ERC are gaitlab's.
    pset.addPrimitive(np.add, 2, name="add")
    pset.addPrimitive(np.subtract, 2, name="sub")
    pset.addPrimitive(np.multiply, 2, name="mul")
    pset.addPrimitive(pdiv, 2, name="pdiv")
    pset.addPrimitive(np.sin, 1, name="sin")
    pset.addPrimitive(np.cos, 1, name="cos")
    pset.addEphemeralConstant("gaitlab_erc", _erc)
    pset.renameArguments(ARG0="x")
    return pset


PSET = _pset()
_LISP = {"add": "+", "sub": "-", "mul": "*", "pdiv": "/", "sin": "sin", "cos": "cos"}

if not hasattr(creator, "SymbregFitness"):
    creator.create("SymbregFitness", base.Fitness, weights=(-1.0,))
    creator.create("SymbregTree", gp.PrimitiveTree, fitness=creator.SymbregFitness)


def deap_to_lisp(tree: gp.PrimitiveTree) -> str:
    """The same program as gaitlab-1 LISP text (constants as repr(float), as format_tree)."""
    parts: list[str] = []
    for node, depth, following in zip(tree, _depths(tree), [*_depths(tree)[1:], 0], strict=True):
        if node.arity:
            parts.append(f"({_LISP[node.name]}")
            continue
        leaf = "x" if isinstance(node.value, str) else repr(float(node.value))
        parts.append(leaf + ")" * (depth - following))
    return " ".join(parts)


def _depths(tree: gp.PrimitiveTree) -> list[int]:
    depths: list[int] = []
    stack = [0]
    for node in tree:
        depth = stack.pop()
        depths.append(depth)
        stack.extend([depth + 1] * node.arity)
    return depths


def deap_values(tree: gp.PrimitiveTree, points: npt.NDArray[np.float64]) -> Any:
    with np.errstate(all="ignore"):  # raw IEEE values, as evolution.targets.evaluate_tree
        return gp.compile(tree, PSET)(points)


@dataclass(frozen=True)
class DeapSettings:
    population: int
    generations: int  # bred generations: eaSimple's ngen (the initial one not counted)
    init_min_depth: int
    init_max_depth: int
    tournament_size: int
    crossover_p: float
    mutation_p: float
    max_depth: int
    mutation_max_depth: int = 2  # DEAP's symbreg example: mutUniform with genFull(0, 2)


def run_deap(problem: Problem, settings: DeapSettings, seed: int) -> Tracker:
    """One eaSimple run from random.seed(seed); every evaluation is recorded."""
    random.seed(seed)
    tracker = Tracker(problem)
    generation = [0]

    def evaluate(individual: gp.PrimitiveTree) -> tuple[float]:
        text = str(individual)
        s = score(deap_values(individual, problem.points), problem)
        tracker.record(s, text, len(individual), generation[0])
        return (s.error,)

    toolbox = base.Toolbox()
    toolbox.register(
        "expr",
        gp.genHalfAndHalf,
        pset=PSET,
        min_=settings.init_min_depth,
        max_=settings.init_max_depth,
    )
    toolbox.register("individual", tools.initIterate, creator.SymbregTree, toolbox.expr)
    toolbox.register("population", tools.initRepeat, list, toolbox.individual)
    toolbox.register("evaluate", evaluate)
    toolbox.register("mate", gp.cxOnePoint)
    toolbox.register("expr_mut", gp.genFull, min_=0, max_=settings.mutation_max_depth)
    toolbox.register("mutate", gp.mutUniform, expr=toolbox.expr_mut, pset=PSET)
    limit = gp.staticLimit(key=operator.attrgetter("height"), max_value=settings.max_depth)
    toolbox.decorate("mate", limit)
    toolbox.decorate("mutate", limit)

    def select(population: list[Any], k: int) -> list[Any]:
        generation[0] += 1  # eaSimple selects once per bred generation, before evaluating
        return tools.selTournament(population, k, tournsize=settings.tournament_size)

    toolbox.register("select", select)
    population = toolbox.population(n=settings.population)
    algorithms.eaSimple(
        population,
        toolbox,
        cxpb=settings.crossover_p,
        mutpb=settings.mutation_p,
        ngen=settings.generations,
        verbose=False,
    )
    return tracker
