"""The deployment files as written: docker-compose.yml's promises, the Dockerfile's install
being the Makefile's, and the example .env covering what compose requires."""

from __future__ import annotations

import re
import shlex
import tomllib
from typing import Any

import pytest

from gaitlab.wiring.health import role_of

from .compose import (
    ROOT,
    ComposeError,
    container_ports,
    dockerfile_stages,
    environment,
    image_command,
    load_compose,
    raw_compose,
    required_variables,
    service_command,
)

VARIABLES = {"POSTGRES_PASSWORD": "pw", "GAITLAB_API_TOKEN": "token"}
GAITLAB_SERVICES = ("api", "scheduler", "worker")


@pytest.fixture(scope="module")
def services() -> dict[str, Any]:
    return dict(load_compose(VARIABLES)["services"])


def test_the_topology_has_its_services(services: dict[str, Any]) -> None:
    assert set(services) == {"redis", "postgres", "api", "scheduler", "worker", "rq-dashboard"}


def test_every_service_has_a_healthcheck_and_a_restart_policy(services: dict[str, Any]) -> None:
    for name, service in services.items():
        test = (service.get("healthcheck") or {}).get("test")
        assert test and test != ["NONE"] and not service["healthcheck"].get("disable"), name
        policy = service.get("restart") or (service.get("deploy") or {}).get("restart_policy")
        assert policy and policy != "no", name


def test_every_image_is_pinned_to_a_version(services: dict[str, Any]) -> None:
    for name, service in services.items():
        image = service["image"]
        if "@sha256:" in image:
            continue
        _, _, tag = image.rpartition(":")
        assert "/" not in tag and tag and tag != "latest", f"{name}: {image} has no version tag"
        assert re.search(r"\d", tag), f"{name}: {image}'s tag {tag!r} names no version"


def test_the_gaitlab_image_carries_the_project_version(services: dict[str, Any]) -> None:
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    for name in GAITLAB_SERVICES:
        assert services[name]["image"] == f"gaitlab:{version}", name
        assert services[name]["build"], name


def test_depends_on_waits_for_healthy_services(services: dict[str, Any]) -> None:
    seen = 0
    for name, service in services.items():
        depends = service.get("depends_on") or {}
        assert isinstance(depends, dict), f"{name}: the list form of depends_on waits for nothing"
        for other, condition in depends.items():
            assert other in services, (name, other)
            assert condition == {"condition": "service_healthy"}, (name, other, condition)
            seen += 1
    assert seen >= 5
    assert set(services["worker"]["depends_on"]) == {"redis"}


def test_the_worker_scales_and_sees_no_database(services: dict[str, Any]) -> None:
    worker = services["worker"]
    assert "container_name" not in worker and "ports" not in worker and "env_file" not in worker
    assert service_command(worker)[1:] == ["worker"]
    env = environment(worker)
    assert set(env) == {"REDIS_URL", "GAITLAB_QUEUE"}
    assert env["REDIS_URL"].startswith("redis://redis:")
    for key, value in env.items():
        assert not re.search(r"DATABASE|POSTGRES|PASSWORD", key, re.I), key
        assert not re.search(r"postgres|sqlite|pw", value, re.I), (key, value)


def test_the_api_is_published_and_the_rest_configured_by_environment(
    services: dict[str, Any],
) -> None:
    assert 8000 in container_ports(services["api"])
    command = service_command(services["api"])
    assert command[1] == "serve" and command[command.index("--port") + 1] == "8000"
    for name in ("api", "scheduler"):
        env = environment(services[name])
        assert env["DATABASE_URL"] == "postgresql://gaitlab:pw@postgres:5432/gaitlab", name
        assert env["REDIS_URL"] == "redis://redis:6379/0", name
    assert environment(services["api"])["GAITLAB_API_TOKEN"] == "token"
    for name, service in services.items():
        assert "env_file" not in service, name  # the secrets are named, service by service
        assert "volumes" not in service or name in ("redis", "postgres"), name


def test_the_secrets_come_from_the_env_file_and_the_example_names_them() -> None:
    assert required_variables() == {"POSTGRES_PASSWORD", "GAITLAB_API_TOKEN"}
    with pytest.raises(ComposeError, match="POSTGRES_PASSWORD"):
        load_compose({"GAITLAB_API_TOKEN": "token"})
    example = (ROOT / ".env.example").read_text()
    named = set(re.findall(r"^#?\s*([A-Z_]+)=", example, re.M))
    used = set(re.findall(r"\$\{([A-Z_]+)", (ROOT / "docker-compose.yml").read_text()))
    assert used <= named, f"not explained in .env.example: {sorted(used - named)}"


def test_redis_keeps_its_jobs_and_the_data_lives_in_named_volumes() -> None:
    data = raw_compose()
    redis, postgres = data["services"]["redis"], data["services"]["postgres"]
    command = " ".join(redis["command"])
    assert "--appendonly yes" in command and "--maxmemory-policy noeviction" in command
    volumes = set(data["volumes"])
    assert redis["volumes"][0].split(":")[0] in volumes
    assert postgres["volumes"][0] == "postgres-data:/var/lib/postgresql/data"
    assert "postgres-data" in volumes


