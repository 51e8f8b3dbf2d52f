"""A pair as text: a LISP program file, a numpy-only Python module, a C function (thesis 6.2.1).

Pure text generation from the trees; the generated code computes exactly what
`evolution.targets.tree_targets` computes (same operations in the same order), so with
IEEE doubles and no FMA contraction (`gcc -ffp-contract=off`) the numbers agree.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

from evolution.functions import VARIABLE, get_function_set
from evolution.lisp import format_tree
from evolution.sync import format_sync_spec
from evolution.targets import JOINT_LIMIT, TWO_PI
from evolution.tree import Tree

__all__ = ["export_c", "export_lisp", "export_pair", "export_python", "tree_expression"]

Format = Literal["lisp", "python", "c"]
_FORWARD = (False, False, False, False)
_IN_PHASE = (0.0, 0.0, 0.0, 0.0)


def _constant(value: float) -> str:
    text = repr(float(value))
    return f"({text})" if text.startswith("-") else text


def tree_expression(tree: Tree, language: Literal["python", "c"]) -> str:
    """The tree as one expression in `x`, built bottom-up (no recursion, any depth)."""
    fs = get_function_set(tree.function_set)
    stack: list[str] = []
    for node, arity in zip(reversed(tree.nodes), reversed(tree.arities), strict=True):
        if arity == 0:
            stack.append(VARIABLE if node == VARIABLE else _constant(float(node)))
            continue
        primitive = fs.get(str(node))
        assert primitive is not None
        args = [stack.pop() for _ in range(arity)]
        template = primitive.python if language == "python" else primitive.c
        stack.append(template.format(*args))
    (expression,) = stack
    return expression


def _helpers(trees: Sequence[Tree], language: Literal["python", "c"]) -> str:
    seen: list[str] = []
    for tree in trees:
        fs = get_function_set(tree.function_set)
        for node in tree.nodes:
            primitive = fs.get(node) if isinstance(node, str) else None
            if primitive is None:
                continue
            helper = primitive.python_helper if language == "python" else primitive.c_helper
            if helper and helper not in seen:
                seen.append(helper)
    return "\n\n".join(seen)


def export_lisp(
    trees: Sequence[Tree],
    reversed_: Sequence[bool] | None = None,
    phases: Sequence[float] | None = None,
    *,
    comments: Sequence[str] = (),
) -> str:
    """A program file that read_program_file reads back into the same trees and sync."""
    lines = [f"; function-set {trees[0].function_set}"]
    lines += [f"; {c}" for c in comments]
    for segment, tree in enumerate(trees):
        lines.append(f"; segment {segment}" + (" (nearest the body)" if segment == 0 else ""))
        lines.append(format_tree(tree))
    if reversed_ is not None and phases is not None:
        lines.append("; legs FL, FR, BL, BR as direction:phase (+ forward, - reversed)")
        spec = format_sync_spec(list(reversed_), list(phases)).replace(",", " ")
        lines.append(f"(sync {spec})")
    return "\n".join(lines) + "\n"


def _py_tuple(values: Sequence[object]) -> str:
    return "(" + ", ".join(repr(v) for v in values) + ("," if len(values) == 1 else "") + ")"


def export_python(
    trees: Sequence[Tree],
    reversed_: Sequence[bool] = _FORWARD,
    phases: Sequence[float] = _IN_PHASE,
    *,
    period: float = 1.0,
) -> str:
    """A self-contained module (numpy only): segment_j(x) and targets(t) → [..., 12]."""
    sources = "\n".join(f"    segment {j}: {format_tree(t)}" for j, t in enumerate(trees))
    constants = "\n".join(
        [
            f"FUNCTION_SET = {trees[0].function_set!r}",
            f"PERIOD = {float(period)!r}",
            f"REVERSED = {_py_tuple([bool(r) for r in reversed_])}",
            f"PHASES = {_py_tuple([float(p) for p in phases])}",
            f"JOINT_LIMIT = {JOINT_LIMIT!r}",
            f"TWO_PI = {TWO_PI!r}",
        ]
    )
    parts = [
        f'"""Gait exported by gaitlab (function set {trees[0].function_set}).\n\n'
        "targets(t): the 12 joint angles at time t (s), column leg * 3 + segment, legs FL,\n"
        "FR, BL, BR; segment_j(x): program j at phase x in [0, 2*pi).\n\n"
        f'{sources}\n"""\n\nimport numpy as np\n\n{constants}\n',
    ]
    helpers = _helpers(trees, "python")
    if helpers:
        parts.append(helpers)
    for j, tree in enumerate(trees):
        parts.append(
            f"def segment_{j}(x):\n"
            "    x = np.asarray(x, dtype=np.float64)\n"
            "    with np.errstate(all='ignore'):\n"
            f"        value = {tree_expression(tree, 'python')}\n"
            "    return np.broadcast_to(np.asarray(value, dtype=np.float64), x.shape).copy()\n"
        )
    names = ", ".join(f"segment_{j}" for j in range(len(trees)))
    parts.append(f"SEGMENTS = ({names}{',' if len(trees) == 1 else ''})\n")
    parts.append(
        "def leg_phase(t, leg):\n"
        "    t = np.asarray(t, dtype=np.float64)\n"
        "    sign = -1.0 if REVERSED[leg] else 1.0\n"
        "    u = sign * t / PERIOD + PHASES[leg]\n"
        "    frac = u - np.floor(u)\n"
        "    frac = np.where(frac >= 1.0, 0.0, frac)\n"
        "    return TWO_PI * frac\n\n\n"
        "def targets(t):\n"
        "    t = np.asarray(t, dtype=np.float64)\n"
        "    out = np.zeros(t.shape + (12,), dtype=np.float64)\n"
        "    for leg in range(4):\n"
        "        x = leg_phase(t, leg)\n"
        "        for segment, program in enumerate(SEGMENTS):\n"
        "            value = np.nan_to_num(\n"
        "                program(x), nan=0.0, posinf=JOINT_LIMIT, neginf=-JOINT_LIMIT\n"
        "            )\n"
        "            out[..., leg * 3 + segment] = np.clip(value, -JOINT_LIMIT, JOINT_LIMIT)\n"
        "    return out\n"
    )
    return "\n\n".join(parts)


