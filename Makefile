# quadstep: `make demo` and `make test` set up .venv when missing, then run.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test setup diagram check-system clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

setup: $(STAMP)

# System packages that some features need; each feature also says what is missing.
check-system:
	@command -v dot >/dev/null || echo "note: Graphviz 'dot' not found: diagrams are written as DOT only (apt-get install graphviz)"
	@ldconfig -p 2>/dev/null | grep -q libEGL.so.1 || echo "note: libEGL not found: the depth camera needs Debian's libegl1 and libegl-mesa0"

demo: $(STAMP) check-system
	@mkdir -p out
	@echo "quadstep demo: scenario_1 (two gaps), the A* planner at horizon 5 on the depth camera's map"
	$(BIN)/quadstep simulate --scenario scenario_1 --planner astar --horizon 5 --map camera --html out/demo.html --json out/demo.json
	@echo "replay: out/demo.html (open it in a browser; it needs no network)"

test: $(STAMP) check-system
	$(BIN)/python -m pytest -q

diagram: $(STAMP)
	$(BIN)/quadstep diagram --out diagrams

clean:
	rm -rf $(VENV) build src/*.egg-info
