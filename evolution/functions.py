"""Versioned GP function sets: each primitive's arity, numpy kernel and export templates."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from evolution.exceptions import UnknownFunctionSetError

__all__ = [
    "DEFAULT_FUNCTION_SET",
    "PROTECTED_DIVISION_EPSILON",
    "VARIABLE",
    "FunctionSet",
    "Primitive",
    "function_set_names",
    "get_function_set",
    "register_function_set",
]

# The only variable of an EA-f program: the gait phase x in [0, 2*pi) (docs/thesis.md).
VARIABLE = "x"
# Koza's protected division returns 1 for a zero divisor; "zero" is |d| < 1e-6 here so a
# divisor that is zero only up to rounding does not blow a joint target up.
PROTECTED_DIVISION_EPSILON = 1e-6
DEFAULT_FUNCTION_SET = "gaitlab-1"

Kernel = Callable[..., Any]


def _pdiv(a: Any, b: Any) -> Any:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    with np.errstate(all="ignore"):
        return np.where(np.abs(b) < PROTECTED_DIVISION_EPSILON, 1.0, a / b)


@dataclass(frozen=True)
class Primitive:
    """One function of a set: LISP symbol, arity, numpy kernel and code templates.

    `python` and `c` are `str.format` templates over the argument expressions; `*_helper`
    is source the template relies on (emitted once per exported file).
    """

    name: str
    arity: int
    kernel: Kernel
    python: str
    c: str
    python_helper: str = ""
    c_helper: str = ""


@dataclass(frozen=True)
class FunctionSet:
    """A named, immutable set of primitives; a name is never reused for another set."""

    name: str
    primitives: tuple[Primitive, ...]
    _by_name: dict[str, Primitive] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [p.name for p in self.primitives]
        if len(set(names)) != len(names) or VARIABLE in names:
            raise ValueError(f"function set {self.name!r}: duplicate or reserved symbol")
        if any(p.arity < 1 for p in self.primitives):
            raise ValueError(f"function set {self.name!r}: primitives take arguments")
        object.__setattr__(self, "_by_name", {p.name: p for p in self.primitives})

    def get(self, symbol: str) -> Primitive | None:
        return self._by_name.get(symbol)

    def arity(self, symbol: str) -> int:
        """0 for the variable, the primitive's arity, or KeyError for an unknown symbol."""
        if symbol == VARIABLE:
            return 0
        return self._by_name[symbol].arity

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.primitives)


_PY_PDIV = (
    "def _pdiv(a, b):\n"
    f"    # protected division: |b| < {PROTECTED_DIVISION_EPSILON!r} gives 1\n"
    "    a = np.asarray(a, dtype=np.float64)\n"
    "    b = np.asarray(b, dtype=np.float64)\n"
    "    with np.errstate(all='ignore'):\n"
    f"        return np.where(np.abs(b) < {PROTECTED_DIVISION_EPSILON!r}, 1.0, a / b)\n"
)
_C_PDIV = (
    "static double gaitlab_pdiv(double a, double b)\n"
    f"{{\n    return fabs(b) < {PROTECTED_DIVISION_EPSILON!r} ? 1.0 : a / b;\n}}\n"
)
# numpy's maximum/minimum propagate NaN; C's fmax/fmin do not, so the C side spells it out.
_C_MAX = (
    "static double gaitlab_max(double a, double b)\n"
    "{\n    return (isnan(a) || isnan(b)) ? NAN : (a > b ? a : b);\n}\n"
)
_C_MIN = (
    "static double gaitlab_min(double a, double b)\n"
    "{\n    return (isnan(a) || isnan(b)) ? NAN : (a < b ? a : b);\n}\n"
)

# Thesis 5.1: + - * protected / sin cos.
_BASE = (
    Primitive("+", 2, np.add, "({0} + {1})", "({0} + {1})"),
    Primitive("-", 2, np.subtract, "({0} - {1})", "({0} - {1})"),
    Primitive("*", 2, np.multiply, "({0} * {1})", "({0} * {1})"),
    Primitive("/", 2, _pdiv, "_pdiv({0}, {1})", "gaitlab_pdiv({0}, {1})", _PY_PDIV, _C_PDIV),
    Primitive("sin", 1, np.sin, "np.sin({0})", "sin({0})"),
    Primitive("cos", 1, np.cos, "np.cos({0})", "cos({0})"),
)
_EXTRAS = (
    Primitive("abs", 1, np.abs, "np.abs({0})", "fabs({0})"),
    Primitive("max", 2, np.maximum, "np.maximum({0}, {1})", "gaitlab_max({0}, {1})", "", _C_MAX),
    Primitive("min", 2, np.minimum, "np.minimum({0}, {1})", "gaitlab_min({0}, {1})", "", _C_MIN),
)

_REGISTRY: dict[str, FunctionSet] = {}


def register_function_set(function_set: FunctionSet) -> FunctionSet:
    """Add a set under its name; re-registering a name with different primitives fails."""
    known = _REGISTRY.get(function_set.name)
    if known is not None and known.names != function_set.names:
        raise ValueError(f"function set {function_set.name!r} is already registered")
    _REGISTRY.setdefault(function_set.name, function_set)
    return _REGISTRY[function_set.name]


def get_function_set(name: str) -> FunctionSet:
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(_REGISTRY))
        raise UnknownFunctionSetError(f"unknown function set {name!r} (known: {known})") from None


def function_set_names() -> tuple[str, ...]:
    return tuple(sorted(_REGISTRY))


register_function_set(FunctionSet("gaitlab-1", _BASE))
register_function_set(FunctionSet("gaitlab-2", _BASE + _EXTRAS))
