"""Exports: the C function compiles and agrees with numpy; so does the Python module; LISP
reads back into the same pair."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from evolution.export import export_c, export_lisp, export_pair, export_python
from evolution.functions import get_function_set
from evolution.lisp import parse_tree, read_program_file
from evolution.operators import random_program
from evolution.targets import evaluate_tree, tree_targets
from evolution.tree import Tree

STEPS, DT, PERIOD = 1000, 0.01, 1.0
SYNC = ((False, True, False, True), (0.0, 0.5, 1 / 3, 10 / 11))


def pairs() -> list[tuple[str, tuple[Tree, ...]]]:
    """Hand-written trees that hit every primitive and every guard, and random ones."""
    cases: list[tuple[str, tuple[Tree, ...]]] = [
        (
            "guards",
            (
                parse_tree("(+ (sin x) (/ x (- x x)))"),  # protected division by zero
                parse_tree("(* -0.5 (cos (* x (* x 1e300))))"),  # inf → cos → nan → 0
                parse_tree("(/ 1.0 (- x 3.0))"),  # a pole, clipped
            ),
        ),
        (
            "extras",
            (
                parse_tree("(max (abs (- x 3.0)) (min x (* 1e300 (* 1e300 x))))", "gaitlab-2"),
                parse_tree("(min (sin x) (max (cos x) (- 0.0 (* 1e300 1e300))))", "gaitlab-2"),
                parse_tree("0.25", "gaitlab-2"),
            ),
        ),
    ]
    for seed in range(4):
        rng = np.random.default_rng(seed)
        name = "gaitlab-1" if seed % 2 else "gaitlab-2"
        cases.append(
            (f"random{seed}", random_program(rng, get_function_set(name), 3, 2, 7, (-1.0, 1.0)))
        )
    return cases


CASES = pairs()
IDS = [name for name, _ in CASES]


def reference(trees: tuple[Tree, ...]) -> np.ndarray:
    return tree_targets(trees, *SYNC, steps=STEPS, dt=DT, period=PERIOD)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
@pytest.mark.parametrize(("name", "trees"), CASES, ids=IDS)
def test_c_export_compiles_and_matches_numpy(
    name: str, trees: tuple[Tree, ...], tmp_path: Path
) -> None:
    source = tmp_path / "gait.c"
    source.write_text(export_c(trees, *SYNC, period=PERIOD, main=True))
    binary = tmp_path / "gait"
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-Wall",
            "-Werror",
            "-ffp-contract=off",
            str(source),
            "-o",
            str(binary),
            "-lm",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    out = subprocess.run(
        [str(binary), str(STEPS), str(DT)], check=True, capture_output=True, text=True
    ).stdout
    table = np.array([[float(v) for v in line.split()] for line in out.splitlines()])
    assert table.shape == (STEPS, 13)
    assert np.allclose(table[:, 0], np.arange(STEPS) * DT, rtol=0, atol=1e-12)
    assert np.allclose(table[:, 1:], reference(trees), rtol=1e-9, atol=1e-9)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_c_segment_functions_on_a_thousand_phases(tmp_path: Path) -> None:
    trees = CASES[0][1]
    harness = export_c(trees, *SYNC) + (
        "#include <stdio.h>\nint main(void)\n{\n"
        "    for (int i = 0; i < 1000; ++i) {\n"
        "        double x = 6.283185307179586 * i / 1000.0;\n"
        '        printf("%.17g %.17g %.17g\\n", gaitlab_segment_0(x), gaitlab_segment_1(x),'
        " gaitlab_segment_2(x));\n    }\n    return 0;\n}\n"
    )
    (tmp_path / "h.c").write_text(harness)
    subprocess.run(
        ["gcc", "-std=c99", "-O2", str(tmp_path / "h.c"), "-o", str(tmp_path / "h"), "-lm"],
        check=True,
    )
    out = subprocess.run([str(tmp_path / "h")], check=True, capture_output=True, text=True).stdout
    got = np.array([[float(v) for v in line.split()] for line in out.splitlines()])
    x = 6.283185307179586 * np.arange(1000) / 1000.0
    for j, tree in enumerate(trees):
        expected = evaluate_tree(tree, x)
        assert np.array_equal(np.isnan(got[:, j]), np.isnan(expected))
        finite = ~np.isnan(expected)
        assert np.allclose(got[finite, j], expected[finite], rtol=1e-9, atol=1e-9)


def load(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(("name", "trees"), CASES, ids=IDS)
def test_python_export_matches_numpy(name: str, trees: tuple[Tree, ...], tmp_path: Path) -> None:
    path = tmp_path / f"gait_{name}.py"
    path.write_text(export_python(trees, *SYNC, period=PERIOD))
    module = load(path)
    t = np.arange(STEPS) * DT
    assert np.array_equal(module.targets(t), reference(trees))
    assert module.targets(0.37).shape == (12,)
    x = np.linspace(0, 2 * np.pi, 1000, endpoint=False)
    for j, tree in enumerate(trees):
        assert np.array_equal(
            getattr(module, f"segment_{j}")(x), evaluate_tree(tree, x), equal_nan=True
        )


@pytest.mark.parametrize(("name", "trees"), CASES, ids=IDS)
def test_lisp_export_reads_back_into_the_same_pair(name: str, trees: tuple[Tree, ...]) -> None:
    text = export_lisp(trees, *SYNC, comments=["fitness 0.5, generation 3"])
    parsed = read_program_file(text)
    assert parsed.programs == trees
    assert parsed.function_set == trees[0].function_set
    assert parsed.sync == SYNC
    assert export_pair("lisp", trees, *SYNC) == export_lisp(trees, *SYNC)


def test_python_export_of_fewer_segments(tmp_path: Path) -> None:
    trees = (parse_tree("(* 0.5 x)"),)
    path = tmp_path / "one.py"
    path.write_text(export_python(trees))
    module = load(path)
    out = module.targets(np.arange(10) * DT)
    assert (out[:, 1:3] == 0).all() and (out[1:, 0] > 0).all()


def test_unknown_format() -> None:
    with pytest.raises(ValueError, match="unknown export format"):
        export_pair("rust", CASES[0][1])  # type: ignore[arg-type]
