"""Immutable GP expression trees stored as prefix arrays over a named function set."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from evolution.exceptions import InvalidTreeError, UnknownFunctionSetError
from evolution.functions import DEFAULT_FUNCTION_SET, VARIABLE, get_function_set

__all__ = ["Node", "Tree", "node_depths", "subtree_end", "subtree_height"]

# A node is a primitive's symbol, the variable "x", or a constant (an ephemeral random
# constant frozen at creation).
Node = str | float


@dataclass(frozen=True, slots=True)
class Tree:
    """A tree in prefix order; built valid or not at all.

    Depth counts edges as in DEAP's `height`: a lone terminal has depth 0, so Koza's
    static limit of 17 means 17 edges from the root to the deepest leaf.
    """

    nodes: tuple[Node, ...]
    function_set: str = DEFAULT_FUNCTION_SET
    arities: tuple[int, ...] = field(init=False, repr=False, compare=False)
    depth: int = field(init=False, repr=False, compare=False)
    # The depth (edges from the root) of every node, in prefix order.
    depths: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            fs = get_function_set(self.function_set)
        except UnknownFunctionSetError as exc:
            raise InvalidTreeError(str(exc)) from None
        arities: list[int] = []
        for node in self.nodes:
            if isinstance(node, str):
                if node == VARIABLE:
                    arities.append(0)
                    continue
                primitive = fs.get(node)
                if primitive is None:
                    raise InvalidTreeError(
                        f"unknown symbol {node!r} in function set {self.function_set!r}"
                    )
                arities.append(primitive.arity)
            elif isinstance(node, float) and not isinstance(node, bool):
                if not math.isfinite(node):
                    raise InvalidTreeError(f"constant {node!r} is not finite")
                arities.append(0)
            else:
                raise InvalidTreeError(f"node {node!r} is neither a symbol nor a float")
        object.__setattr__(self, "arities", tuple(arities))
        object.__setattr__(self, "depths", _depths(self.arities))
        object.__setattr__(self, "depth", max(self.depths))

    @classmethod
    def assembled(
        cls,
        nodes: tuple[Node, ...],
        function_set: str,
        arities: tuple[int, ...],
        depths: tuple[int, ...],
    ) -> Tree:
        """A tree whose arities and node depths are already known, not checked again.

        For the operators only: they build trees from pieces of valid trees (and from
        nodes they draw from the function set), so every symbol is known, every constant
        finite and the shape whole by construction, and the pieces' arities and depths
        are the child's. Checking them again was most of what breeding cost
        (tests/evolution/test_operators.py checks that what they build is what Tree() reads).
        """
        tree = object.__new__(cls)
        object.__setattr__(tree, "nodes", nodes)
        object.__setattr__(tree, "function_set", function_set)
        object.__setattr__(tree, "arities", arities)
        object.__setattr__(tree, "depths", depths)
        object.__setattr__(tree, "depth", max(depths))
        return tree

    @property
    def size(self) -> int:
        return len(self.nodes)

    def __len__(self) -> int:
        return len(self.nodes)


def _depths(arities: tuple[int, ...]) -> tuple[int, ...]:
    # Every node's depth; InvalidTreeError unless the arities make exactly one whole tree.
    if not arities:
        raise InvalidTreeError("empty tree")
    open_children: list[int] = []  # children still expected by each open ancestor
    depths: list[int] = []
    for position, arity in enumerate(arities):
        if position and not open_children:
            raise InvalidTreeError(f"node {position} lies after the end of the tree")
        depths.append(len(open_children))
        if arity:
            open_children.append(arity)
            continue
        while open_children:
            open_children[-1] -= 1
            if open_children[-1]:
                break
            open_children.pop()
    if open_children:
        raise InvalidTreeError("the tree ends before all arguments are given")
    return tuple(depths)


def subtree_end(tree: Tree, start: int) -> int:
    """One past the last index of the subtree rooted at `start`."""
    arities = tree.arities
    need = 1
    end = start
    while need:
        need += arities[end] - 1
        end += 1
    return end


def node_depths(tree: Tree) -> list[int]:
    """The depth (edges from the root) of every node, in prefix order."""
    return list(tree.depths)


def subtree_height(tree: Tree, start: int) -> int:
    """Height of the subtree at `start` (0 for a terminal)."""
    end = subtree_end(tree, start)
    return max(tree.depths[start:end]) - tree.depths[start]
