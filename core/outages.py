"""An outage of a backing service as its log tells it: one line when it starts, one when it
ends, however many calls failed between; and the backoff of the calls that wait it out."""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

__all__ = ["Backoff", "Outage"]


@dataclass
class Backoff:
    """Waits that double from `first` up to `ceiling` seconds; `reset` after a success."""

    first: float = 0.5
    ceiling: float = 10.0
    _next: float = field(default=0.0, init=False)

    def delay(self) -> float:
        """The next wait, in seconds (the first after a reset is `first`)."""
        wait = self._next or self.first
        self._next = min(wait * 2, self.ceiling)
        return min(wait, self.ceiling)

    def reset(self) -> None:
        self._next = 0.0


@dataclass(eq=False)
class Outage:
    """Whether `service` is down, told to `log` on each change only (not on every failed call
    of a poll loop, which would log a line a second for as long as it lasts).

    Safe to share between threads, and with a signal handler of one of them (the lock is
    re-entrant, and nothing is logged while it is held)."""

    service: str
    log: logging.Logger
    started: float | None = field(default=None, init=False)  # monotonic, while down
    count: int = field(default=0, init=False)  # outages seen so far
    _lock: threading.RLock = field(default_factory=threading.RLock, init=False, repr=False)

    @property
    def down(self) -> bool:
        return self.started is not None

    def failed(self, error: BaseException | str, consequence: str = "waiting for it") -> bool:
        """A call failed: the first of an outage is logged (True), the others are not."""
        with self._lock:
            if self.started is not None:
                return False
            self.started = time.monotonic()
            self.count += 1
        self.log.warning("%s unreachable (%s); %s", self.service, _one_line(error), consequence)
        return True

    def answered(self) -> bool:
        """A call succeeded: the first after an outage is logged (True), the others are not."""
        with self._lock:
            if self.started is None:
                return False
            seconds = time.monotonic() - self.started
            self.started = None
        self.log.info("%s answers again after %.1f s", self.service, seconds)
        return True


def _one_line(error: BaseException | str) -> str:
    """The error's text on one line (its lines joined), at most 300 characters."""
    text = " ".join(str(error).split()) or type(error).__name__
    return text[:300]
