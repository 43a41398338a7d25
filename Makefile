# hmpc: `make run` runs the default scenario, `make test` runs ruff, mypy and pytest.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TSTAMP := $(VENV)/.installed-test

.PHONY: run test test-fast lint bench docs clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	touch $@

$(TSTAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $@ $(STAMP)

run: $(STAMP)
	$(BIN)/hmpc run $(ARGS)

# PYTHONDONTWRITEBYTECODE cleared for pytest: where the environment sets it, every run (and
# every worker and subprocess) would recompile hmpc and the tests and re-rewrite the test
# modules and pytest plugins; the caches go to __pycache__ (ignored by git).
test: $(TSTAMP)
	$(BIN)/ruff check src tests benchmarks examples docs_hooks.py
	$(BIN)/mypy
	PYTHONDONTWRITEBYTECODE= $(BIN)/pytest -n auto --dist loadfile

test-fast: $(TSTAMP)
	PYTHONDONTWRITEBYTECODE= $(BIN)/pytest -m "not slow" -x -n auto --dist loadfile

docs: $(TSTAMP)
	$(BIN)/mkdocs build --strict -d site

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_targets.py --json benchmarks/results-targets.json

clean:
	rm -rf $(VENV) runs site .pytest_cache .mypy_cache .ruff_cache
