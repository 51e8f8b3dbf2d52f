"""Read docker-compose.yml (with docker-compose.host.yml merged, as deploy/compose-host.sh
does) and the Dockerfile the way Docker would, and map a service onto this machine: its
command and healthcheck as real argv, its environment with the other services' host names
replaced by 127.0.0.1."""

from __future__ import annotations

import json
import re
import shlex
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit, urlunsplit

import yaml

ROOT = Path(__file__).resolve().parents[2]
COMPOSE_FILE = ROOT / "docker-compose.yml"
HOST_FILE = ROOT / "docker-compose.host.yml"
DOCKERFILE = ROOT / "Dockerfile"
LOOPBACK = "127.0.0.1"

# The compose-spec interpolation: $$, $NAME, ${NAME}, ${NAME:-default}, ${NAME-default},
# ${NAME:?error}, ${NAME?error}, ${NAME:+value}, ${NAME+value}.
_REFERENCE = re.compile(
    r"\$(?:(?P<escaped>\$)|\{(?P<braced>[^}]*)\}|(?P<named>[A-Za-z_][A-Za-z0-9_]*))"
)
_BRACED = re.compile(r"(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:(?P<op>:?[-?+])(?P<arg>.*))?", re.S)


class ComposeError(ValueError):
    pass


def interpolate(value: str, variables: Mapping[str, str]) -> str:
    def substitute(match: re.Match[str]) -> str:
        if match["escaped"]:
            return "$"
        if match["named"]:
            return variables.get(match["named"], "")
        braced = _BRACED.fullmatch(match["braced"])
        if braced is None:
            raise ComposeError(f"bad reference ${{{match['braced']}}}")
        name, op, arg = braced["name"], braced["op"], braced["arg"] or ""
        current = variables.get(name)
        unset_or_empty = not current
        if op is None:
            return current or ""
        if op in (":-", "-"):
            missing = unset_or_empty if op == ":-" else current is None
            return arg if missing else str(current)
        if op in (":?", "?"):
            missing = unset_or_empty if op == ":?" else current is None
            if missing:
                raise ComposeError(f"required variable {name} is missing: {arg}")
            return str(current)
        present = not unset_or_empty if op == ":+" else current is not None
        return arg if present else ""

    return _REFERENCE.sub(substitute, value)


def _walk(node: Any, variables: Mapping[str, str]) -> Any:
    if isinstance(node, str):
        return interpolate(node, variables)
    if isinstance(node, list):
        return [_walk(item, variables) for item in node]
    if isinstance(node, dict):
        return {key: _walk(value, variables) for key, value in node.items()}
    return node


def raw_compose(path: Path = COMPOSE_FILE) -> dict[str, Any]:
    """The file as YAML (anchors and merge keys resolved), not interpolated."""
    data: dict[str, Any] = yaml.safe_load(path.read_text())
    return data


def load_compose(variables: Mapping[str, str]) -> dict[str, Any]:
    """The file interpolated with `variables` (what docker compose reads from .env)."""
    data: dict[str, Any] = _walk(raw_compose(), variables)
    return data


# Compose's merge of an override onto a service: these keys merge as mappings, the rest
# are replaced (and `ports`, a list, would be appended: deploy/compose-host.sh drops them).
_MERGED_MAPPINGS = ("environment", "healthcheck", "build", "depends_on", "labels")


