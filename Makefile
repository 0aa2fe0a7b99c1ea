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

# Main job: build the FMUs, run the paper scenario through the co-simulation master (CSV, MAT, JSON, PNG in
# out/), then the findings study (out/report/report.md with the paper-vs-ours table and the figures)
run: setup
	$(BIN)/drillsim build
	$(BIN)/drillsim run bit_torque_15s --out out
	$(BIN)/drillsim run bit_torque_accelerating --out out
	$(BIN)/drillsim report --out out/report

# Tests
test: setup
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) out build
