"""Two scales side by side: the findings and targets of a reproduction against another's
(`gaitlab report --reproduction OUT --against OTHER`), both judged by today's criteria."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gaitlab.app.reproduction.records import Verdict
from gaitlab.app.reproduction.results import RESULTS, load_results

__all__ = ["AGAINST", "against_lines", "load_against"]

AGAINST = "against"  # results.json: the other reproduction's folder, relative to this one's


def load_against(results: Mapping[str, Any], out: Path) -> dict[str, Any] | None:
    """The other reproduction's results, judged by today's criteria; None when these
    results name none. A named folder without results.json is an error that says so."""
    from gaitlab.app.reproduction import verdicts

    folder = results.get(AGAINST)
    if not folder:
        return None
    path = (Path(out) / folder / RESULTS).resolve()
    if not path.exists():
        raise FileNotFoundError(
            f"{path} does not exist: the reproduction these results are set against "
            f"({folder!r}, relative to {out}) has not run, or moved; give --against again"
        )
    other = load_results(path)
    verdicts.judge_results(other)
    return other


def _word(ok: bool | None) -> str:
    return {True: "confirmed", False: "not confirmed", None: "not judged"}[ok]


def _rows(verdicts: Sequence[Mapping[str, Any]]) -> dict[str, bool | None]:
    return {v.claim: v.ok for v in map(Verdict.from_dict, verdicts)}


def _scale_label(results: Mapping[str, Any]) -> str:
    return f"`{results['scale']['name']}`"


def against_lines(results: Mapping[str, Any], other: Mapping[str, Any] | None) -> list[str]:
    """The README's section: every finding and target judged at both scales (those this
    reproduction has run the parts of; the other's verdict where it judged it)."""
    if other is None:
        return []
    here, there = _scale_label(results), _scale_label(other)
    lines = [
        f"## Against scale {there}",
        "",
        f"The same findings and targets at scale {there} ([its results]"
        f"({results[AGAINST]}/README.md)) and here, both judged by today's criteria; only "
        "those judged here are listed. The evidence of each is in its README.",
        "",
        f"| finding or target | {there} | {here} |",
        "|---|---|---|",
    ]
    for kind in ("findings", "targets"):
        theirs = _rows(other.get(kind) or [])
        for claim, ok in _rows(results.get(kind) or []).items():
            if ok is None:
                continue
            lines.append(f"| {claim} | {_word(theirs.get(claim))} | {_word(ok)} |")
    lines.append("")
    return lines
