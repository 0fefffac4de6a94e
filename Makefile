# Two commands on a fresh machine: `make demo` and `make test`. Each bootstraps .venv itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install demo test lint typecheck layers unit clean bench-sdk bench-discovery bench-daemon bench-fleet bench-planner bench-neighbours

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

demo: install
	$(BIN)/wired demo

lint: install
	$(BIN)/ruff check wired tests examples bench
	$(BIN)/ruff format --check wired tests examples bench

typecheck: install
	$(BIN)/mypy wired

layers: install
	$(BIN)/lint-imports

unit: install
	$(BIN)/pytest tests/unit -q

test: lint typecheck layers
	$(BIN)/pytest -q

bench-sdk: install
	PYTHONPATH=. $(BIN)/python bench/sdk.py

bench-discovery: install
	PYTHONPATH=. $(BIN)/python bench/discovery.py

bench-daemon: install
	PYTHONPATH=. $(BIN)/python bench/daemon.py

bench-fleet: install
	PYTHONPATH=. $(BIN)/python bench/fleet.py

bench-planner: install
	PYTHONPATH=. $(BIN)/python bench/planner.py

bench-neighbours: install
	PYTHONPATH=. $(BIN)/python bench/neighbours.py

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache
