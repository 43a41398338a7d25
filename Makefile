# hmpc: `make run` runs the default scenario, `make test` runs ruff, mypy and pytest.
# Both install from the lock (requirements/*.txt, exact versions with hashes); `make lock`
# regenerates it, `make upgrade` moves it to the newest releases the ranges in pyproject.toml
# admit, `make test-latest` runs the whole of `make test` in a fresh venv of those releases.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TSTAMP := $(VENV)/.installed-test
LOCK_RUN := requirements/run.txt
LOCK_DEV := requirements/dev.txt
LATEST := .venv-latest
TOOLS  := .venv-tools
# The locking tool is pinned too, so that `make lock` resolves the same way in a year.
UV_VERSION := 0.13.15
# One universal lock for every platform and CPython >= 3.11 (markers where versions fork);
# "fewest" keeps one version of a package across the Pythons where one fits them all, so
# CPython 3.11, 3.12 and 3.13 get the same numpy and scipy.
UV_COMPILE = $(TOOLS)/bin/uv pip compile -q --universal --fork-strategy fewest \
	--python-version 3.11 --generate-hashes \
	--custom-compile-command "make lock" $(LOCK_ARGS)
PIP := -m pip --disable-pip-version-check
CHECK_TARGETS := src tests benchmarks examples requirements docs_hooks.py

.PHONY: run test test-fast test-latest check lint lock upgrade bench docs clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# Install the lock file $(1): its pip and setuptools first, then hmpc itself built with
# that setuptools (no build isolation: nothing unpinned is downloaded) and without
# dependencies, then check every locked version.
define install_locked
	$(BIN)/python $(PIP) install -q --require-hashes -r $(1)
	$(BIN)/python $(PIP) install -q --no-deps --no-build-isolation -e .
	$(BIN)/python requirements/check_lock.py $(1)
endef

# After the install, `hmpc warm` compiles the compiled backend's kernels into numba's cache
# (about half a minute, once), so that the first `make run` is not the slow one.  `make test`
# warms in `check`, beside ruff and mypy.
$(STAMP): $(LOCK_RUN) pyproject.toml | $(BIN)/python
	$(call install_locked,$(LOCK_RUN))
	$(BIN)/hmpc warm
	touch $@

$(TSTAMP): $(LOCK_DEV) pyproject.toml | $(BIN)/python
	$(call install_locked,$(LOCK_DEV))
	touch $@ $(STAMP)

run: $(STAMP)
	$(BIN)/hmpc run $(ARGS)

test: $(TSTAMP)
	@$(MAKE) --no-print-directory check VENV=$(VENV)

# ruff, mypy and pytest with the tools of $(VENV), whatever installed them.
# PYTHONDONTWRITEBYTECODE cleared for pytest: where the environment sets it, every run (and
# every worker and subprocess) would recompile hmpc and the tests and re-rewrite the test
# modules and pytest plugins; the caches go to __pycache__ (ignored by git).
# `hmpc warm` compiles the kernels into numba's cache on a second core while ruff, mypy and
# lint-imports run (they use one), so that pytest's workers load them instead of each
# compiling them at once; a failing warm-up fails the check.
check:
	$(BIN)/hmpc warm --quiet & warm=$$!; \
	$(BIN)/ruff check $(CHECK_TARGETS) && $(BIN)/mypy && $(BIN)/lint-imports --no-cache; \
	rc=$$?; wait $$warm || exit 1; exit $$rc
	PYTHONDONTWRITEBYTECODE= $(BIN)/pytest -n auto --dist loadfile

test-fast: $(TSTAMP)
	PYTHONDONTWRITEBYTECODE= $(BIN)/pytest -m "not slow" -x -n auto --dist loadfile

# Not part of .ci/run: the newest releases the ranges allow, in a venv of their own, then the
# whole of `make test`; first it prints where they differ from the lock.
test-latest:
	rm -rf $(LATEST)
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/python $(PIP) install -q --upgrade pip
	$(LATEST)/bin/python $(PIP) install -q --upgrade -e '.[test,docs,pandas,env,bench]'
	$(LATEST)/bin/python requirements/check_lock.py $(LOCK_DEV) --report
	@$(MAKE) --no-print-directory check VENV=$(LATEST)

$(TOOLS)/bin/uv:
	$(PYTHON) -m venv $(TOOLS)
	$(TOOLS)/bin/python $(PIP) install -q uv==$(UV_VERSION)

# The development lock first (every extra but bench), then the run lock constrained to it,
# so that both give each package the same version.  Existing pins are kept where they still
# satisfy pyproject.toml; `make upgrade` (or LOCK_ARGS="--upgrade-package numpy") moves them.
lock: | $(TOOLS)/bin/uv
	$(UV_COMPILE) pyproject.toml requirements/build.in --extra test --extra docs \
		--extra pandas --extra env --extra bench -o $(LOCK_DEV)
	$(UV_COMPILE) pyproject.toml requirements/build.in -c $(LOCK_DEV) -o $(LOCK_RUN)

upgrade:
	@$(MAKE) --no-print-directory lock LOCK_ARGS=--upgrade

docs: $(TSTAMP)
	$(BIN)/mkdocs build --strict -d site

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_targets.py --json benchmarks/results-targets.json

clean:
	rm -rf $(VENV) $(LATEST) $(TOOLS) runs site .pytest_cache .mypy_cache .ruff_cache
