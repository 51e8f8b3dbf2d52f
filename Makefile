# The two commands of the README: `make run` sets up and runs the demo experiment,
# `make test` sets up and runs the test suite.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: setup run test test-fast bench reproduce lint clean chromium servers

setup: $(VENV)/.installed node_modules/.package-lock.json

$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -c constraints.txt -e '.[dev]'
	touch $@

# The dashboard's chart library (uPlot), served by the API from node_modules; without npm
# the dashboard still works, without its charts.
node_modules/.package-lock.json: package.json package-lock.json
	@if command -v npm >/dev/null; then npm ci --no-audit --no-fund; \
	else echo "npm not found: the dashboard will run without its charts"; fi

# The dashboard tests drive Debian's chromium (Playwright's own browser download is not used).
chromium:
	@command -v chromium >/dev/null || (apt-get update && apt-get install -y chromium)

# Where no Redis or PostgreSQL answers (and GAITLAB_TEST_REDIS_URL, GAITLAB_TEST_POSTGRES_URL
# name none), the tests start throwaway ones of their own (tests/servers.py) from Debian's
# redis-server and postgresql, installed here when missing.
POSTGRES_INITDB ?= /usr/lib/postgresql/*/bin/initdb
servers:
	@missing=""; \
	command -v redis-server >/dev/null || missing=" redis-server"; \
	ls $(POSTGRES_INITDB) >/dev/null 2>&1 || missing="$$missing postgresql"; \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then \
	  echo "servers: not installing$$missing (needs root and apt-get): the tests will fail" \
	    "where no server answers and GAITLAB_TEST_REDIS_URL/GAITLAB_TEST_POSTGRES_URL are unset"; \
	  exit 0; \
	fi; \
	echo "servers: installing Debian's$$missing, for the tests' throwaway servers"; \
	if apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing; \
	then echo "servers: installed$$missing"; \
	else echo "servers: could not install$$missing (see apt-get above): the tests will fail" \
	  "where no server answers and GAITLAB_TEST_REDIS_URL/GAITLAB_TEST_POSTGRES_URL are unset"; \
	fi

run: setup
	$(BIN)/gaitlab run demo

# The 25 slowest tests are listed at the end: what to look at when the suite grows slow.
test: setup chromium servers
	$(BIN)/pytest -q --durations=25

# The inner loop: everything but whole runs, fleets, browsers and deployments.
test-fast: setup servers
	$(BIN)/pytest -q -m "not slow"

bench: setup
	$(BIN)/python bench/sim.py
	$(BIN)/python bench/evolution.py
	$(BIN)/python bench/fleet.py

# The thesis reproduction behind docs/results/README.md (estimated 8.8 h on 2 cores in ten
# parts, `--part NAME` runs one; `gaitlab reproduce --estimate` prices them); after a
# crash, `make reproduce RESUME=--resume` keeps what was done.
reproduce: setup
	$(BIN)/gaitlab reproduce --scale small --out docs/results --seeds 5 $(RESUME)

lint: setup
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) var node_modules
