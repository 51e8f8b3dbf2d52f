"""The deployment files as written: docker-compose.yml's promises, docker-compose.host.yml
changing only the networking, both readable by Compose 1.29 and v2, the Dockerfile's install
being the Makefile's, its base images variables with today's defaults, and the example .env
covering what compose reads."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from typing import Any

import pytest

from gaitlab.wiring.health import role_of

from .compose import (
    COMPOSE_FILE,
    HOST_FILE,
    ROOT,
    ComposeError,
    container_ports,
    dockerfile_args,
    dockerfile_stages,
    environment,
    healthcheck_command,
    image_command,
    load_compose,
    load_host_compose,
    raw_compose,
    required_variables,
    service_command,
    used_variables,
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
    assert set(env) == {"REDIS_URL", "GAITLAB_QUEUE", "GAITLAB_WORKER_KIND"}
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
    assert required_variables(HOST_FILE) <= required_variables()
    with pytest.raises(ComposeError, match="POSTGRES_PASSWORD"):
        load_compose({"GAITLAB_API_TOKEN": "token"})
    example = (ROOT / ".env.example").read_text()
    named = set(re.findall(r"^#?\s*([A-Z_]+)=", example, re.M))
    used = used_variables(COMPOSE_FILE) | used_variables(HOST_FILE)
    assert used <= named, f"not explained in .env.example: {sorted(used - named)}"
    # Compose names the project from COMPOSE_PROJECT_NAME (the file has no `name:`).
    assert re.search(r"^COMPOSE_PROJECT_NAME=gaitlab$", example, re.M)


def test_redis_keeps_its_jobs_and_the_data_lives_in_named_volumes() -> None:
    data = raw_compose()
    redis, postgres = data["services"]["redis"], data["services"]["postgres"]
    command = " ".join(redis["command"])
    assert "--appendonly yes" in command and "--maxmemory-policy noeviction" in command
    volumes = set(data["volumes"])
    assert redis["volumes"][0].split(":")[0] in volumes
    assert postgres["volumes"][0] == "postgres-data:/var/lib/postgresql/data"
    assert "postgres-data" in volumes


def test_every_image_is_a_variable_with_todays_default() -> None:
    images = {
        name: service["image"]
        for name, service in raw_compose()["services"].items()
        if "image" in service
    }
    variables = {}
    for name, image in images.items():
        found = re.fullmatch(r"\$\{(?P<var>[A-Z_]+_IMAGE):-(?P<default>[^}]+)\}", image)
        assert found, f"{name}: {image} is not ${{NAME_IMAGE:-default}}"
        variables[name] = found["var"]
    assert variables["redis"] == "REDIS_IMAGE" and variables["postgres"] == "POSTGRES_IMAGE"
    assert {variables[name] for name in GAITLAB_SERVICES} == {"GAITLAB_IMAGE"}
    # The stand-ins: one a line from the image's env, the others given by name.
    retagged = load_compose({**VARIABLES, "REDIS_IMAGE": "local/redis:1"})["services"]
    assert retagged["redis"]["image"] == "local/redis:1"


def test_the_base_images_are_build_args_with_the_dockerfiles_defaults() -> None:
    defaults = dockerfile_args()
    assert set(defaults) == {"PYTHON_IMAGE", "NODE_IMAGE"}
    for name in GAITLAB_SERVICES:
        build = raw_compose()["services"][name]["build"]
        assert build["context"] == "."
        for arg, value in build["args"].items():
            assert value == f"${{{arg}:-{defaults[arg]}}}", (name, arg, value)
        assert set(build["args"]) == set(defaults)
    stages = dockerfile_stages(build_args={"PYTHON_IMAGE": "local/py:1", "NODE_IMAGE": "n:2"})
    assert [stage.image for stage in stages] == ["local/py:1", "n:2", "local/py:1"]


def test_the_stand_ins_answer_every_image_variable() -> None:
    sys.path.insert(0, str(ROOT / "deploy"))
    try:
        import local_images
    finally:
        sys.path.remove(str(ROOT / "deploy"))
    stand_ins = {"PYTHON_IMAGE", *local_images.DERIVED}
    used = used_variables(COMPOSE_FILE)
    assert stand_ins == {v for v in used if v.endswith("_IMAGE")} - {"GAITLAB_IMAGE"}
    for name in local_images.DERIVED.values():
        assert (ROOT / "deploy" / "images" / f"{name}.Dockerfile").is_file(), name


def test_compose_1_29_can_read_both_files() -> None:
    """No top-level `name:` and no healthcheck `start_interval` (Compose v2 only)."""
    for path in (COMPOSE_FILE, HOST_FILE):
        data = raw_compose(path)
        assert "name" not in data and "version" not in data, path.name
        for name, service in data["services"].items():
            assert "start_interval" not in (service.get("healthcheck") or {}), (path.name, name)
    compose = shutil.which("docker-compose")
    if compose is None:
        return  # the static part above is the check, where Compose 1.x is not installed
    env = {"PATH": "/usr/bin:/bin", **VARIABLES}
    for files in (["-f", "docker-compose.yml"], ["-f", str(COMPOSE_FILE), "-f", str(HOST_FILE)]):
        done = subprocess.run(
            [compose, "--project-directory", str(ROOT), *files, "config", "-q"],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr


@pytest.fixture(scope="module")
def host_services() -> dict[str, Any]:
    return dict(load_host_compose(VARIABLES)["services"])


def test_the_host_override_changes_the_networking_and_nothing_else(
    services: dict[str, Any], host_services: dict[str, Any]
) -> None:
    host = raw_compose(HOST_FILE)
    assert set(host) == {"services"} and set(host["services"]) == set(services)
    allowed = {"network_mode", "build", "command", "environment", "healthcheck"}
    for name, override in host["services"].items():
        assert override["network_mode"] == "host", name
        assert set(override) <= allowed, (name, set(override) - allowed)
        assert set(override.get("build") or {}) <= {"network"}, name
        assert not set(override.get("healthcheck") or {}) - {"test"}, name
    for name, service in host_services.items():
        assert "ports" not in service, name  # Compose 1.29 refuses them in the host network
        base = {k: v for k, v in services[name].items() if k not in allowed | {"ports"}}
        assert base == {k: v for k, v in service.items() if k in base}, name
    # The worker still gets Redis and nothing else; the services keep their commands.
    assert set(environment(host_services["worker"])) == {
        "REDIS_URL",
        "GAITLAB_QUEUE",
        "GAITLAB_WORKER_KIND",
    }
    assert service_command(host_services["scheduler"]) == service_command(services["scheduler"])
    redis = " ".join(host_services["redis"]["command"])
    assert "--appendonly yes" in redis and "--maxmemory-policy noeviction" in redis


def _port(url: str) -> int:
    found = re.search(r"@?127\.0\.0\.1:(\d+)", url)
    assert found, url
    return int(found.group(1))


def test_every_service_listens_on_the_loopback_on_a_port_of_its_own() -> None:
    ports = {"GAITLAB_PORT": "18000", "GAITLAB_REDIS_PORT": "16380"}
    services = load_host_compose({**VARIABLES, **ports, "GAITLAB_POSTGRES_PORT": "15433"})[
        "services"
    ]
    redis = services["redis"]["command"]
    assert redis[redis.index("--bind") + 1] == "127.0.0.1"
    assert redis[redis.index("--port") + 1] == "16380"
    assert "16380" in healthcheck_command(services["redis"])
    postgres = services["postgres"]
    assert "listen_addresses=127.0.0.1" in postgres["command"]
    assert environment(postgres)["PGPORT"] == "15433"  # the server's and pg_isready's port
    assert "--auth-host=scram-sha-256" in environment(postgres)["POSTGRES_INITDB_ARGS"]
    api = service_command(services["api"])
    assert api[api.index("--host") + 1] == "127.0.0.1" and api[api.index("--port") + 1] == "18000"
    assert healthcheck_command(services["api"])[-2:] == ["--port", "18000"]
    for name in GAITLAB_SERVICES:
        env = environment(services[name])
        assert _port(env["REDIS_URL"]) == 16380, name
        if "DATABASE_URL" in env:
            assert env["DATABASE_URL"] == "postgresql://gaitlab:pw@127.0.0.1:15433/gaitlab"
    dashboard = environment(services["rq-dashboard"])
    assert dashboard["RQ_DASHBOARD_BIND"] == "127.0.0.1"
    assert _port(dashboard["RQ_DASHBOARD_REDIS_URL"]) == 16380
    assert healthcheck_command(services["rq-dashboard"])[-1] == dashboard["RQ_DASHBOARD_PORT"]
    # The defaults keep clear of a Redis and a PostgreSQL the machine may run itself.
    defaults = load_host_compose(VARIABLES)["services"]
    taken = {6379, 5432}
    assert _port(environment(defaults["api"])["REDIS_URL"]) not in taken
    assert _port(environment(defaults["api"])["DATABASE_URL"]) not in taken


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


def test_the_dockerfile_pulls_no_frontend_image() -> None:
    first = (ROOT / "Dockerfile").read_text().splitlines()[0]
    assert not re.match(r"#\s*syntax\s*=", first, re.I), first
