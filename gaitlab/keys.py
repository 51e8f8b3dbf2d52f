"""Content hashes of pair evaluations (the evaluation cache) and deterministic job ids."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from typing import Any

from gaitlab.config import EVALUATION_VERSION

__all__ = ["cache_key", "job_id", "setup_digest"]


def _canonical(data: Any) -> bytes:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def setup_digest(setup: Mapping[str, Any]) -> str:
    """A hash of everything besides the pair that decides an evaluation's outcome."""
    return hashlib.sha256(_canonical({"setup": setup, "version": EVALUATION_VERSION})).hexdigest()


def cache_key(setup_hash: str, pair: Mapping[str, Any]) -> str:
    """(program text, sync parameters, robot/task/sim config, engine version) → sha256 hex.

    The request id is left out: the same pair asked for twice, in one run or in two, is the
    same evaluation.
    """
    body = {
        "setup": setup_hash,
        "programs": list(pair["programs"]),
        "function_set": pair["function_set"],
        "reversed": [bool(r) for r in pair["reversed"]],
        "phases": [float(p) for p in pair["phases"]],
    }
    return hashlib.sha256(_canonical(body)).hexdigest()


def job_id(run_id: int, request_ids: Sequence[str], attempt: int) -> str:
    """Same run, same batch, same attempt ⇒ same RQ job id."""
    digest = hashlib.sha256("\n".join(request_ids).encode()).hexdigest()[:12]
    return f"gaitlab-r{run_id}-{request_ids[0]}-n{len(request_ids)}-{digest}-a{attempt}"
