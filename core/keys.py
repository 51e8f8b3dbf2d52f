"""Content hashes of pair evaluations (the evaluation cache) and deterministic job ids."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from typing import Any

from core.config import EVALUATION_VERSION

__all__ = ["CACHE_KEY_LENGTH", "cache_key", "job_id", "run_token", "setup_digest"]

# Hex digits of a cache key: the first 120 bits of a SHA-256. Collisions stay out of reach
# (the birthday bound is 2^60 distinct pairs) and a key is a fraction of the bytes in the
# cache's and the evaluations' rows and indexes, where it is stored three times per
# evaluation. 15 bytes, not 16: with its length byte a key is 16, so an entry of the cache's
# primary key on PostgreSQL (an 8-byte header, then the key) fills 24 bytes, not 32.
CACHE_KEY_LENGTH = 30


def _canonical(data: Any) -> bytes:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def setup_digest(setup: Mapping[str, Any]) -> str:
    """A hash of everything besides the pair that decides an evaluation's outcome."""
    return hashlib.sha256(_canonical({"setup": setup, "version": EVALUATION_VERSION})).hexdigest()


def cache_key(setup_hash: str, pair: Mapping[str, Any]) -> str:
    """(program text, sync parameters, robot/task/sim config, engine version) → the first
    CACHE_KEY_LENGTH hex digits of their SHA-256.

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
    return hashlib.sha256(_canonical(body)).hexdigest()[:CACHE_KEY_LENGTH]


def run_token(run_id: int, created_at: str, setup_hash: str) -> str:
    """A run's name on the queue: stable across coordinators, distinct across databases.

    Run ids restart at 1 in every database, so the creation time and the setup hash are
    mixed in; two databases sharing one Redis never mistake each other's jobs.
    """
    digest = hashlib.sha256(f"{run_id}|{created_at}|{setup_hash}".encode()).hexdigest()[:10]
    return f"r{run_id}-{digest}"


def job_id(token: str, request_ids: Sequence[str], attempt: int) -> str:
    """Same run, same batch, same attempt ⇒ same RQ job id (a successor adopts the job)."""
    digest = hashlib.sha256("\n".join(request_ids).encode()).hexdigest()[:12]
    first = request_ids[0].replace(".", "_")  # RQ ids: letters, digits, _ and - only
    return f"gaitlab-{token}-{first}-n{len(request_ids)}-{digest}-a{attempt}"
