"""The OpenAPI document against the app itself: schemathesis fuzzes every operation.

No response may be a 5xx, none may break its documented schema, status code or content
type, and invalid input must be refused. Example counts are bounded so the whole run
stays well under a minute.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import positive_data_acceptance

from api.app import create_app
from api.settings import ApiSettings
from tests.api.conftest import TOKEN


@pytest.fixture
def api_schema(database_url: str, tmp_path: Path) -> Any:
    app = create_app(
        ApiSettings(
            DATABASE_URL=database_url,
            GAITLAB_HOME=str(tmp_path / "home"),
            REDIS_URL=None,
            GAITLAB_API_TOKEN=TOKEN,
            GAITLAB_CORS_ORIGINS=None,
        )
    )
    # /evaluate with a valid random body runs a real episode of up to 60 s: it is covered
    # by test_evaluate.py instead of being fuzzed here.
    return schemathesis.openapi.from_asgi("/openapi.json", app).exclude(path="/evaluate")


def test_the_api_keeps_its_openapi_contract(api_schema: Any) -> None:
    # schemathesis' pytest plugin (from_fixture) does not run under pytest 9, so each
    # operation's strategy is driven by hypothesis here, one operation after another.
    failures: list[str] = []
    operations = [result.ok() for result in api_schema.get_all_operations()]
    assert len(operations) >= 15
    for operation in operations:

        @given(case=operation.as_strategy())
        @settings(
            max_examples=12,
            deadline=None,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        def check(case: Any) -> None:
            case.call_and_validate(
                headers={"Authorization": f"Bearer {TOKEN}"},
                # Cross-field rules (an override must name a field, init depths in order)
                # are not expressible in JSON Schema: schema-valid bodies may be refused.
                excluded_checks=[positive_data_acceptance],
            )

        try:
            check()
        except Exception as error:  # noqa: BLE001 - collect every operation's failure
            failures.append(f"{operation.label}: {error}")
    assert not failures, "\n\n".join(failures)


def test_every_operation_documents_responses_and_has_examples(client: object) -> None:
    document = client.get("/openapi.json").json()  # type: ignore[attr-defined]
    for path, operations in document["paths"].items():
        for method, operation in operations.items():
            codes = set(operation["responses"])
            assert any(c.startswith("2") for c in codes), (method, path)
            if method in ("post", "delete"):
                assert "401" in codes and operation.get("security"), (method, path)
            if "{run_id}" in path:
                assert "404" in codes, (method, path)
            assert operation.get("summary") and operation.get("description"), (method, path)
    schemas = document["components"]["schemas"]
    for name in ("RunFromPreset", "RunSummary", "ChampionOut", "EvaluateRequest", "FleetOut"):
        assert schemas[name].get("examples"), name
