# The two entry points of the README. Each makes its own virtual environment (.venv) on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test setup clean

$(BIN)/drillsim: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $@

setup: $(BIN)/drillsim

# Main job: build the FMUs, run the paper scenarios, write results, plots and the findings report to out/
run: setup
	$(BIN)/drillsim report --out out

# Tests
test: setup
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) out build
