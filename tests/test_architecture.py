"""The house's dependency directions (pyproject's import-linter contracts), kept as tests."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
import tomllib
from pathlib import Path

import grimp

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PACKAGES = tuple(PYPROJECT["tool"]["importlinter"]["root_packages"])


def test_the_import_contracts_hold() -> None:
    lint = Path(sys.executable).with_name("lint-imports")
    result = subprocess.run(
        [str(lint), "--no-cache", "--no-logo"], cwd=ROOT, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def _cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for other in sorted(graph.find_modules_directly_imported_by(module)):
            if other not in graph.modules or other.split(".")[0] not in PACKAGES:
                continue
            if other not in index:
                visit(other)
                low[module] = min(low[module], low[other])
            elif other in on_stack:
                low[module] = min(low[module], index[other])
        if low[module] == index[module]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == module:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for module in sorted(graph.modules):
        if module.split(".")[0] in PACKAGES and module not in index:
            visit(module)
    return found


def test_no_modules_import_each_other() -> None:
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    graph = grimp.build_graph(*PACKAGES)
    assert _cycles(graph) == []


def test_the_api_and_the_coordinator_do_not_load_pybullet() -> None:
    code = (
        "import sys, api.app, scheduler.coordinator, gaitlab.wiring.driving\n"
        "loaded = sorted(m for m in sys.modules if m.split('.')[0] in ('pybullet', 'worker'))\n"
        "print(loaded)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "[]"


def test_every_job_function_name_resolves_to_a_worker_callable() -> None:
    from dispatch.functions import JOB_FUNCTIONS

    for name in JOB_FUNCTIONS:
        module, _, function = name.rpartition(".")
        assert module.split(".")[0] == "worker", name
        assert callable(getattr(importlib.import_module(module), function)), name


def test_every_package_is_installed_and_shipped_in_the_image() -> None:
    included = set(PYPROJECT["tool"]["setuptools"]["packages"]["find"]["include"])
    dockerfile = (ROOT / "Dockerfile").read_text()
    ignore = (ROOT / ".dockerignore").read_text().splitlines()
    for package in PACKAGES:
        assert f"{package}*" in included, package
        assert f"COPY {package} {package}" in dockerfile, package
        assert f"!{package}/" in ignore, package


# Private control flow that never leaves its module, so no `except GaitlabError` may see it.
NOT_PRODUCT_ERRORS = {"dispatch.worker._Undelivered"}


def _product_modules() -> list[str]:
    names = []
    for package in PACKAGES:
        root = importlib.import_module(package)
        names.append(package)
        for info in pkgutil.walk_packages(root.__path__, f"{package}."):
            # __main__ runs the CLI; alembic's revisions import only under its context.
            if not info.name.endswith("__main__") and ".migrations" not in info.name:
                names.append(info.name)
    return names


def test_every_exception_of_the_product_descends_from_its_one_root() -> None:
    from body.exceptions import GaitlabError

    found = {}
    for name in _product_modules():
        for value in vars(importlib.import_module(name)).values():
            if (
                isinstance(value, type)
                and issubclass(value, BaseException)
                and value.__module__ == name
            ):
                found[f"{name}.{value.__qualname__}"] = value
    assert "dispatch.exceptions.JobFailed" in found and "api.exceptions.ApiError" in found
    strays = sorted(n for n, kind in found.items() if not issubclass(kind, GaitlabError))
    assert strays == sorted(NOT_PRODUCT_ERRORS)
    by_name: dict[str, list[str]] = {}
    for qualified in found:
        by_name.setdefault(qualified.rsplit(".", 1)[-1], []).append(qualified)
    assert {k: v for k, v in by_name.items() if len(v) > 1} == {}  # each error defined once


def test_the_benches_import_nothing_from_the_tests() -> None:
    # The tests may use bench/'s helpers (bench.processes, bench.runs), never the reverse:
    # a bench measures the product, and what it runs is its own to read.
    found = []
    for path in sorted((ROOT / "bench").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            found += [f"{path.name}: {n}" for n in names if n.split(".")[0] == "tests"]
    assert found == []


def test_a_route_handler_is_called_by_the_web_framework_alone() -> None:
    # Reads shared with the CLI and the reproduction are api.reads'; a handler imported
    # or called elsewhere would tie them to HTTP (its 404s, its dependencies).
    from fastapi.routing import APIRoute

    from api.app import create_app
    from api.settings import ApiSettings

    app = create_app(
        ApiSettings(
            DATABASE_URL="sqlite://",
            GAITLAB_HOME=str(ROOT / ".no-home"),
            REDIS_URL=None,
            GAITLAB_API_TOKEN=None,
            GAITLAB_CORS_ORIGINS=None,
        )
    )
    handlers = {
        (r.endpoint.__module__, r.endpoint.__name__) for r in app.routes if isinstance(r, APIRoute)
    }
    names = {name for _, name in handlers}
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.ImportFrom) and node.module:
                    found += [
                        f"{module} imports {node.module}.{a.name}"
                        for a in node.names
                        if (node.module, a.name) in handlers
                    ]
                elif (
                    isinstance(node, ast.Call)
                    and isinstance(node.func, ast.Name)
                    and node.func.id in names
                    and (module, node.func.id) in handlers
                ):
                    found.append(f"{module} calls {node.func.id}")
    assert found == []
