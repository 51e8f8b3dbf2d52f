"""The bounds of what a request overrides (POST /evaluate's episode, POST /runs's seed) are
the config's, but where api.overrides.EVALUATE_CAPS holds them tighter (a synchronous
episode); every bounded field of those models is accounted for."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel, ValidationError

from api.overrides import EVALUATE_CAPS, SIM_OVERRIDES, SimOverrides
from api.schemas import RunFromConfig, RunFromPreset
from api.schemas_pairs import EvaluateRequest
from core.config import ExperimentConfig
from evolution.config import GaitConfig
from sim.config import SimConfig

# (override model, field) -> (config model, field) it takes its bounds from.
SOURCES: dict[tuple[type[BaseModel], str], tuple[type[BaseModel], str]] = {
    **{(SimOverrides, name): (SimConfig, name) for name in SIM_OVERRIDES},
    (EvaluateRequest, "period"): (GaitConfig, "period"),
    (RunFromPreset, "seed"): (ExperimentConfig, "seed"),
    (RunFromConfig, "seed"): (ExperimentConfig, "seed"),
}
BOUNDS = ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum")
_KEY = {Gt: "exclusiveMinimum", Ge: "minimum", Lt: "exclusiveMaximum", Le: "maximum"}


def _value(cap: Any) -> float:
    (field,) = dataclasses.fields(cap)
    return float(getattr(cap, field.name))


def _bounds(model: type[BaseModel], field: str) -> dict[str, float]:
    schema = model.model_json_schema()["properties"][field]
    branches = [s for s in schema.get("anyOf", [schema]) if s.get("type") != "null"]
    return {k: v for s in branches for k, v in s.items() if k in BOUNDS}


def _with_caps(bounds: dict[str, float], caps: Any) -> dict[str, float]:
    out = dict(bounds)
    for cap in caps:
        key = _KEY[type(cap)]
        for side in (("minimum", "exclusiveMinimum"), ("maximum", "exclusiveMaximum")):
            if key in side:
                for k in side:
                    out.pop(k, None)
        out[key] = _value(cap)
    return out


def test_every_bounded_field_of_the_override_models_has_a_source() -> None:
    for model in (SimOverrides, EvaluateRequest, RunFromPreset, RunFromConfig):
        for field in model.model_fields:
            if _bounds(model, field):
                assert (model, field) in SOURCES, (model.__name__, field)


@pytest.mark.parametrize(
    ("model", "field"), list(SOURCES), ids=[f"{m.__name__}.{f}" for m, f in SOURCES]
)
def test_each_override_is_bounded_as_its_config_field(model: type[BaseModel], field: str) -> None:
    config, name = SOURCES[(model, field)]
    caps = EVALUATE_CAPS.get(field, ()) if model is SimOverrides else ()
    assert _bounds(config, name)
    assert _bounds(model, field) == _with_caps(_bounds(config, name), caps)


@pytest.mark.parametrize("field", list(EVALUATE_CAPS))
def test_each_cap_is_tighter_than_the_run_allows_and_enforced(field: str) -> None:
    config = _bounds(SimConfig, field)
    for cap in EVALUATE_CAPS[field]:
        value = _value(cap)
        if isinstance(cap, Le | Lt):
            limit = config.get("maximum", config.get("exclusiveMaximum"))
            assert limit is not None and value < limit
        else:
            limit = config.get("minimum", config.get("exclusiveMinimum"))
            assert limit is not None and value > limit
        beyond = (value + limit) / 2
        beyond = type(SimConfig.model_fields[field].default)(beyond)
        SimConfig(**{field: beyond})  # a run may
        with pytest.raises(ValidationError):
            SimOverrides(**{field: beyond})  # /evaluate may not
