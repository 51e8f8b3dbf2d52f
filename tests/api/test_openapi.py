"""The OpenAPI document against the app itself: schemathesis fuzzes every operation.

No response may be a 5xx, none may break its documented schema, status code or content
type, and invalid input must be refused. Fast: each operation's strategy in process on
SQLite and PostgreSQL. Slow: `schemathesis run` with every check and every phase
(examples, coverage, fuzzing, stateful) against a real `gaitlab serve` on each database,
with a seeded finished run for the champion's routes (tests/api/schemathesis.toml).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import positive_data_acceptance

from api.app import create_app
from api.settings import ApiSettings
from db.engine import make_engine, make_sessionmaker
from tests.api.conftest import TOKEN
from tests.api.schemathesis_hooks import SEEDED, fresh_key, seeded_runs
from tests.api.seed import Seeder
from tests.scheduler.fleet import GAITLAB, ROOT, env_for, free_port, healthy, process, wait_for

CONFIG = Path(__file__).resolve().parent / "schemathesis.toml"


@pytest.fixture
def api_schema(backend_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Any:
    engine = make_engine(backend_url)
    states = Seeder(make_sessionmaker(engine)).every_state()
    engine.dispose()
    monkeypatch.setenv(SEEDED, ",".join(str(i) for i in states.values()))
    app = create_app(
        ApiSettings(
            DATABASE_URL=backend_url,
            GAITLAB_HOME=str(tmp_path / "home"),
            REDIS_URL=None,
            GAITLAB_API_TOKEN=TOKEN,
            GAITLAB_CORS_ORIGINS=None,
        )
    )
    # /evaluate with a valid random body runs a real episode (as long as
    # api.overrides.EVALUATE_CAPS allows): it is covered by test_evaluate.py, not fuzzed here.
    return schemathesis.openapi.from_asgi("/openapi.json", app).exclude(path="/evaluate")


def _check(operation: Any) -> Any:
    """The hypothesis test of one operation: every case called and validated."""
    # Cross-field rules of a submission (an override must name a field, a config's init
    # depths in order) are not expressible in JSON Schema: schema-valid bodies of
    # POST /runs may be refused (see schemathesis.toml).
    excluded = [positive_data_acceptance] if operation.label == "POST /runs" else []

    @given(case=operation.as_strategy())
    @settings(
        max_examples=12,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    def check(case: Any) -> None:
        fresh_key(case)
        case.call_and_validate(
            headers={"Authorization": f"Bearer {TOKEN}"}, excluded_checks=excluded
        )

    return check


def test_the_api_keeps_its_openapi_contract(api_schema: Any) -> None:
    # schemathesis' pytest plugin (from_fixture) does not run under pytest 9, so each
    # operation's strategy is driven by hypothesis here, one operation after another.
    failures: list[str] = []
    operations = [result.ok() for result in api_schema.get_all_operations()]
    assert len(operations) >= 15
    for operation in operations:
        try:
            _check(operation)()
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


@pytest.mark.slow  # a real server per database, every phase of schemathesis
def test_schemathesis_run_with_every_check_and_phase(
    backend_url: str, tmp_path: Path, gaitlab_env: dict[str, str]
) -> None:
    engine = make_engine(backend_url)
    states = Seeder(make_sessionmaker(engine)).every_state()
    engine.dispose()
    seeded = states["finished"]
    config = tmp_path / "schemathesis.toml"
    config.write_text(
        CONFIG.read_text()
        + f"""
[[operations]]
include-tag = "champions"
# A finished run with a champion (seeded), so its routes are tested past their 404.
parameters = {{ run_id = {seeded} }}
"""
    )
    env = env_for(gaitlab_env, DATABASE_URL=backend_url, GAITLAB_API_TOKEN=TOKEN)
    port = free_port()
    api = f"http://127.0.0.1:{port}"
    serve = [GAITLAB, "serve", "--port", str(port), "--log-level", "warning"]
    with process(serve, env, tmp_path / "serve.log") as server:
        wait_for(lambda: healthy(api) or server.poll() is not None, 60, "the API to start")
        assert server.poll() is None, (tmp_path / "serve.log").read_text()
        run = subprocess.run(
            [
                str(ROOT / ".venv" / "bin" / "schemathesis"),
                "--config-file",
                str(config),
                "--no-color",
                "run",
                f"{api}/openapi.json",
                # /evaluate runs real episodes of up to 60 s: test_evaluate.py covers it.
                "--exclude-path",
                "/evaluate",
                "--max-examples",
                "40",
                "--seed",
                "20261216",
            ],
            env={
                **os.environ,
                "GAITLAB_TEST_API_TOKEN": TOKEN,
                SEEDED: ",".join(str(i) for i in states.values()),
                "SCHEMATHESIS_HOOKS": "tests.api.schemathesis_hooks",
                "PYTHONPATH": str(ROOT),
            },
            cwd=tmp_path,
            capture_output=True,
            text=True,
            check=False,
            timeout=540,
        )
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]
    assert "failures" not in run.stdout.splitlines()[-1], run.stdout[-3000:]


def test_a_reads_valid_run_id_draws_the_seeded_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    from hypothesis import find

    monkeypatch.setenv(SEEDED, "3,4")
    drawn = seeded_runs({"run_id": 999}, "GET")
    for run_id in (3, 4, 999):
        assert find(drawn, lambda p, r=run_id: p["run_id"] == r) == {"run_id": run_id}
    for parameters, method in (({"run_id": 999}, "POST"), ({"run_id": 0}, "GET")):
        assert find(seeded_runs(parameters, method), lambda p: True) == parameters
