"""No tracked file speaks of how the project was made: no numbered work periods, ticket
numbers, outside digests or folders outside the repository; the project cites the thesis
by its sections and its measurements by date, commit and machine (docs/measurements.md)."""

from __future__ import annotations

import re
import subprocess

from tests.scheduler.fleet import ROOT

# Each pattern is assembled from pieces so that this file does not match it itself.
_WORD = re.IGNORECASE
PATTERNS: tuple[re.Pattern[str], ...] = (
    re.compile(r"\bsess" + r"ions? [0-9]", _WORD),  # a numbered work period
    re.compile(r"\bsess" + r"ion[- ]by[- ]session\b", _WORD),
    re.compile(r"\b(?:working|fit an?) sess" + r"ions?\b", _WORD),
    re.compile(r"\bSP" + r"EC\b"),  # the outside digest, in capitals (a sync spec is fine)
    re.compile(r"\bsp" + r"ec\.md\b", _WORD),
    re.compile(r"\.\./sha" + r"red\b", _WORD),
    re.compile(r"\bwork/sha" + r"red\b", _WORD),
    re.compile(r"\biss" + r"ues? #?[0-9]+", _WORD),  # a ticket number
    re.compile(r"\(#" + r"[0-9]+\)"),
)

# Paths whose text another change is rewriting; the integrator empties this once it lands.
KNOWN_PENDING: tuple[str, ...] = ()


def _tracked() -> list[str]:
    listing = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout
    return [name for name in listing.decode().split("\0") if name]


def _offences(name: str) -> list[str]:
    path = ROOT / name
    if not path.is_file():
        return []  # deleted in the working tree, not yet in the index
    raw = path.read_bytes()
    if b"\0" in raw[:8192]:
        return []  # binary: screenshots, figures
    text = raw.decode("utf-8", errors="replace")
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        for pattern in PATTERNS:
            match = pattern.search(line)
            if match:
                found.append(f"{name}:{number}: {match.group(0)!r} in {line.strip()[:120]}")
    return found


def test_no_file_speaks_of_its_making() -> None:
    offenders = [
        offence
        for name in _tracked()
        if not name.startswith(KNOWN_PENDING)
        for offence in _offences(name)
    ]
    assert not offenders, "\n".join(offenders)


def test_the_patterns_catch_what_they_are_for() -> None:
    caught = [
        "measured in sess" + "ion 12",
        "as in iss" + "ue 15",
        "iss" + "ues 8 and 16",
        "see (#" + "13)",
        "SP" + "EC section 7",
        "../sha" + "red/SP" + "EC.md",
    ]
    passed = ["a sync spec", "parse_sync_spec(spec)", "a database session", "an issue"]
    assert all(any(p.search(text) for p in PATTERNS) for text in caught)
    assert not any(p.search(text) for p in PATTERNS for text in passed)
