"""The experiment config, its overrides and the presets."""

from __future__ import annotations

import pytest

from core.config import (
    ConfigError,
    ExperimentConfig,
    OverrideError,
    apply_overrides,
    parse_override,
)
from core.presets import PRESETS, build_preset, preset_config


def test_parse_override_reads_json_values_and_keeps_strings() -> None:
    assert parse_override("programs.population=80") == ("programs.population", 80)
    assert parse_override("sync.enabled=false") == ("sync.enabled", False)
    assert parse_override("name=crab 7") == ("name", "crab 7")
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_override("programs.population")


def test_shorthand_paths_reach_the_evolution_section() -> None:
    config = apply_overrides({}, {"programs.population": 80, "generations": 3})
    assert config.evolution.programs.population == 80
    assert config.evolution.generations == 3


def test_nested_overrides_equal_dotted_ones() -> None:
    nested = apply_overrides({}, {"evolution": {"sync": {"population": 12}}})
    dotted = apply_overrides({}, {"evolution.sync.population": 12})
    assert nested == dotted


def test_unknown_field_names_the_section_and_the_known_fields() -> None:
    with pytest.raises(ConfigError, match="evolution.programs has no field 'populaton'"):
        apply_overrides({}, {"programs.populaton": 80})


def test_bounds_are_enforced_with_the_field_named() -> None:
    with pytest.raises(OverrideError) as error:
        apply_overrides({}, {"programs.population": 0})
    (problem,) = error.value.problems
    assert problem.override == "programs.population"
    assert problem.message.startswith("evolution.programs.population: ")
    assert problem.kind == "greater_than_equal"


def test_every_refused_override_is_filed_under_its_own_key() -> None:
    with pytest.raises(OverrideError) as error:
        apply_overrides(
            {},
            {"sim.duration": "abc", "task.posture_wieght": 0, "programs.population": -1},
        )
    by_key = {p.override: p.message for p in error.value.problems}
    assert set(by_key) == {"sim.duration", "task.posture_wieght", "programs.population"}
    assert "has no field 'posture_wieght'" in by_key["task.posture_wieght"]
    assert by_key["sim.duration"].startswith("sim.duration: ")
    assert by_key["programs.population"].startswith("evolution.programs.population: ")


def test_cross_field_checks() -> None:
    with pytest.raises(ConfigError, match="init_max_depth <= max_depth"):
        apply_overrides({}, {"programs.max_depth": 3})
    with pytest.raises(ConfigError, match="posture_low must not exceed posture_high"):
        apply_overrides({}, {"task.posture_low": 1.5, "task.posture_high": 1.0})
    with pytest.raises(ConfigError, match="active_legs must be distinct leg indices"):
        apply_overrides({}, {"task.active_legs": [0, 4]})


def test_every_preset_builds_and_round_trips_through_json() -> None:
    assert {"demo", "one-leg", "two-legs", "crab-walk", "lizard-walk", "sync"} <= set(PRESETS)
    for name in PRESETS:
        config = build_preset(name)
        assert ExperimentConfig.model_validate(config.model_dump(mode="json")) == config
        assert config.name == name


def test_presets_follow_the_thesis_table() -> None:
    assert build_preset("crab-walk").evolution.programs.population == 500
    assert build_preset("crab-walk").evolution.generations == 200
    assert build_preset("one-leg").evolution.sync.enabled is False
    assert build_preset("one-leg").evolution.programs.population == 160
    assert build_preset("lizard-walk").robot.kind == "lizard"
    assert build_preset("crab-walk").task.kind == "walk"
    assert build_preset("two-legs").task.kind == "touch"


def test_overrides_apply_on_top_of_a_preset() -> None:
    config = build_preset("crab-walk", {"programs.population": 80, "seed": 3})
    assert config.evolution.programs.population == 80
    assert config.seed == 3
    assert preset_config("crab-walk")["evolution"]["programs"]["population"] == 500


def test_unknown_preset_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="known presets: one-leg"):
        build_preset("crab-run")


def test_run_fields_are_what_a_run_row_stores() -> None:
    config = build_preset("demo", {"seed": 9, "name": "mine"})
    fields = config.run_fields("demo")
    assert fields["name"] == "mine" and fields["preset"] == "demo"
    assert "seed" not in fields and fields["config"]["seed"] == 9  # one place: the config
    assert fields["generations_total"] == config.evolution.generations
    assert ExperimentConfig.model_validate(fields["config"]) == config
