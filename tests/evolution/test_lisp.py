"""The LISP reader and printer: round trips, canonical form, and clean positioned errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evolution.exceptions import InvalidTreeError, ProgramSyntaxError, UnknownFunctionSetError
from evolution.functions import get_function_set
from evolution.lisp import format_tree, parse_program_file, parse_tree, read_program_file
from evolution.operators import generate_half_and_half
from evolution.tree import Tree


def random_tree(seed: int, function_set: str = "gaitlab-1", depth: int = 6) -> Tree:
    rng = np.random.default_rng(seed)
    return generate_half_and_half(rng, get_function_set(function_set), 0, depth, (-5.0, 5.0))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["gaitlab-1", "gaitlab-2"]))
def test_parse_of_format_is_the_same_tree(seed: int, function_set: str) -> None:
    tree = random_tree(seed, function_set)
    text = format_tree(tree)
    again = parse_tree(text, function_set)
    assert again == tree
    assert again.depth == tree.depth
    assert format_tree(again) == text  # canonical: a fixed point


@settings(max_examples=100, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_constants_round_trip_exactly(value: float) -> None:
    tree = parse_tree(format_tree(Tree(("+", "x", value))))
    assert tree.nodes[2] == value
    assert repr(tree.nodes[2]) == repr(float(value))


def test_format_normalises_whitespace_comments_and_numbers() -> None:
    text = "( +  x ; the phase\n\t(sin  1)  )"
    assert format_tree(parse_tree(text)) == "(+ x (sin 1.0))"
    assert format_tree(parse_tree("(* 1e3 -.5)")) == "(* 1000.0 -0.5)"
    assert format_tree(parse_tree("x")) == "x"
    assert format_tree(parse_tree("-2")) == "-2.0"


@pytest.mark.parametrize(
    ("text", "line", "column", "message"),
    [
        ("(+ x\n (exp x))", 2, 3, "unknown function 'exp'"),
        ("(+ x)", 1, 5, "function '+' takes 2 arguments, got 1"),
        ("(+ x x x)", 1, 8, "this is argument 3"),
        ("(sin x", 1, 1, "unclosed call of 'sin'"),
        (")", 1, 1, "unexpected ')'"),
        ("x y", 1, 3, "unexpected 'y' after the expression"),
        ("(x 1)", 1, 2, "'x' is a terminal, not a function"),
        ("(1.5 x)", 1, 2, "'1.5' is a terminal, not a function"),
        ("sin", 1, 1, "function 'sin' takes 1 argument"),
        ("(+ x inf)", 1, 6, "'inf' is not a finite number"),
        ("(+ x nan)", 1, 6, "'nan' is not a finite number"),
        ("(+ x 1e999)", 1, 6, "number '1e999' is not finite"),
        ("()", 1, 1, "empty call '()'"),
        ("", 1, 1, "empty program"),
        ("; only a comment", 1, 1, "empty program"),
        ("(+ x y)", 1, 6, "unknown terminal 'y'"),
        ("(+ x\n\n   (abs x))", 3, 5, "unknown function 'abs'"),
        ("(+ x \x00)", 1, 6, "unexpected character"),
        ("((+ x x) x)", 1, 2, "expected a function name after '('"),
        ("(", 1, 1, "unclosed '('"),
    ],
)
def test_malformed_programs_fail_at_the_right_place(
    text: str, line: int, column: int, message: str
) -> None:
    with pytest.raises(ProgramSyntaxError) as caught:
        parse_tree(text)
    error = caught.value
    assert (error.line, error.column) == (line, column), str(error)
    assert message in error.reason
    assert str(error).startswith(f"line {line}, column {column}: ")


def test_limits_on_depth_nodes_and_text() -> None:
    deep = "(sin " * 31 + "x" + ")" * 31
    with pytest.raises(ProgramSyntaxError, match="deeper than the limit of 30"):
        parse_tree(deep)
    assert parse_tree(deep, max_depth=31).depth == 31
    with pytest.raises(ProgramSyntaxError, match="more than 4 nodes") as caught:
        parse_tree("(+ (+ x x) (+ x x))", max_nodes=4)
    assert caught.value.column == 12
    with pytest.raises(ProgramSyntaxError, match="more than the limit of 10"):
        parse_tree("(+ x 0.123456789)", max_text=10)


def test_deep_text_does_not_hit_python_recursion() -> None:
    depth = 5000
    text = "(sin " * depth + "x" + ")" * depth
    assert parse_tree(text, max_depth=depth).depth == depth


def test_extended_function_set_parses_only_under_its_name() -> None:
    tree = parse_tree("(max (abs x) (min x 0.5))", "gaitlab-2")
    assert tree.function_set == "gaitlab-2"
    with pytest.raises(ProgramSyntaxError, match="unknown function 'max'"):
        parse_tree("(max (abs x) (min x 0.5))", "gaitlab-1")
    with pytest.raises(UnknownFunctionSetError, match="gaitlab-9"):
        parse_tree("x", "gaitlab-9")


def test_trees_are_validated_when_built() -> None:
    with pytest.raises(InvalidTreeError):
        Tree(("+", "x"))
    with pytest.raises(InvalidTreeError):
        Tree(("x", "x"))
    with pytest.raises(InvalidTreeError):
        Tree(("exp", "x"))
    with pytest.raises(InvalidTreeError):
        Tree(("+", "x", float("nan")))
    assert Tree(("x",)).depth == 0
    assert Tree(("+", "x", ("sin"), "x")).depth == 2


PROGRAM_FILE = """\
; function-set gaitlab-1
; a crab gait
(* 0.8 (sin x))   ; segment 0
(* 0.5
   (cos x))
