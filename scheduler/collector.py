"""The garbage collector's pace while a coordinator drives a run: fewer, later collections."""

from __future__ import annotations

import gc
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["YOUNG_THRESHOLD", "fewer_collections"]

# CPython collects its youngest generation every 700 net allocations of container objects,
# and each older collection walks everything that survived into it. A coordinator's heap is
# big and long-lived (two populations of trees, the engine, SQLAlchemy, redis-py) and every
# ask allocates many short-lived objects, so young collections came every few milliseconds
# (docs/measurements.md, `bench/scale.py --cpython-gc` row). The garbage is the same and
# goes the same way: reference counting frees most of it at once, and cycles wait for the
# next young collection, at most 50,000 allocations later; older generations keep CPython's.
YOUNG_THRESHOLD = 50_000

_lock = threading.Lock()
_holders = 0  # drives inside the context now (threads of one process share the collector)
_saved: tuple[int, int, int] | None = None


@contextmanager
def fewer_collections() -> Iterator[None]:
    """Raise the young generation's threshold to YOUNG_THRESHOLD while inside; the first
    to enter saves the process's thresholds and the last to leave puts them back."""
    global _holders, _saved
    with _lock:
        if _holders == 0:
            _saved = gc.get_threshold()
            young, *older = _saved
            gc.set_threshold(max(young, YOUNG_THRESHOLD), *older)
        _holders += 1
    try:
        yield
    finally:
        with _lock:
            _holders -= 1
            if _holders == 0 and _saved is not None:
                gc.set_threshold(*_saved)
                _saved = None