# ---- the Dockerfile -------------------------------------------------------------------


def _pip_installs(lines: list[str]) -> list[list[str]]:
    """Each `pip install ...` as its arguments after `install`, minus output-only flags."""
    quiet = {"-q", "--quiet", "--no-cache-dir", "--progress-bar=off"}
    found = []
    for line in lines:
        for command in re.split(r"&&|;", line):
            words = shlex.split(command)
            for i, word in enumerate(words[:-1]):
                if word.endswith("pip") and words[i + 1] == "install":
                    found.append([w for w in words[i + 2 :] if w not in quiet])
                    break
    return found


def _makefile_lines() -> list[str]:
    return [line.strip() for line in (ROOT / "Makefile").read_text().splitlines()]


def _makefile_setup() -> list[str]:
    text = (ROOT / "Makefile").read_text()
    recipe = re.search(r"^\$\(VENV\)/\.installed:.*\n((?:\t.*\n)+)", text, re.M)
    assert recipe, "the Makefile's set-up recipe"
    return [line.strip() for line in recipe.group(1).splitlines()]


def _project(arguments: list[str]) -> tuple[list[str], str, set[str], bool]:
    """(options, project path, extras, editable) of a `pip install` of the project."""
    editable = "-e" in arguments or "--editable" in arguments
    rest = [a for a in arguments if a not in ("-e", "--editable")]
    target = rest[-1]
    match = re.fullmatch(r"(?P<path>[^\[]+)(?:\[(?P<extras>[^\]]*)\])?", target)
    assert match, target
    extras = {e.strip() for e in (match["extras"] or "").split(",") if e.strip()}
    return rest[:-1], match["path"], extras, editable


def test_the_image_installs_from_the_lock_file_with_the_makefiles_command() -> None:
    make = _pip_installs(_makefile_setup())
    build = dockerfile_stages()[0]
    docker = _pip_installs(build.all("RUN"))
    assert len(make) == len(docker) == 2, (make, docker)
    assert make[0] == docker[0] == ["--upgrade", "pip"]
    make_options, make_path, make_extras, _ = _project(make[1])
    docker_options, docker_path, docker_extras, editable = _project(docker[1])
    assert make_options == docker_options == ["-c", "constraints.txt"]
    assert make_path == docker_path == "."
    assert docker_extras <= make_extras and not editable
    copied = " ".join(build.all("COPY"))
    assert "constraints.txt" in copied and "pyproject.toml" in copied
    assert "constraints.txt" in (ROOT / "README.md").read_text()


def test_the_dashboards_library_is_installed_as_make_setup_installs_it() -> None:
    make = [line for line in _makefile_lines() if line.lstrip("@").startswith("if command -v npm")]
    assert make, "the Makefile's npm step"
    npm_make = re.search(r"npm ci[^;]*", make[0])
    npm = next(s for s in dockerfile_stages() if s.name == "npm")
    assert npm_make and npm.all("RUN") == [npm_make.group(0).strip()]
    assert "package-lock.json" in (npm.last("COPY") or "")


def test_the_image_is_slim_pinned_unprivileged_and_imports_pybullet() -> None:
    stages = dockerfile_stages()
    pythons = [stage for stage in stages if stage.image.startswith("python:")]
    assert [stage.name for stage in pythons] == ["build", None]
    for stage in pythons:
        assert re.fullmatch(r"python:3\.11\.\d+-slim-\w+", stage.image), stage.image
    for stage in stages:
        assert re.fullmatch(r"[\w./-]+:\d+(\.\d+)+[\w.-]*", stage.image), stage.image
    final = stages[-1]
    user = final.last("USER")
    assert user and user not in ("root", "0")
    assert any("import pybullet" in run for run in final.all("RUN"))
    health = final.last("HEALTHCHECK")
    assert health and "CMD" in health
    assert image_command()[0] == "gaitlab"


def test_the_images_own_healthcheck_finds_the_role_from_the_command() -> None:
    image = ["/opt/venv/bin/python", "/opt/venv/bin/gaitlab"]
    assert role_of([["/sbin/docker-init", "--"], [*image, *image_command()[1:]]]) == ("api", 8000)
    assert role_of([[*image, "scheduler", "--backend", "rq"]]) == ("scheduler", None)
    assert role_of([[*image, "health"], [*image, "worker"]]) == ("worker", None)
    assert role_of([[*image, "health"]]) is None


def test_the_build_context_holds_what_the_dockerfile_copies_and_no_secrets() -> None:
    rules = [
        line.strip()
        for line in (ROOT / ".dockerignore").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    assert rules[0] == "*"  # an allowlist: whatever is not named stays out
    allowed = {rule[1:].rstrip("/") for rule in rules if rule.startswith("!")}
    for stage in dockerfile_stages():
        for copy in stage.all("COPY"):
            words = [w for w in copy.split() if not w.startswith("--")]
            if copy.startswith("--from="):
                continue
            for source in words[:-1]:
                assert source in allowed, f"COPY {source} is not in the build context"
    assert not allowed & {".env", ".venv", "var", "tests", "node_modules", ".git"}
