#!/usr/bin/env python3
"""Build stand-ins for the images the Dockerfile and docker-compose.yml pull, from Debian.

For a machine that reaches Debian's packages and PyPI but no image registry. One
debootstrap root (bookworm, minbase, with Python 3.11) is imported as the Python image;
the others are built on it from deploy/images/*.Dockerfile with apt-get or pip:

    PYTHON_IMAGE        python:3.11-slim-bookworm   Debian's python3 (3.11) and venv
    NODE_IMAGE          node (the npm stage)        Debian's nodejs and npm
    REDIS_IMAGE         redis                       Debian's redis-server
    POSTGRES_IMAGE      postgres                    Debian's PostgreSQL 15, with the
                                                    official POSTGRES_* initialisation
    RQ_DASHBOARD_IMAGE  cjlapao/rq-dashboard        rq-dashboard from PyPI

Each image is tagged with a hash of what it is made from (the mirror, the CA bundle,
this recipe, its Dockerfile and files), so a second run finds them all and builds
nothing. The last lines on stdout are `export NAME=IMAGE`, one per variable, for
`eval "$(python3 deploy/local_images.py)"`; progress goes to stderr.

Needs root (debootstrap), debootstrap and a Docker client with BuildKit. The Docker
client is $DOCKER, else the one of Debian's docker.io package, else `docker`.
"""

from __future__ import annotations

import argparse
import hashlib
import inspect
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
IMAGES = HERE / "images"
SUITE = "bookworm"
PREFIX = "gaitlab-local"
BASE_PACKAGES = ("python3", "python3-venv", "python3-pip", "python-is-python3", "ca-certificates")
DEFAULT_MIRROR = "http://deb.debian.org/debian"
DEFAULT_CA_BUNDLE = "/etc/ssl/certs/ca-certificates.crt"
# The variable each stand-in answers (docker-compose.yml and the Dockerfile's ARGs), and
# the recipe in deploy/images/ for the ones built on the base.
DERIVED = {
    "NODE_IMAGE": "node",
    "REDIS_IMAGE": "redis",
    "POSTGRES_IMAGE": "postgres",
    "RQ_DASHBOARD_IMAGE": "rq-dashboard",
}

__all__ = ["DERIVED", "build_all", "main", "prune"]


class BuildError(RuntimeError):
    pass


def log(message: str) -> None:
    print(f"local-images: {message}", file=sys.stderr, flush=True)


def docker_client() -> str:
    """$DOCKER, else the client of Debian's docker.io (it has BuildKit), else `docker`."""
    if os.environ.get("DOCKER"):
        return os.environ["DOCKER"]
    try:
        files = subprocess.run(
            ["dpkg", "-L", "docker.io"], capture_output=True, text=True, check=True
        ).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        files = []
    found = [f for f in files if f.endswith("/bin/docker")]
    return found[0] if found else "docker"


def apt_sources() -> list[tuple[str, str, str]]:
    """(URI, suite, components) of each Debian `deb` source of this machine's apt."""
    found: list[tuple[str, str, str]] = []
    paths = [Path("/etc/apt/sources.list"), *sorted(Path("/etc/apt/sources.list.d").glob("*"))]
    for path in paths:
        if not path.is_file():
            continue
        text = path.read_text(errors="replace")
        if path.suffix == ".sources":
            for stanza in re.split(r"\n\s*\n", text):
                fields = dict(
                    (key.strip().lower(), value.strip())
                    for key, _, value in (
                        line.partition(":")
                        for line in stanza.splitlines()
                        if line.strip() and not line.startswith(("#", " "))
                    )
                )
                if "deb" not in fields.get("types", "").split():
                    continue
                if fields.get("enabled", "yes").lower() == "no":
                    continue
                for uri in fields.get("uris", "").split():
                    for suite in fields.get("suites", "").split():
                        found.append((uri, suite, fields.get("components", "main")))
        elif path.suffix == ".list":
            for line in text.splitlines():
                words = re.sub(r"\[[^]]*\]", "", line).split()
                if len(words) >= 3 and words[0] == "deb":
                    found.append((words[1], words[2], " ".join(words[3:]) or "main"))
    return [s for s in found if re.search(r"/debian(-security)?/?$", s[0])]


