"""The experiment presets of thesis 7.1, each a named config that accepts overrides."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from core.config import ConfigError, ExperimentConfig, apply_overrides, flatten_overrides

__all__ = ["PRESETS", "Preset", "build_preset", "preset_config"]


@dataclass(frozen=True)
class Preset:
    """A thesis experiment: which task, which robot, and the settings that differ."""

    name: str
    summary: str
    task_name: str
    robot: str
    settings: Mapping[str, Any] = field(default_factory=dict)


# Paper scale (thesis 7: 500 x 40 for 200 generations; 160 for 140 in the first two).
PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            "one-leg",
            "One leg tip reaches a point near the body; EA-s disabled (thesis 7.1.1).",
            "one-leg",
            "crab",
            {"programs.population": 160, "generations": 140, "sync.enabled": False},
        ),
        Preset(
            "two-legs",
            "Two adjacent leg tips touch above the body (thesis 7.1.2).",
            "two-legs",
            "crab",
            {"programs.population": 160, "generations": 140, "sync.population": 40},
        ),
        Preset(
            "crab-walk",
            "The crab walks sideways to a point beyond the left wall (thesis 7.1.3.1).",
            "crab-walk",
            "crab",
            {"programs.population": 500, "generations": 200, "sync.population": 40},
        ),
        Preset(
            "lizard-walk",
            "The lizard walks forward to a point in front (thesis 7.1.3.2).",
            "lizard-walk",
            "lizard",
            {"programs.population": 500, "generations": 200, "sync.population": 40},
        ),
        Preset(
            "sync",
            "EA-f fixed to one program, EA-s alone evolves the leg synchronisation "
            "(thesis 7.1.4). Set evolution.fixed_program to a champion's LISP; "
            "sync.model=generational for the comparison.",
            "crab-walk",
            "crab",
            {
                "programs.population": 1,
                "generations": 60,
                "sync.population": 40,
                "sync.start_generation": 0,
                "sync.breed_every": 1,
                "coevolution.relink_every": 1,
            },
        ),
        Preset(
            "demo",
            "crab-walk shrunk to finish in minutes on a laptop.",
            "crab-walk",
            "crab",
            {
                "programs.population": 24,
                "generations": 8,
                "sync.population": 8,
                "sync.start_generation": 2,
                "sync.breed_every": 2,
                "sync.offspring": 4,
                "sync.random_partners": 1,
                "coevolution.relink_every": 4,
                "coevolution.relink_candidates": 2,
            },
        ),
    )
}


def _known() -> str:
    return ", ".join(PRESETS)


def _base(name: str) -> tuple[Preset, dict[str, Any]]:
    from sim.tasks import task_by_name

    try:
        preset = PRESETS[name]
    except KeyError:
        raise ConfigError(f"unknown preset {name!r}; known presets: {_known()}") from None
    base = ExperimentConfig(
        name=name, task_name=preset.task_name, task=task_by_name(preset.task_name)
    )
    data = base.model_dump(mode="json")
    data["robot"]["kind"] = preset.robot
    return preset, data


def preset_config(name: str) -> dict[str, Any]:
    """The preset as a plain config dict (before user overrides)."""
    return build_preset(name).model_dump(mode="json")


def build_preset(name: str, overrides: Mapping[str, Any] | None = None) -> ExperimentConfig:
    """The preset's config with the user's overrides applied after its own, validated once."""
    preset, data = _base(name)
    settings = {path: value for path, value in flatten_overrides(preset.settings).items()}
    for path, value in flatten_overrides(overrides or {}).items():
        settings.pop(path, None)  # re-inserted last: the user's value is applied after
        settings[path] = value
    return apply_overrides(data, settings)
