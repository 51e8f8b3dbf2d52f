"""A CPU ledger for benchmarks: process CPU seconds spent in named methods, nested calls
counted once (by the outermost), the rest of a span left to whoever asks."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["Ledger"]


class Ledger:
    """Process CPU (time.process_time) by label; a call inside a timed call is the outer
    one's, so the parts add up to no more than the whole."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._depth = 0

    def wrap(self, label: str, function: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(function)
        def timed(*args: Any, **kwargs: Any) -> Any:
            if self._depth:
                return function(*args, **kwargs)
            self._depth += 1
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                self.cpu[label] = self.cpu.get(label, 0.0) + time.process_time() - start
                self.calls[label] = self.calls.get(label, 0) + 1
                self._depth -= 1

        return timed

    def instrument(self, cls: type, names: Iterable[str], prefix: str) -> type:
        """A subclass of `cls` whose methods `names` are timed as `prefix.name`."""
        methods = {n: self.wrap(f"{prefix}.{n}", getattr(cls, n)) for n in names}
        return type(f"Timed{cls.__name__}", (cls,), methods)

    def copy(self) -> Ledger:
        """The figures so far (what is timed later is not in them)."""
        copied = Ledger()
        copied.cpu, copied.calls = dict(self.cpu), dict(self.calls)
        return copied

    def lines(self, evaluations: int, total: float) -> list[str]:
        """One line per label, largest first, in ms per evaluation, and what is left."""
        out = []
        for label, cpu in sorted(self.cpu.items(), key=lambda kv: -kv[1]):
            out.append(
                f"{label:34s} {cpu / evaluations * 1000:7.3f} ms/eval "
                f"({self.calls[label]} calls, {cpu / self.calls[label] * 1000:.2f} ms each)"
            )
        rest = total - sum(self.cpu.values())
        label = "the rest (coordinator, flight)"
        out.append(f"{label:34s} {rest / evaluations * 1000:7.3f} ms/eval")
        return out
