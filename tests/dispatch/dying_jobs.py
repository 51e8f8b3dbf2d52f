"""A job function whose process dies on its first call, like a worker killed mid-job."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any


def evaluate_batch(payload: dict[str, Any]) -> dict[str, Any]:
    marker = Path(payload["marker"])
    if not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return {"worker": str(os.getpid()), "results": [], "seconds": 0.0}
