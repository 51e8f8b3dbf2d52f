"""Every status a response carries is its enum's (db.models), not a copy of its values.

Each member of RunStatus, EvaluationStatus and ArtifactStatus goes through every response
model field that carries it and back out as its string; the OpenAPI document shows each
such field as an enum of exactly those strings. A member added to an enum and missed by a
model fails here.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from enum import StrEnum
from typing import Any

import pytest
from pydantic import BaseModel, ValidationError

import api
from api.app import create_app
from api.problems import ConflictProblem
from api.schemas import RunDetail, RunSummary
from api.schemas_fleet import WaitingRunOut
from api.schemas_pairs import RENDER_PROBLEM, CompareRun, EvaluationOut, RenderPending
from api.settings import ApiSettings
from db.models import ArtifactStatus, EvaluationStatus, RunStatus

# (model, field) -> the enum it carries, and the members it deliberately refuses.
CARRIERS: dict[tuple[type[BaseModel], str], tuple[type[StrEnum], frozenset[StrEnum]]] = {
    (RunSummary, "status"): (RunStatus, frozenset()),
    (RunDetail, "status"): (RunStatus, frozenset()),
    (CompareRun, "status"): (RunStatus, frozenset()),
    (WaitingRunOut, "status"): (RunStatus, frozenset()),
    (ConflictProblem, "run_status"): (RunStatus, frozenset()),
    (EvaluationOut, "status"): (EvaluationStatus, frozenset()),
    (RenderPending, "status"): (ArtifactStatus, frozenset({RENDER_PROBLEM})),
}
# Fields named for a status that no enum of the store holds: the HTTP status code of a
# problem, the health check's verdict, an episode's outcome ("ok" or "unstable", sim's).
NOT_STORED = {
    ("Problem", "status"),
    ("ValidationProblem", "status"),
    ("ConflictProblem", "status"),
    ("RenderFailedProblem", "status"),
    ("HealthOut", "status"),
    ("ChampionOut", "status"),
    ("EvaluateResult", "status"),
}


def _api_models() -> list[type[BaseModel]]:
    found = []
    for info in pkgutil.iter_modules(api.__path__):
        module = importlib.import_module(f"api.{info.name}")
        for value in vars(module).values():
            if (
                inspect.isclass(value)
                and issubclass(value, BaseModel)
                and value.__module__ == module.__name__
            ):
                found.append(value)
    return found


def _cases() -> list[Any]:
    cases = []
    for (model, field), (enum, refused) in CARRIERS.items():
        for member in enum:
            cases.append(
                pytest.param(
                    model,
                    field,
                    member,
                    member not in refused,
                    id=f"{model.__name__}.{field}={member}",
                )
            )
    return cases


def test_every_status_field_of_the_api_is_accounted_for() -> None:
    carried = {(model.__name__, field) for model, field in CARRIERS}
    seen = {
        (model.__name__, field)
        for model in _api_models()
        for field in model.model_fields
        if "status" in field
    }
    assert seen - NOT_STORED == carried


@pytest.mark.parametrize(("model", "field", "member", "accepted"), _cases())
def test_each_member_round_trips_through_each_model_that_carries_it(
    model: type[BaseModel], field: str, member: StrEnum, accepted: bool
) -> None:
    instance = model.model_construct()
    if not accepted:
        with pytest.raises(ValidationError):
            model.__pydantic_validator__.validate_assignment(instance, field, member.value)
        return
    model.__pydantic_validator__.validate_assignment(instance, field, member.value)
    assert getattr(instance, field) == member
    assert instance.model_dump(mode="json", include={field}) == {field: member.value}


def _resolve(document: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    while "$ref" in schema:
        schema = document["components"]["schemas"][schema["$ref"].rsplit("/", 1)[-1]]
    return schema


def test_the_openapi_document_shows_each_status_as_its_enum_of_strings(tmp_path: Any) -> None:
    app = create_app(
        ApiSettings(
            DATABASE_URL=f"sqlite:///{tmp_path / 'openapi.db'}",
            GAITLAB_HOME=str(tmp_path / "home"),
            REDIS_URL=None,
            GAITLAB_API_TOKEN=None,
            GAITLAB_CORS_ORIGINS=None,
        )
    )
    document = app.openapi()
    components = document["components"]["schemas"]
    for (model, field), (enum, refused) in CARRIERS.items():
        prop = _resolve(document, components[model.__name__]["properties"][field])
        options = [_resolve(document, s) for s in prop.get("anyOf", [prop])]
        (values,) = [s for s in options if s.get("type") != "null"]
        assert values["type"] == "string", (model, field)
        assert values["enum"] == [m.value for m in enum if m not in refused], (model, field)
