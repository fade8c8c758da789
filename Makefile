# The README's two commands: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test lint bench clean

# --no-compile: Python compiles what it imports, not every module of every package (torch's
# thousands), which is most of an install's time.
PIP := $(BIN)/python -m pip install -q --no-compile

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(PIP) -e .
	touch $@

# One resolve for the package and its test extras (the demo's install is a part of it).
$(VENV)/.installed-test: $(BIN)/python pyproject.toml
	$(PIP) -e '.[test,baselines]'
	touch $(VENV)/.installed $@

demo: $(VENV)/.installed
	$(BIN)/armrl demo --out runs/demo
	$(BIN)/armrl reproduce --quick --out report

test: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks scripts examples
	$(BIN)/python -m pytest -q -n auto --dist worksteal
	JAX_ENABLE_X64=1 $(BIN)/python -m pytest -q -n auto --dist worksteal -m 'precision and not slow'

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks scripts examples
	$(BIN)/ruff format --check src tests benchmarks

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/bench_simulator.py
	$(BIN)/python benchmarks/bench_srv.py

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
