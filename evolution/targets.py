"""Joint-target arrays of a pair: trees evaluated vectorised over the episode's phases."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from body.legs import JOINTS, LEGS, SEGMENTS
from evolution.functions import VARIABLE, get_function_set
from evolution.lisp import parse_tree
from evolution.records import Pair
from evolution.tree import Tree

__all__ = [
    "JOINT_LIMIT",
    "TWO_PI",
    "evaluate_tree",
    "leg_phases",
    "pair_targets",
    "sanitize",
    "tree_targets",
]

FloatArray = npt.NDArray[np.float64]

JOINT_LIMIT = math.pi / 2  # hinge range ±pi/2 (thesis 2.2)
TWO_PI = 2.0 * math.pi


def evaluate_tree(tree: Tree, x: npt.ArrayLike) -> FloatArray:
    """f(x) for every phase at once: one numpy operation per node, never per phase.

    Raw IEEE values: inf and nan may come out (see `sanitize`).
    """
    phases = np.asarray(x, dtype=np.float64)
    fs = get_function_set(tree.function_set)
    stack: list[FloatArray | np.float64] = []
    with np.errstate(all="ignore"):
        for node, arity in zip(reversed(tree.nodes), reversed(tree.arities), strict=True):
            if arity == 0:
                stack.append(phases if node == VARIABLE else np.float64(node))
                continue
            primitive = fs.get(node)  # type: ignore[arg-type]
            assert primitive is not None
            args = [stack.pop() for _ in range(arity)]  # prefix reversed: first arg on top
            stack.append(primitive.kernel(*args))
    (result,) = stack
    return np.broadcast_to(np.asarray(result, dtype=np.float64), phases.shape).copy()


def sanitize(values: FloatArray, joint_limit: float = JOINT_LIMIT) -> FloatArray:
    """angle = clip(f, -limit, limit) with nan → 0 and ±inf → ±limit: nothing non-finite leaves."""
    clean = np.nan_to_num(values, nan=0.0, posinf=joint_limit, neginf=-joint_limit)
    return np.clip(clean, -joint_limit, joint_limit)


def leg_phases(
    reversed_: Sequence[bool], phases: Sequence[float], *, steps: int, dt: float, period: float
) -> FloatArray:
    """x[leg, k] = 2*pi*frac(s*t_k/T + shift_leg), t_k = k*dt, s = -1 for a reversed leg."""
    t = np.arange(steps, dtype=np.float64) * dt
    sign = np.where(np.asarray(reversed_, dtype=bool), -1.0, 1.0)[:, None]
    shift = np.asarray(phases, dtype=np.float64)[:, None]
    u = sign * t[None, :] / period + shift
    frac = u - np.floor(u)
    frac = np.where(frac >= 1.0, 0.0, frac)  # rounding can give 1.0 for u just below 0
    result: FloatArray = TWO_PI * frac
    return result


def tree_targets(
    trees: Sequence[Tree],
    reversed_: Sequence[bool],
    phases: Sequence[float],
    *,
    steps: int,
    dt: float,
    period: float,
    active_legs: Sequence[int] = (0, 1, 2, 3),
    joint_limit: float = JOINT_LIMIT,
) -> FloatArray:
    """[steps, 12] angles, column leg*3 + segment; inactive legs and missing segments are 0.

    The phase grid repeats every period, so each tree is evaluated once on the distinct
    phases of all legs (about 100 per leg at 10 ms and T = 1 s) and gathered back.
    """
    if len(reversed_) != LEGS or len(phases) != LEGS:
        raise ValueError(f"reversed and phases need {LEGS} values (legs FL, FR, BL, BR)")
    if len(trees) > SEGMENTS:
        raise ValueError(f"at most {SEGMENTS} segment programs, got {len(trees)}")
    out = np.zeros((steps, JOINTS), dtype=np.float64)
    legs = sorted({int(leg) for leg in active_legs})
    if not legs or steps == 0:
        return out
    x = leg_phases(reversed_, phases, steps=steps, dt=dt, period=period)[legs]
    unique, inverse = np.unique(x, return_inverse=True)
    inverse = inverse.reshape(x.shape)
    for segment, tree in enumerate(trees):
        values = sanitize(evaluate_tree(tree, unique), joint_limit)
        for row, leg in enumerate(legs):
            out[:, leg * SEGMENTS + segment] = values[inverse[row]]
    return out


@lru_cache(maxsize=8192)
def _parsed(text: str, function_set: str) -> Tree:
    return parse_tree(text, function_set)


def pair_targets(
    pair: Pair,
    *,
    steps: int,
    dt: float,
    period: float,
    active_legs: Sequence[int] = (0, 1, 2, 3),
) -> FloatArray:
    """The target array the sim runs for one pair (docs/architecture.md)."""
    trees = [_parsed(str(text), pair.function_set) for text in pair.programs]
    return tree_targets(
        trees,
        pair.reversed,
        pair.phases,
        steps=steps,
        dt=dt,
        period=period,
        active_legs=active_legs,
    )
