"""A strict LISP reader and printer for EA-f programs over a versioned function set."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from evolution.exceptions import ProgramSyntaxError, SyncSpecError, UnknownFunctionSetError
from evolution.functions import DEFAULT_FUNCTION_SET, VARIABLE, FunctionSet, get_function_set
from evolution.sync import parse_sync_item
from evolution.tree import Node, Tree

__all__ = [
    "MAX_DEPTH",
    "MAX_NODES",
    "MAX_TEXT",
    "ProgramFile",
    "format_tree",
    "parse_program_file",
    "parse_tree",
    "read_program_file",
]

# Defaults at the upper bounds ProgramsConfig allows, so anything the engine can breed
# parses; callers with a config pass its own (tighter) limits.
MAX_TEXT = 100_000
MAX_NODES = 100_000
MAX_DEPTH = 30

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_HEADER = re.compile(r";+\s*function[- ]set\s*:?\s*(\S+)")
_NOT_NUMBERS = frozenset({"inf", "+inf", "-inf", "infinity", "nan", "+nan", "-nan"})


@dataclass(frozen=True)
class _Token:
    text: str
    line: int
    column: int


@dataclass(frozen=True)
class ProgramFile:
    """What a program file holds: the segment trees, their function set, an optional sync."""

    programs: tuple[Tree, ...]
    function_set: str
    sync: tuple[tuple[bool, ...], tuple[float, ...]] | None


def _fail(token: _Token, reason: str) -> ProgramSyntaxError:
    return ProgramSyntaxError(reason, line=token.line, column=token.column)


def _tokens(text: str, max_text: int) -> tuple[list[_Token], list[_Token]]:
    """(tokens, comments); comments run from ';' to the end of the line."""
    if len(text) > max_text:
        line = text.count("\n", 0, max_text) + 1
        column = max_text - (text.rfind("\n", 0, max_text) + 1) + 1
        raise ProgramSyntaxError(
            f"text is {len(text)} characters, more than the limit of {max_text}",
            line=line,
            column=column,
        )
    tokens: list[_Token] = []
    comments: list[_Token] = []
    for number, row in enumerate(text.split("\n"), start=1):
        col = 0
        while col < len(row):
            char = row[col]
            if char in " \t\r\f\v":
                col += 1
            elif char == ";":
                comments.append(_Token(row[col:], number, col + 1))
                break
            elif char in "()":
                tokens.append(_Token(char, number, col + 1))
                col += 1
            elif not char.isprintable():
                raise ProgramSyntaxError(
                    f"unexpected character {char!r}", line=number, column=col + 1
                )
            else:
                start = col
                while col < len(row) and row[col] not in " \t\r\f\v;()" and row[col].isprintable():
                    col += 1
                tokens.append(_Token(row[start:col], number, start + 1))
    return tokens, comments


def _atom(token: _Token, fs: FunctionSet) -> Node:
    text = token.text
    if _NUMBER.match(text):
        value = float(text)
        if not math.isfinite(value):
            raise _fail(token, f"number {text!r} is not finite")
        return value
    if text.lower() in _NOT_NUMBERS:
        raise _fail(token, f"{text!r} is not a finite number")
    if text == VARIABLE:
        return VARIABLE
    primitive = fs.get(text)
    if primitive is not None:
        plural = "s" if primitive.arity > 1 else ""
        raise _fail(
            token, f"function {text!r} takes {primitive.arity} argument{plural}; write ({text} ...)"
        )
    raise _fail(token, f"unknown terminal {text!r} (terminals: {VARIABLE}, numbers)")


def _read(
    tokens: list[_Token], pos: int, fs: FunctionSet, max_nodes: int, max_depth: int
) -> tuple[Tree, int]:
    """One expression starting at tokens[pos]; returns the tree and the next position."""
    nodes: list[Node] = []
    # Open calls: ('(' token, primitive token, arity, [arguments read so far]).
    stack: list[tuple[_Token, _Token, int, list[int]]] = []
    while True:
        if pos >= len(tokens):
            paren, head = stack[-1][0], stack[-1][1]
            raise _fail(paren, f"unclosed call of {head.text!r}: expected ')'")
        token = tokens[pos]
        pos += 1
        if token.text == ")":
            if not stack:
                raise _fail(token, "unexpected ')'")
            _, opener, arity, count = stack.pop()
            if count[0] < arity:
                plural = "s" if arity > 1 else ""
                raise _fail(
                    token,
                    f"function {opener.text!r} takes {arity} argument{plural}, got {count[0]}",
                )
        else:
            if stack:
                _, opener, arity, count = stack[-1]
                if count[0] == arity:
                    raise _fail(
                        token,
                        f"function {opener.text!r} takes {arity} argument"
                        f"{'s' if arity > 1 else ''}; this is argument {arity + 1}",
                    )
                count[0] += 1
            if len(nodes) >= max_nodes:
                raise _fail(token, f"more than {max_nodes} nodes")
            if len(stack) > max_depth:
                raise _fail(token, f"deeper than the limit of {max_depth}")
            if token.text == "(":
                if pos >= len(tokens):
                    raise _fail(token, "unclosed '(': expected a function")
                head = tokens[pos]
                pos += 1
                if head.text == ")":
                    raise _fail(token, "empty call '()'")
                if head.text == "(":
                    raise _fail(head, "expected a function name after '('")
                primitive = fs.get(head.text)
                if primitive is None:
                    if head.text == VARIABLE or _NUMBER.match(head.text):
                        raise _fail(head, f"{head.text!r} is a terminal, not a function")
                    raise _fail(head, f"unknown function {head.text!r}")
                nodes.append(primitive.name)
                stack.append((token, head, primitive.arity, [0]))
            else:
                nodes.append(_atom(token, fs))
        if not stack:
            return Tree(tuple(nodes), fs.name), pos


def _function_set(name: str, token: _Token | None = None) -> FunctionSet:
    try:
        return get_function_set(name)
    except UnknownFunctionSetError as exc:
        if token is None:
            raise
        raise _fail(token, str(exc)) from None


def parse_tree(
    text: str,
    function_set: str = DEFAULT_FUNCTION_SET,
    *,
    max_text: int = MAX_TEXT,
    max_nodes: int = MAX_NODES,
    max_depth: int = MAX_DEPTH,
) -> Tree:
    """Exactly one s-expression (comments allowed) → Tree; ProgramSyntaxError otherwise."""
    fs = _function_set(function_set)
    tokens, _ = _tokens(text, max_text)
    if not tokens:
        raise ProgramSyntaxError("empty program: expected an expression", line=1, column=1)
    tree, pos = _read(tokens, 0, fs, max_nodes, max_depth)
    if pos < len(tokens):
        raise _fail(tokens[pos], f"unexpected {tokens[pos].text!r} after the expression")
    return tree


def _read_sync(tokens: list[_Token], pos: int) -> tuple[tuple[bool, ...], tuple[float, ...], int]:
    opener = tokens[pos]
    pos += 2  # '(' 'sync'
    items: list[tuple[bool, float]] = []
    while pos < len(tokens) and tokens[pos].text != ")":
        token = tokens[pos]
        if token.text == "(":
            raise _fail(token, "a sync item is dir:phase, e.g. +:1/4")
        if len(items) == 4:
            raise _fail(token, "a sync form has 4 items (legs FL, FR, BL, BR)")
        try:
            items.append(parse_sync_item(token.text))
        except SyncSpecError as exc:
            raise ProgramSyntaxError(
                exc.reason, line=token.line, column=token.column + exc.column - 1
            ) from None
        pos += 1
    if pos >= len(tokens):
        raise _fail(opener, "unclosed sync form: expected ')'")
    if len(items) != 4:
        raise _fail(tokens[pos], f"a sync form has 4 items (legs FL, FR, BL, BR), got {len(items)}")
    return tuple(r for r, _ in items), tuple(p for _, p in items), pos + 1


def read_program_file(
    text: str,
    *,
    function_set: str | None = None,
    segments: int = 3,
    max_text: int = MAX_TEXT,
    max_nodes: int = MAX_NODES,
    max_depth: int = MAX_DEPTH,
) -> ProgramFile:
    """A program file: optional `; function-set NAME` header, one s-expression per segment,
    and an optional `(sync +:0 +:1/2 -:1/4 -:3/4)` form."""
    tokens, comments = _tokens(text, max_text)
    first = tokens[0] if tokens else None
    declared: tuple[str, _Token] | None = None
    for comment in comments:
        if first is not None and (comment.line, comment.column) > (first.line, first.column):
            break
        match = _HEADER.match(comment.text)
        if match:
            declared = (match.group(1), comment)
            break
    if declared is not None and function_set is not None and declared[0] != function_set:
        raise _fail(
            declared[1], f"file declares function set {declared[0]!r}, not {function_set!r}"
        )
    name = function_set or (declared[0] if declared else DEFAULT_FUNCTION_SET)
    fs = _function_set(name, declared[1] if declared else None)
    programs: list[Tree] = []
    sync: tuple[tuple[bool, ...], tuple[float, ...]] | None = None
    pos = 0
    while pos < len(tokens):
        token = tokens[pos]
        is_sync = token.text == "(" and pos + 1 < len(tokens) and tokens[pos + 1].text == "sync"
        if is_sync:
            if sync is not None:
                raise _fail(token, "a second sync form")
            reversed_, phases, pos = _read_sync(tokens, pos)
            sync = (reversed_, phases)
            continue
        if sync is not None:
            raise _fail(token, "programs come before the sync form")
        if len(programs) == segments:
            raise _fail(token, f"more than {segments} programs (one per leg segment)")
        tree, pos = _read(tokens, pos, fs, max_nodes, max_depth)
        programs.append(tree)
    if len(programs) != segments:
        end = tokens[-1] if tokens else _Token("", 1, 1)
        raise _fail(end, f"expected {segments} programs (one per leg segment), got {len(programs)}")
    return ProgramFile(tuple(programs), fs.name, sync)


def parse_program_file(
    text: str,
    *,
    function_set: str | None = None,
    segments: int = 3,
    max_text: int = MAX_TEXT,
    max_nodes: int = MAX_NODES,
    max_depth: int = MAX_DEPTH,
) -> list[str]:
    """The canonical s-expression of each segment program of a file (see read_program_file)."""
    parsed = read_program_file(
        text,
        function_set=function_set,
        segments=segments,
        max_text=max_text,
        max_nodes=max_nodes,
        max_depth=max_depth,
    )
    return [format_tree(tree) for tree in parsed.programs]


def format_tree(tree: Tree) -> str:
    """Canonical one-line s-expression; constants as repr(float), so they read back exactly."""
    # A leaf closes the parentheses of every ancestor deeper than the next node: as many
    # as its depth exceeds the next node's (the last leaf closes them all).
    following = (*tree.depths[1:], 0)
    return " ".join(
        [
            f"({node}"
            if arity
            else (node if isinstance(node, str) else repr(float(node))) + ")" * (depth - after)
            for node, arity, depth, after in zip(
                tree.nodes, tree.arities, tree.depths, following, strict=True
            )
        ]
    )