def mirror(sources: list[tuple[str, str, str]]) -> str:
    """The Debian mirror of this machine (the first source of the suite itself)."""
    for uri, suite, _ in sources:
        if suite == SUITE and not uri.rstrip("/").endswith("-security"):
            return uri.rstrip("/")
    return DEFAULT_MIRROR


def ca_bundle() -> Path:
    """The CA bundle pip is configured with here (`pip config list`), so that pip (and
    npm) inside the images trust what pip on this machine trusts."""
    for pip in ([sys.executable, "-m", "pip"], ["pip3"], ["pip"]):
        try:
            listing = subprocess.run(
                [*pip, "config", "list"], capture_output=True, text=True, timeout=60
            ).stdout
        except (OSError, subprocess.TimeoutExpired):
            continue
        match = re.search(r"^[\w:.-]*\.cert='([^']+)'", listing, re.M)
        if match and Path(match.group(1)).is_file():
            return Path(match.group(1))
    if os.environ.get("PIP_CERT") and Path(os.environ["PIP_CERT"]).is_file():
        return Path(os.environ["PIP_CERT"])
    return Path(DEFAULT_CA_BUNDLE)


def digest(*parts: bytes | str) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part.encode() if isinstance(part, str) else part)
        h.update(b"\0")
    return h.hexdigest()[:12]


def exists(docker: str, image: str) -> bool:
    done = subprocess.run([docker, "image", "inspect", image], capture_output=True)
    return done.returncode == 0


def sources_list(sources: list[tuple[str, str, str]], base_mirror: str) -> str:
    """apt sources for the image: this machine's Debian sources of the suite (updates and
    security included), or the mirror alone."""
    lines = [
        f"deb {uri} {suite} {components}"
        for uri, suite, components in sources
        if suite == SUITE or suite.startswith(f"{SUITE}-")
    ]
    return "\n".join(dict.fromkeys(lines or [f"deb {base_mirror} {SUITE} main"])) + "\n"


def build_root(root: Path, base_mirror: str, apt_list: str, bundle: Path) -> None:
    """A minbase bookworm with Python, pip trusting `bundle`, apt caches emptied."""
    subprocess.run(
        [
            "debootstrap",
            "--variant=minbase",
            f"--include={','.join(BASE_PACKAGES)}",
            SUITE,
            str(root),
            base_mirror,
        ],
        check=True,
        stdout=sys.stderr,
    )
    (root / "etc/apt/sources.list").write_text(apt_list)
    certs = root / "etc/ssl/certs"
    certs.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(bundle, certs / "ca-certificates.crt")
    (root / "etc/pip.conf").write_text(
        "[global]\ncert = /etc/ssl/certs/ca-certificates.crt\ndisable-pip-version-check = true\n"
    )
    # apt in the image: no recommends, no caches (as the official slim images).
    (root / "etc/apt/apt.conf.d/90gaitlab-local").write_text(
        'APT::Install-Recommends "false";\nAPT::Install-Suggests "false";\n'
    )
    for leftover in ("var/cache/apt/archives", "var/lib/apt/lists"):
        for item in (root / leftover).glob("*"):
            if item.is_file():
                item.unlink()
    for name in ("etc/resolv.conf", "etc/hostname"):
        (root / name).unlink(missing_ok=True)


def import_root(docker: str, root: Path, image: str) -> None:
    tar = subprocess.Popen(["tar", "-C", str(root), "-c", "."], stdout=subprocess.PIPE)
    changes = [
        "ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin",
        "ENV LANG=C.UTF-8",
        'CMD ["python3"]',
    ]
    args = [docker, "import", *(f"--change={c}" for c in changes), "-", image]
    done = subprocess.run(args, stdin=tar.stdout, stdout=subprocess.DEVNULL)
    tar.wait()
    if tar.returncode or done.returncode:
        raise BuildError(f"importing {root} as {image} failed")


