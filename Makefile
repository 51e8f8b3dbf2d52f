# The two commands of the README: `make run` sets up and runs the demo experiment,
# `make test` sets up and runs the test suite.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: setup run test bench lint clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -c constraints.txt -e '.[dev]'
	touch $@

run: setup
	$(BIN)/gaitlab run demo

test: setup
	$(BIN)/pytest -q

bench: setup
	$(BIN)/python bench/sim.py
	$(BIN)/python bench/evolution.py

lint: setup
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) var
