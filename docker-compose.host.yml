# docker-compose.yml on one machine whose containers share its network: for hosts where
# traffic between containers on a bridge network does not flow (or no bridge may be
# made), every container runs in the host's network and listens on 127.0.0.1 only, each
# service on a port of its own (the defaults keep clear of a Redis on 6379 and a
# PostgreSQL on 5432 that the machine may already run). Builds use the host network too.
#
#   deploy/compose-host.sh up -d --build     # both files, with Compose v2 or 1.29
#
# Published `ports:` mean nothing in the host's network and Compose 1.29 refuses them
# there, so deploy/compose-host.sh merges this file onto docker-compose.yml less its
# `ports:` (Compose v2 accepts `docker compose -f docker-compose.yml -f
# docker-compose.host.yml` as it is, and warns that it discards them). Nothing else of
# docker-compose.yml changes: the same images, commands, volumes, healthchecks.
#
# The ports, set in .env (see .env.example):
#   GAITLAB_PORT               the API and dashboard, http://127.0.0.1:8000/
#   GAITLAB_REDIS_PORT         Redis (16379)
#   GAITLAB_POSTGRES_PORT      PostgreSQL (15432)
#   GAITLAB_RQ_DASHBOARD_PORT  the RQ dashboard (9181)

services:
  redis:
    network_mode: host
    command:
      - redis-server
      - --appendonly
      - "yes"
      - --maxmemory-policy
      - noeviction
      - --bind
      - 127.0.0.1
      - --port
      - "${GAITLAB_REDIS_PORT:-16379}"
    healthcheck:
      test: ["CMD", "redis-cli", "-h", "127.0.0.1", "-p", "${GAITLAB_REDIS_PORT:-16379}", "ping"]

  postgres:
    network_mode: host
    command: ["postgres", "-c", "listen_addresses=127.0.0.1"]
    environment:
      # The server and pg_isready (the healthcheck) both take their port from PGPORT.
      PGPORT: "${GAITLAB_POSTGRES_PORT:-15432}"
      # Every process of the machine shares this loopback: the password is asked on it
      # too (the official image trusts loopback connections by default).
      POSTGRES_INITDB_ARGS: --auth-host=scram-sha-256

  api:
    network_mode: host
    build:
      network: host
    command: ["serve", "--host", "127.0.0.1", "--port", "${GAITLAB_PORT:-8000}"]
    environment:
      DATABASE_URL: "postgresql://${POSTGRES_USER:-gaitlab}:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env (see .env.example)}@127.0.0.1:${GAITLAB_POSTGRES_PORT:-15432}/${POSTGRES_DB:-gaitlab}"
      REDIS_URL: "redis://127.0.0.1:${GAITLAB_REDIS_PORT:-16379}/0"
    healthcheck:
      test: ["CMD", "gaitlab", "health", "--role", "api", "--port", "${GAITLAB_PORT:-8000}"]

  scheduler:
    network_mode: host
    build:
      network: host
    environment:
      DATABASE_URL: "postgresql://${POSTGRES_USER:-gaitlab}:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env (see .env.example)}@127.0.0.1:${GAITLAB_POSTGRES_PORT:-15432}/${POSTGRES_DB:-gaitlab}"
      REDIS_URL: "redis://127.0.0.1:${GAITLAB_REDIS_PORT:-16379}/0"

  worker:
    network_mode: host
    build:
      network: host
    environment:
      REDIS_URL: "redis://127.0.0.1:${GAITLAB_REDIS_PORT:-16379}/0"

  rq-dashboard:
    network_mode: host
    environment:
      RQ_DASHBOARD_REDIS_URL: "redis://127.0.0.1:${GAITLAB_REDIS_PORT:-16379}/0"
      RQ_DASHBOARD_BIND: 127.0.0.1
      RQ_DASHBOARD_PORT: "${GAITLAB_RQ_DASHBOARD_PORT:-9181}"
    healthcheck:
      test:
        - CMD
        - python3
        - -c
        - "import sys, urllib.request; urllib.request.urlopen(f'http://127.0.0.1:{sys.argv[1]}/', timeout=5)"
        - "${GAITLAB_RQ_DASHBOARD_PORT:-9181}"