def build_base(docker: str, workdir: Path) -> str:
    sources = apt_sources()
    base_mirror = mirror(sources)
    apt_list = sources_list(sources, base_mirror)
    bundle = ca_bundle()
    recipe = inspect.getsource(build_root) + inspect.getsource(import_root)
    tag = digest(recipe, SUITE, ",".join(BASE_PACKAGES), base_mirror, apt_list, bundle.read_bytes())
    image = f"{PREFIX}/python:3.11-{SUITE}-{tag}"
    if exists(docker, image):
        log(f"{image} is there")
        return image
    if os.geteuid() != 0 or shutil.which("debootstrap") is None:
        raise BuildError(f"{image} is missing, and building it needs root and debootstrap")
    log(f"debootstrap {SUITE} from {base_mirror} (CA bundle {bundle})")
    started = time.monotonic()
    root = Path(tempfile.mkdtemp(prefix="root-", dir=workdir))
    try:
        build_root(root, base_mirror, apt_list, bundle)
        import_root(docker, root, image)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    log(f"{image} built in {time.monotonic() - started:.0f} s")
    return image


def build_derived(docker: str, base: str, name: str) -> str:
    dockerfile = IMAGES / f"{name}.Dockerfile"
    files = sorted(p for p in IMAGES.iterdir() if p.is_file() and p.name.startswith(name))
    tag = digest(base, *(f"{p.name}\n{p.read_text()}" for p in files))
    image = f"{PREFIX}/{name}:{SUITE}-{tag}"
    if exists(docker, image):
        log(f"{image} is there")
        return image
    log(f"building {image}")
    started = time.monotonic()
    env = {**os.environ, "DOCKER_BUILDKIT": "1"}
    args = [
        docker, "build", "--network", "host", "--progress", "plain",
        "--build-arg", f"BASE={base}", "-t", image, "-f", str(dockerfile), str(IMAGES),
    ]  # fmt: skip
    if subprocess.run(args, env=env, stdout=sys.stderr, stderr=sys.stderr).returncode:
        raise BuildError(f"building {image} failed")
    log(f"{image} built in {time.monotonic() - started:.0f} s")
    return image


def prune(docker: str, keep: set[str]) -> None:
    """Remove the stand-ins of earlier recipes (other tags of our own repositories); one
    still used by a container stays."""
    listed = subprocess.run(
        [docker, "images", "--format", "{{.Repository}}:{{.Tag}}", f"{PREFIX}/*"],
        capture_output=True,
        text=True,
    ).stdout.split()
    stale = [image for image in listed if image not in keep]
    if stale:
        log(f"removing earlier stand-ins: {', '.join(stale)}")
        subprocess.run([docker, "rmi", *stale], capture_output=True)


def build_all(docker: str, workdir: Path) -> dict[str, str]:
    """Every stand-in, built where missing: {variable: image}."""
    base = build_base(docker, workdir)
    images = {"PYTHON_IMAGE": base}
    for variable, name in DERIVED.items():
        images[variable] = build_derived(docker, base, name)
    prune(docker, set(images.values()))
    return images


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--workdir",
        type=Path,
        default=Path(os.environ.get("TMPDIR", "/var/tmp")),
        help="where the debootstrap root is made (and removed): default /var/tmp",
    )
    args = parser.parse_args(argv)
    docker = docker_client()
    if shutil.which(docker) is None:
        log(f"no Docker client {docker!r}")
        return 2
    try:
        images = build_all(docker, args.workdir)
    except (BuildError, subprocess.CalledProcessError, OSError) as error:
        log(f"failed: {error}")
        return 1
    for variable, image in images.items():
        print(f"export {variable}={image}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