def merge_service(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in override.items():
        if key in _MERGED_MAPPINGS and isinstance(value, dict):
            below = merged.get(key) or {}
            if key == "environment":
                below = environment({"environment": below})
            elif key == "build" and isinstance(below, str):
                below = {"context": below}
            merged[key] = {**below, **value}
        else:
            merged[key] = value
    return merged


def load_host_compose(variables: Mapping[str, str]) -> dict[str, Any]:
    """What deploy/compose-host.sh gives compose: docker-compose.yml less its `ports:`,
    with docker-compose.host.yml merged onto it, interpolated."""
    base, host = raw_compose(), raw_compose(HOST_FILE)
    services = {}
    for name, service in base["services"].items():
        without_ports = {k: v for k, v in service.items() if k != "ports"}
        services[name] = merge_service(without_ports, host["services"].get(name) or {})
    data: dict[str, Any] = _walk({**base, "services": services}, variables)
    return data


def required_variables(path: Path = COMPOSE_FILE) -> set[str]:
    """The names the compose file refuses to run without (${NAME:?...} / ${NAME?...})."""
    text = path.read_text()
    return set(re.findall(r"\$\{([A-Za-z_][A-Za-z0-9_]*):?\?", text))


def used_variables(path: Path) -> set[str]:
    """Every ${NAME...} a compose file reads."""
    return set(re.findall(r"(?<!\$)\$\{([A-Za-z_][A-Za-z0-9_]*)", path.read_text()))


def environment(service: Mapping[str, Any]) -> dict[str, str]:
    """A service's `environment:` as a dict (both the mapping and the list forms)."""
    env = service.get("environment") or {}
    if isinstance(env, list):
        pairs = (item.split("=", 1) if "=" in item else (item, "") for item in env)
        return {key: value for key, value in pairs}
    return {str(key): "" if value is None else str(value) for key, value in env.items()}


def container_ports(service: Mapping[str, Any]) -> list[int]:
    """The container side of each published port ("HOST:CONTAINER", "IP:HOST:CONTAINER")."""
    ports = []
    for entry in service.get("ports") or []:
        if isinstance(entry, dict):
            ports.append(int(entry["target"]))
        else:
            ports.append(int(str(entry).split("/")[0].rsplit(":", 1)[-1]))
    return ports


# ---- the Dockerfile ---------------------------------------------------------------------


@dataclass
class Stage:
    image: str
    name: str | None
    instructions: list[tuple[str, str]] = field(default_factory=list)

    def last(self, keyword: str) -> str | None:
        found = [arg for key, arg in self.instructions if key == keyword]
        return found[-1] if found else None

    def all(self, keyword: str) -> list[str]:
        return [arg for key, arg in self.instructions if key == keyword]


def dockerfile_args(path: Path = DOCKERFILE) -> dict[str, str]:
    """The ARGs declared before the first FROM (the ones FROM may use), with defaults."""
    found: dict[str, str] = {}
    for keyword, argument in _instructions(path):
        if keyword == "FROM":
            break
        if keyword == "ARG":
            name, _, default = argument.partition("=")
            found[name.strip()] = default.strip()
    return found


def _instructions(path: Path) -> list[tuple[str, str]]:
    """(KEYWORD, argument) of each instruction, continuation lines joined, comments dropped."""
    lines: list[str] = []
    pending = ""
    for raw in path.read_text().splitlines():
        stripped = raw.strip()
        if not pending and (not stripped or stripped.startswith("#")):
            continue
        if pending and stripped.startswith("#"):
            continue
        if stripped.endswith("\\"):
            pending += stripped[:-1].strip() + " "
            continue
        lines.append(pending + stripped)
        pending = ""
    found = []
    for line in lines:
        keyword, _, argument = line.partition(" ")
        found.append((keyword.upper(), argument.strip()))
    return found


def dockerfile_stages(
    path: Path = DOCKERFILE, build_args: Mapping[str, str] | None = None
) -> list[Stage]:
    """Each FROM stage with its instructions; FROM's ${ARG}s resolved from `build_args`,
    else the ARG's default (as `docker build --build-arg` would)."""
    args = {**dockerfile_args(path), **(build_args or {})}
    stages: list[Stage] = []
    for keyword, argument in _instructions(path):
        if keyword == "FROM":
            words = interpolate(argument, args).split()
            name = words[2] if len(words) >= 3 and words[1].upper() == "AS" else None
            stages.append(Stage(words[0], name))
        elif stages:
            stages[-1].instructions.append((keyword, argument))
    return stages


def exec_form(argument: str) -> list[str]:
    """ENTRYPOINT/CMD/HEALTHCHECK CMD arguments: the JSON form, or a shell line."""
    argument = argument.strip()
    if argument.startswith("["):
        words: list[str] = json.loads(argument)
        return words
    return ["/bin/sh", "-c", argument]


def image_command() -> list[str]:
    """What the final image runs when compose gives no command: ENTRYPOINT + CMD."""
    final = dockerfile_stages()[-1]
    entrypoint = final.last("ENTRYPOINT")
    cmd = final.last("CMD")
    return [*(exec_form(entrypoint) if entrypoint else []), *(exec_form(cmd) if cmd else [])]


def image_entrypoint() -> list[str]:
    final = dockerfile_stages()[-1]
    entrypoint = final.last("ENTRYPOINT")
    return exec_form(entrypoint) if entrypoint else []


def service_command(service: Mapping[str, Any]) -> list[str]:
    """The argv a container of `service` starts with (compose's command replaces CMD)."""
    if "command" not in service:
        return image_command()
    command = service["command"]
    words = shlex.split(command) if isinstance(command, str) else [str(w) for w in command]
    entrypoint = service.get("entrypoint")
    if entrypoint is not None:
        base = shlex.split(entrypoint) if isinstance(entrypoint, str) else list(entrypoint)
        return [*base, *words]
    return [*image_entrypoint(), *words]


def healthcheck_command(service: Mapping[str, Any]) -> list[str]:
    test = service["healthcheck"]["test"]
    if isinstance(test, str):
        return ["/bin/sh", "-c", test]
    if test[0] == "CMD":
        return [str(word) for word in test[1:]]
    if test[0] == "CMD-SHELL":
        return ["/bin/sh", "-c", str(test[1])]
    raise ComposeError(f"healthcheck test {test!r} has no command")


# ---- onto this machine ----------------------------------------------------------------


def to_loopback(value: str, hosts: set[str], ports: Mapping[str, int] | None = None) -> str:
    """A URL naming one of the compose services' hosts, pointed at 127.0.0.1 instead (and
    at the port `ports` gives that host, where it gives one)."""
    if "://" not in value:
        return value
    parts = urlsplit(value)
    if parts.hostname not in hosts:
        return value
    userinfo, _, hostport = parts.netloc.rpartition("@")
    number = (ports or {}).get(parts.hostname) or parts.port
    port = f":{number}" if number else ""
    netloc = f"{userinfo}@{LOOPBACK}{port}" if userinfo else f"{LOOPBACK}{port}"
    assert hostport.split(":")[0] == parts.hostname
    return urlunsplit(parts._replace(netloc=netloc))


def on_this_machine(argv: list[str], executables: Mapping[str, str], ports: Mapping[int, int]):
    """argv with the image's programs replaced by local paths, `--port` values mapped as
    the published ports are, and `--host 0.0.0.0` narrowed to the loopback."""
    mapped = [executables.get(argv[0], argv[0]), *argv[1:]]
    for i, word in enumerate(mapped[:-1]):
        following = mapped[i + 1]
        if word == "--port" and following.isdigit() and int(following) in ports:
            mapped[i + 1] = str(ports[int(following)])
        if word == "--host" and following == "0.0.0.0":
            mapped[i + 1] = LOOPBACK
    return mapped
