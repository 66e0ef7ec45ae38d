# Two entry points for a new machine: `make demo` (the main job) and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
EXAMPLE := examples/levy_walk
SERVER_EXAMPLE := examples/sector_server
TESTS := tests $(EXAMPLE)/tests $(SERVER_EXAMPLE)/tests

.PHONY: setup test check demo bench lint clean

setup: $(STAMP)

# Re-install only when the project's metadata changes, so `make setup` is quick when done.
# The example controller and server plugins are installed too: the tests run them in every harness.
$(STAMP): pyproject.toml $(EXAMPLE)/pyproject.toml $(SERVER_EXAMPLE)/pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	$(BIN)/python -m pip install -q --no-deps -e $(EXAMPLE)
	$(BIN)/python -m pip install -q --no-deps -e $(SERVER_EXAMPLE)
	touch $(STAMP)

# Two pytest workers: most of the distributed tests wait on a clock or a socket, so two
# side by side nearly fill the two cores (three were no faster, and took more CPU time:
# README); tests that share network namespaces run in one worker (their xdist_group).
# The budget: under ten minutes of pytest here (README).
test: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -n 2 --dist loadgroup $(TESTS)

# the fast subset (no processes, no long trials): under a minute; its tests keep a core
# busy each, so two workers
check: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -n 2 -m "not distributed and not slow" $(TESTS)

demo: setup
	$(BIN)/forage demo

bench: setup
	$(BIN)/python bench/speed_inprocess.py

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
