# Two commands on a fresh machine: `make demo` and `make test`. Each bootstraps .venv itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# open62541's binding o6 has a venv of its own (examples/open62541/README.md): importing it
# ends the importing process after ten minutes, so it stays out of .venv.
O6_VENV  := .venv-o6
O6_STAMP := $(O6_VENV)/.installed

.PHONY: install o6 demo test lint typecheck layers unit clean bench-sdk bench-discovery bench-daemon bench-fleet bench-planner bench-neighbours node

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

o6: $(O6_STAMP)

$(O6_STAMP): examples/open62541/requirements.txt
	$(PYTHON) -m venv $(O6_VENV)
	$(O6_VENV)/bin/pip install --quiet -r examples/open62541/requirements.txt
	touch $(O6_STAMP)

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

test: lint typecheck layers o6 node
	$(BIN)/pytest -q

# The second OPC UA stack (node-opcua) and its discovery server, from their lock files, so
# that `make test` on a fresh clone runs the cross-stack tests too (.ci/run installs Node.js).
NODE_DIRS := examples/node_opcua tests/discovery_server
node:
	@if command -v npm >/dev/null; then \
	  for d in $(NODE_DIRS); do \
	    if [ ! $$d/node_modules/.installed -nt $$d/package-lock.json ]; then \
	      npm ci --prefix $$d --no-audit --no-fund --loglevel=error && touch $$d/node_modules/.installed || exit 1; \
	    fi; \
	  done; \
	else echo "npm not found: the node-opcua tests skip"; fi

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
	rm -rf $(VENV) $(O6_VENV) .mypy_cache .ruff_cache .pytest_cache
