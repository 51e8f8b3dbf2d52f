# One image for every role of gaitlab (see docker-compose.yml):
#   docker run IMAGE               the REST API on port 8000 (`gaitlab serve`)
#   docker run IMAGE scheduler     the coordinator (needs DATABASE_URL, REDIS_URL)
#   docker run IMAGE worker        an RQ worker (needs REDIS_URL only)
# Build with BuildKit (the cache mount below needs it): Docker 23 and Compose v2 use it
# by default; before them set DOCKER_BUILDKIT=1, and for Compose 1.29 also
# COMPOSE_DOCKER_CLI_BUILD=1 (deploy/compose-host.sh sets both). No `# syntax=` line:
# the Dockerfile frontend built into the engine is enough, and needs no registry.

# The base images. Where no registry is reachable, deploy/local_images.py builds
# stand-ins from Debian's packages and prints these two (see README.md).
ARG PYTHON_IMAGE=python:3.11.11-slim-bookworm
ARG NODE_IMAGE=node:22.12.0-bookworm-slim

# ---- build: the project and its locked dependencies in a virtualenv -----------------
FROM ${PYTHON_IMAGE} AS build

# pybullet publishes wheels for x86-64 only; on other machines pip compiles it.
RUN if [ "$(dpkg --print-architecture)" != amd64 ]; then \
        apt-get update \
        && apt-get install -y --no-install-recommends build-essential \
        && rm -rf /var/lib/apt/lists/*; \
    fi

ENV PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH

WORKDIR /src
COPY pyproject.toml constraints.txt README.md ./
COPY gaitlab gaitlab
COPY core core
COPY dispatch dispatch
COPY body body
COPY evolution evolution
COPY sim sim
COPY worker worker
COPY scheduler scheduler
COPY db db
COPY api api
# The Makefile's set-up, from the same lock file (constraints.txt); not editable, and
# without the dev extra.
RUN pip install -q --upgrade pip
RUN --mount=type=cache,target=/root/.cache/pip \
    pip install -q -c constraints.txt .

# ---- the dashboard's chart library (uPlot), as `make setup` installs it -------------
FROM ${NODE_IMAGE} AS npm
WORKDIR /src
COPY package.json package-lock.json ./
RUN npm ci --no-audit --no-fund

# ---- runtime: the virtualenv alone, run by an unprivileged user ---------------------
FROM ${PYTHON_IMAGE}
LABEL org.opencontainers.image.title="gaitlab"

RUN groupadd --system --gid 10001 gaitlab \
    && useradd --system --uid 10001 --gid gaitlab --create-home \
        --home-dir /var/lib/gaitlab --shell /usr/sbin/nologin gaitlab

COPY --from=build /opt/venv /opt/venv
# api/dashboard.py serves uPlot from node_modules beside its package folder.
COPY --from=npm /src/node_modules /opt/venv/lib/python3.11/site-packages/node_modules
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    GAITLAB_HOME=/var/lib/gaitlab

# Import PyBullet (and the job module that workers import before forking) once at
# build time: a broken wheel, or uPlot missing where the API looks, fails the build.
RUN python -c "import pybullet, worker.jobs, worker.render, scheduler.coordinator, api.app" \
    && python -c "import api.dashboard as d; assert (d.NODE_MODULES / 'uplot').is_dir()" \
    && gaitlab --help > /dev/null

USER gaitlab
WORKDIR /var/lib/gaitlab
EXPOSE 8000

# The role is found from the running command (serve, scheduler or worker); compose
# names it explicitly with --role.
HEALTHCHECK --interval=15s --timeout=10s --start-period=30s --retries=3 \
    CMD ["gaitlab", "health"]

ENTRYPOINT ["gaitlab"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000"]
