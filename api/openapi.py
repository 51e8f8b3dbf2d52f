"""The OpenAPI document as generated clients need it: readable ids, problem+json errors.

FastAPI's document is taken as it is and adjusted in three ways, each one a thing that
broke a generated client or a validator:
- operation ids are the route functions' names (`create_run`, not `create_run_runs_post`);
- error responses are declared as `application/problem+json` (what they are sent as);
- a union of a type and a string constant (`int | Literal["all"]`, pydantic's
  `anyOf[integer, {const: "all"}]`) becomes `oneOf[integer, {type: string, enum: [all]}]`:
  openapi-python-client reads the const branch of such an anyOf first and refuses `2`.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi.routing import APIRoute

from api.problems import PROBLEM_JSON

__all__ = ["openapi_document", "operation_id"]


def operation_id(route: APIRoute) -> str:
    """The route function's name: `create_run`, `list_runs`, `get_champion_video`, ..."""
    return route.name


_PROBLEMS = frozenset(
    f"#/components/schemas/{name}"
    for name in ("Problem", "ValidationProblem", "ConflictProblem", "RenderFailedProblem")
)


def _problem_content(document: dict[str, Any]) -> None:
    for operations in document.get("paths", {}).values():
        for operation in operations.values():
            for response in operation.get("responses", {}).values():
                content = response.get("content", {})
                schema = content.get("application/json", {}).get("schema", {})
                if schema.get("$ref") in _PROBLEMS:
                    content[PROBLEM_JSON] = content.pop("application/json")


def _constant(schema: Any) -> bool:
    return isinstance(schema, dict) and "const" in schema and isinstance(schema["const"], str)


def _disjoint_unions(node: Any) -> None:
    if isinstance(node, dict):
        members = node.get("anyOf")
        if isinstance(members, list) and any(_constant(m) for m in members):
            kinds = [m.get("type") for m in members if isinstance(m, dict)]
            if None not in kinds and len(set(kinds)) == len(kinds):  # no value fits two
                node["oneOf"] = [
                    {
                        **{k: v for k, v in m.items() if k != "const"},
                        "type": "string",
                        "enum": [m["const"]],
                    }
                    if _constant(m)
                    else m
                    for m in members
                ]
                del node["anyOf"]
        for value in node.values():
            _disjoint_unions(value)
    elif isinstance(node, list):
        for value in node:
            _disjoint_unions(value)


def openapi_document(app: FastAPI) -> dict[str, Any]:
    """The app's OpenAPI document, built once and kept (FastAPI's own caching)."""
    if app.openapi_schema is None:
        document = get_openapi(
            title=app.title,
            version=app.version,
            openapi_version=app.openapi_version,
            summary=app.summary,
            description=app.description,
            routes=app.routes,
            tags=app.openapi_tags,
            servers=app.servers,
        )
        _problem_content(document)
        _disjoint_unions(document.get("components", {}))
        app.openapi_schema = document
    return app.openapi_schema
