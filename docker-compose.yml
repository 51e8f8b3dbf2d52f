# gaitlab as containers on one machine:
#   cp .env.example .env            # then set the passwords in it
#   docker compose up -d --build    # the API and dashboard on http://localhost:8000/
#   docker compose up -d --scale worker=8
# README.md, "Running it: three ways", explains the rest (remote workers, backups, a
# machine that reaches no image registry, one whose containers share the host network).
#
# Written for Compose v2 and for Compose 1.29 alike: no top-level `name:` (the project
# is named by COMPOSE_PROJECT_NAME in .env, or by the folder) and no healthcheck
# `start_interval` (Compose v2 and Engine 25 only). Every image name is a variable with
# today's default; deploy/local_images.py prints stand-ins built from Debian's packages.

# What the three gaitlab services share: one image, built from the Dockerfile here.
x-gaitlab: &gaitlab
  image: ${GAITLAB_IMAGE:-gaitlab:0.1.0}
  build:
    context: .
    args:
      PYTHON_IMAGE: ${PYTHON_IMAGE:-python:3.11.11-slim-bookworm}
      NODE_IMAGE: ${NODE_IMAGE:-node:22.12.0-bookworm-slim}
  init: true # PID 1 forwards signals and reaps the work horses that RQ forks
  restart: unless-stopped

x-database-url: &database-url "postgresql://${POSTGRES_USER:-gaitlab}:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env (see .env.example)}@postgres:5432/${POSTGRES_DB:-gaitlab}"

services:
  redis:
    image: ${REDIS_IMAGE:-redis:7.4.2-alpine}
    # The queue must not lose or evict jobs: append-only file on, eviction off (a full
    # Redis refuses new jobs, which the coordinator retries, instead of dropping old ones).
    command: ["redis-server", "--appendonly", "yes", "--maxmemory-policy", "noeviction"]
    volumes:
      - redis-data:/data
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10

  postgres:
    image: ${POSTGRES_IMAGE:-postgres:16.6-bookworm}
    environment:
      POSTGRES_USER: ${POSTGRES_USER:-gaitlab}
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env (see .env.example)}
      POSTGRES_DB: ${POSTGRES_DB:-gaitlab}
    volumes:
      - postgres-data:/var/lib/postgresql/data
    restart: unless-stopped
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U \"$${POSTGRES_USER}\" -d \"$${POSTGRES_DB}\""]
      interval: 5s
      timeout: 3s
      retries: 10

  api:
    <<: *gaitlab
    # No command: the image's CMD, `gaitlab serve --host 0.0.0.0 --port 8000`, which
    # migrates the database before it serves (the only service that does it first).
    environment:
      DATABASE_URL: *database-url
      REDIS_URL: redis://redis:6379/0
      GAITLAB_QUEUE: ${GAITLAB_QUEUE:-gaitlab}
      GAITLAB_API_TOKEN: ${GAITLAB_API_TOKEN:?set GAITLAB_API_TOKEN in .env (see .env.example)}
    ports:
      - "${GAITLAB_PORT:-8000}:8000"
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    healthcheck:
      # Every 10 s: without start_interval, the interval is also how soon a service that
      # started turns healthy (and its dependants start). A check costs 0.4 to 0.8 s of CPU
      # (`gaitlab health` imports only its own command: worker 0.4, api 0.6, scheduler 0.8).
      test: ["CMD", "gaitlab", "health", "--role", "api", "--port", "8000"]
      interval: 10s
      timeout: 10s
      start_period: 60s
      retries: 3

  scheduler:
    <<: *gaitlab
    command: ["scheduler", "--backend", "rq"]
    environment:
      DATABASE_URL: *database-url
      REDIS_URL: redis://redis:6379/0
      GAITLAB_QUEUE: ${GAITLAB_QUEUE:-gaitlab}
    depends_on:
      # A healthy api has migrated the database: the scheduler's own upgrade is a no-op.
      api:
        condition: service_healthy
      redis:
        condition: service_healthy
    stop_grace_period: 30s # it releases its leases on SIGTERM
    healthcheck:
      test: ["CMD", "gaitlab", "health", "--role", "scheduler"]
      interval: 10s
      timeout: 10s
      start_period: 60s
      retries: 3

  worker:
    <<: *gaitlab
    command: ["worker"]
    # Redis and nothing else: workers never see the database or its credentials.
    environment:
      REDIS_URL: redis://redis:6379/0
      GAITLAB_QUEUE: ${GAITLAB_QUEUE:-gaitlab}
      # fork: a work horse forked per job; simple: every job in the worker's own process.
      GAITLAB_WORKER_KIND: ${GAITLAB_WORKER_KIND:-simple}
    deploy:
      replicas: 2 # one per core: docker compose up -d --scale worker=N
    depends_on:
      redis:
        condition: service_healthy
    stop_grace_period: 2m # SIGTERM lets the batch in hand finish
    healthcheck:
      test: ["CMD", "gaitlab", "health", "--role", "worker"]
      interval: 10s
      timeout: 10s
      start_period: 60s
      retries: 3

  rq-dashboard:
    image: ${RQ_DASHBOARD_IMAGE:-cjlapao/rq-dashboard:0.8.1}
    init: true # its server is no PID 1: SIGTERM stops it at once
    environment:
      RQ_DASHBOARD_REDIS_URL: redis://redis:6379/0
    ports:
      - "127.0.0.1:9181:9181" # no authentication: this machine only
    depends_on:
      redis:
        condition: service_healthy
    restart: unless-stopped
    healthcheck:
      test:
        - CMD
        - python3
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:9181/', timeout=5)"
      interval: 10s
      timeout: 10s
      start_period: 30s
      retries: 3

volumes:
  redis-data:
  postgres-data:
