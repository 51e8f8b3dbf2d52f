#!/usr/bin/env bash
# docker compose for one machine whose containers share its network: docker-compose.yml
# with docker-compose.host.yml merged onto it. Any compose command and its options:
#
#   deploy/compose-host.sh up -d --build
#   deploy/compose-host.sh ps
#   deploy/compose-host.sh up -d --scale worker=4
#   deploy/compose-host.sh down
#
# Compose 1.29 refuses published ports on a container in the host's network, and an
# override cannot take them away, so the base file goes to compose without its `ports:`
# (written to a temporary file; the project folder stays this checkout, so .env, the
# build context and the project name are what they would be). Compose v2 is used when
# the Docker client has it, else docker-compose. $DOCKER names the Docker client whose
# folder goes first on PATH (Compose 1.29 builds with the `docker` it finds there, and
# needs one with BuildKit).
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
if [ -n "${DOCKER:-}" ]; then
  PATH="$(dirname "$DOCKER"):$PATH"
fi
export DOCKER_BUILDKIT=1 COMPOSE_DOCKER_CLI_BUILD=1

if docker compose version >/dev/null 2>&1; then
  compose=(docker compose)
elif command -v docker-compose >/dev/null; then
  compose=(docker-compose)
else
  echo "compose-host: neither 'docker compose' nor 'docker-compose' is installed" >&2
  exit 2
fi

# A Python with PyYAML (Compose 1.29 is one, so Debian's python3 has it).
python=""
for candidate in python3 /usr/bin/python3; do
  if "$candidate" -c "import yaml" 2>/dev/null; then python="$candidate"; break; fi
done
if [ -z "$python" ]; then
  echo "compose-host: needs python3 with PyYAML (apt-get install python3-yaml)" >&2
  exit 2
fi

base="$(mktemp "${TMPDIR:-/tmp}/gaitlab-compose.XXXXXX.yml")"
trap 'rm -f "$base"' EXIT
"$python" - "$root/docker-compose.yml" > "$base" <<'EOF'
import sys

import yaml

with open(sys.argv[1]) as file:
    data = yaml.safe_load(file)  # anchors and merge keys resolved; ${...} left as text
for service in data.get("services", {}).values():
    service.pop("ports", None)
yaml.safe_dump(data, sys.stdout, sort_keys=False)
EOF

"${compose[@]}" --project-directory "$root" -f "$base" -f "$root/docker-compose.host.yml" "$@"