(/ x 3)
(sync +:0 -:1/2 +:1/4 -:0.75)
"""


def test_program_file_with_header_comments_and_sync() -> None:
    parsed = read_program_file(PROGRAM_FILE)
    assert parsed.function_set == "gaitlab-1"
    assert [format_tree(t) for t in parsed.programs] == [
        "(* 0.8 (sin x))",
        "(* 0.5 (cos x))",
        "(/ x 3.0)",
    ]
    assert parsed.sync == ((False, True, False, True), (0.0, 0.5, 0.25, 0.75))
    assert parse_program_file(PROGRAM_FILE) == [format_tree(t) for t in parsed.programs]


@pytest.mark.parametrize(
    ("text", "line", "column", "message"),
    [
        ("x\nx", 2, 1, "expected 3 programs"),
        ("x x x x", 1, 7, "more than 3 programs"),
        ("x x x (sync +:0 +:0 +:0)", 1, 24, "got 3"),
        ("x x x (sync +:0 +:0 *:0 +:0)", 1, 21, "direction must be + or -"),
        ("x x x (sync +:0 +:0 +:5/4 +:0)", 1, 23, "phase must be in [0, 1)"),
        ("x x (sync +:0 +:0 +:0 +:0) x", 1, 28, "programs come before the sync form"),
        ("; function-set gaitlab-7\nx x x", 1, 1, "unknown function set 'gaitlab-7'"),
    ],
)
def test_malformed_program_files(text: str, line: int, column: int, message: str) -> None:
    with pytest.raises(ProgramSyntaxError) as caught:
        read_program_file(text)
    assert (caught.value.line, caught.value.column) == (line, column), str(caught.value)
    assert message in caught.value.reason


def test_file_header_and_requested_set_must_agree() -> None:
    text = "; function-set gaitlab-2\n(abs x) x x\n"
    assert read_program_file(text).function_set == "gaitlab-2"
    assert read_program_file(text, function_set="gaitlab-2").programs[0].nodes == ("abs", "x")
    with pytest.raises(ProgramSyntaxError, match="declares function set 'gaitlab-2'"):
        read_program_file(text, function_set="gaitlab-1")
    assert len(parse_program_file("x", segments=1)) == 1
