# The README's two commands: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test lint bench clean

# --no-compile: Python compiles what it imports, not every module of every package (torch's
# thousands), which is most of an install's time.
PIP := $(BIN)/python -m pip install -q --no-compile
# ... and caches what it compiled, for the next process: a PYTHONDONTWRITEBYTECODE in the caller's
# environment would have every test worker and subprocess compile jax's, torch's and Optuna's
# sources again (importing the test stack: 12.6 s of CPU without the cache, 6.6 s with it).
unexport PYTHONDONTWRITEBYTECODE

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

# The float64 pass runs beside the float32 one, in one process of its own: it uses the core time
# the float32 workers leave idle (waiting on subprocesses, servers, a browser, the last tests).
# Its output follows the float32 pass's; either failing fails the target.
FLOAT64_LOG := .pytest_cache/float64.log

test: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks scripts examples
	@mkdir -p .pytest_cache
	@JAX_ENABLE_X64=1 $(BIN)/python -m pytest -q -p no:xdist -p no:cacheprovider \
		-m 'precision and not slow' > $(FLOAT64_LOG) 2>&1 & float64=$$!; \
	echo "pytest float32 (all tests), float64 (precision tests) beside it"; \
	$(BIN)/python -m pytest -q -n auto --dist worksteal; float32=$$?; \
	wait $$float64; float64=$$?; \
	echo "float64 pass (JAX_ENABLE_X64=1, -m 'precision and not slow'):"; cat $(FLOAT64_LOG); \
	test $$float32 -eq 0 && test $$float64 -eq 0

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks scripts examples
	$(BIN)/ruff format --check src tests benchmarks

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/bench_simulator.py
	$(BIN)/python benchmarks/bench_srv.py

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