def export_c(
    trees: Sequence[Tree],
    reversed_: Sequence[bool] = _FORWARD,
    phases: Sequence[float] = _IN_PHASE,
    *,
    period: float = 1.0,
    main: bool = False,
    prefix: str = "gaitlab",
) -> str:
    """C99: `double P_segment_j(double x)` and `void P_targets(double t, double out[12])`;
    with `main`, a program printing `t` and the 12 angles per step (args: steps, dt)."""
    sources = "\n".join(f" *   segment {j}: {format_tree(t)}" for j, t in enumerate(trees))
    head = [
        f"/* Gait exported by gaitlab (function set {trees[0].function_set}).\n"
        f"{sources}\n"
        " * Build: gcc -O2 -ffp-contract=off gait.c -lm (no FMA, to match numpy exactly).\n */",
        "#include <math.h>",
    ]
    if main:
        head += ["#include <stdio.h>", "#include <stdlib.h>"]
    flags = ", ".join("1" if r else "0" for r in reversed_)
    shifts = ", ".join(repr(float(p)) for p in phases)
    body = [
        "\n".join(head),
        f"static const double {prefix}_period = {float(period)!r};\n"
        f"static const int {prefix}_reversed[4] = {{{flags}}};\n"
        f"static const double {prefix}_phases[4] = {{{shifts}}};",
    ]
    helpers = _helpers(trees, "c")
    if helpers:
        body.append(helpers)
    for j, tree in enumerate(trees):
        body.append(
            f"double {prefix}_segment_{j}(double x)\n{{\n"
            f"    return {tree_expression(tree, 'c')};\n}}"
        )
    limit = repr(JOINT_LIMIT)
    calls = "\n".join(
        f"        out[leg * 3 + {j}] = {prefix}_clip({prefix}_segment_{j}(x));"
        for j in range(len(trees))
    )
    body.append(
        f"static double {prefix}_clip(double v)\n{{\n"
        f"    if (isnan(v)) return 0.0;\n"
        f"    if (v > {limit}) return {limit};\n"
        f"    if (v < -{limit}) return -{limit};\n"
        "    return v;\n}"
    )
    body.append(
        f"void {prefix}_targets(double t, double out[12])\n{{\n"
        "    for (int leg = 0; leg < 4; ++leg) {\n"
        f"        double sign = {prefix}_reversed[leg] ? -1.0 : 1.0;\n"
        f"        double u = sign * t / {prefix}_period + {prefix}_phases[leg];\n"
        "        double frac = u - floor(u);\n"
        "        if (frac >= 1.0) frac = 0.0;\n"
        f"        double x = {TWO_PI!r} * frac;\n"
        f"        for (int j = {len(trees)}; j < 3; ++j) out[leg * 3 + j] = 0.0;\n"
        f"{calls}\n"
        "    }\n}"
    )
    if main:
        body.append(
            "int main(int argc, char **argv)\n{\n"
            "    int steps = argc > 1 ? atoi(argv[1]) : 1000;\n"
            "    double dt = argc > 2 ? atof(argv[2]) : 0.01;\n"
            "    double out[12];\n"
            "    for (int k = 0; k < steps; ++k) {\n"
            "        double t = (double)k * dt;\n"
            f"        {prefix}_targets(t, out);\n"
            '        printf("%.17g", t);\n'
            '        for (int j = 0; j < 12; ++j) printf(" %.17g", out[j]);\n'
            '        printf("\\n");\n'
            "    }\n    return 0;\n}"
        )
    return "\n\n".join(body) + "\n"


def export_pair(
    fmt: Format,
    trees: Sequence[Tree],
    reversed_: Sequence[bool] = _FORWARD,
    phases: Sequence[float] = _IN_PHASE,
    *,
    period: float = 1.0,
    main: bool = False,
) -> str:
    if fmt == "lisp":
        return export_lisp(trees, reversed_, phases)
    if fmt == "python":
        return export_python(trees, reversed_, phases, period=period)
    if fmt == "c":
        return export_c(trees, reversed_, phases, period=period, main=main)
    raise ValueError(f"unknown export format {fmt!r} (lisp, python, c)")
