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
	@echo "quadstep demo: the closed-loop planner is not built yet; running the most complete job that exists:"
	@echo "  the robot standing on scenario_1 under joint PD, exported as a Meshcat replay."
	@mkdir -p out
	$(BIN)/quadstep stand --scenario scenario_1 --duration 3 --html out/demo.html

test: $(STAMP) check-system
	$(BIN)/python -m pytest -q

diagram: $(STAMP)
	$(BIN)/quadstep diagram --out diagrams

clean:
	rm -rf $(VENV) build src/*.egg-info
