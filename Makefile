# The README's commands: `make run` (the main job), `make test` (the suite) and `make check` (its quick tier).
# Each creates the virtual environment .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RUN_STAMP := $(VENV)/.installed-run
BENCH_STAMP := $(VENV)/.installed-bench

.PHONY: install run test check lint test-standalone bench clean

install: $(STAMP)

# What the tests need: the package with its test extras (Dask, the study's statistics, MuJoCo, ruff, …).
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP) $(RUN_STAMP)

# What the main job needs, and no more (no Dask, no MuJoCo, no test tools).
$(RUN_STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e .
	touch $(RUN_STAMP)

# The paper's experiment (preset paper, 100 x 53, seed 0) into runs/paper; run again, it resumes
# an interrupted run or says the run is finished.
run: $(RUN_STAMP)
	@if [ -f runs/paper/config.toml ]; then $(BIN)/brachiate evolve --resume runs/paper; \
	else $(BIN)/brachiate evolve --preset paper --out runs/paper; fi

# The report's browser test needs Debian's chromium (Playwright drives it; no browser download).
CHROMIUM := /usr/bin/chromium

# The tests on every core (pytest-xdist): tests/conftest.py fills numba's cache before the workers start, starts
# the longest tests first and keeps each file whose module fixtures are long to make on one worker. The 25 slowest
# are listed at the end, so that every run (CI's too) says where the time goes.
WORKERS ?= auto
PARALLEL := -n $(WORKERS) --dist loadgroup

test: lint $(CHROMIUM)
	$(BIN)/python -m pytest -q --durations=25 $(PARALLEL)

# The quick tier, for every change: lint, then the tests marked quick (seconds each, every module of the package:
# tests/conftest.py QUICK).
check: lint
	$(BIN)/python -m pytest -q -m quick $(PARALLEL)

# pyflakes, pycodestyle, isort, bugbear, pyupgrade (pyproject.toml, [tool.ruff]); `make test` runs it first.
lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks studies tools

# The reference-case and standalone tests in a fresh clone (committed files only) in an empty
# temporary folder, with this venv's packages: the project must need nothing beside it.
test-standalone: $(STAMP)
	@tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && git clone -q . "$$tmp/brachiate" && \
	cd "$$tmp/brachiate" && export PYTHONPATH="$$tmp/brachiate/src" && \
	"$(CURDIR)/$(BIN)/python" -c 'import sys, brachiate as b; f = b.__file__; \
	  sys.exit(None if f.startswith(sys.argv[1]) else "test-standalone: brachiate imported from " + f)' "$$PYTHONPATH" && \
	"$(CURDIR)/$(BIN)/python" -m pytest -q -x -p no:cacheprovider tests/test_standalone.py tests/test_reference_cases.py

$(CHROMIUM):
	@echo "make test: installing Debian's chromium for the report's browser test"
	@(apt-get install -y -q chromium >/dev/null 2>&1 || (apt-get update -q >/dev/null 2>&1 && \
	  apt-get install -y -q chromium >/dev/null 2>&1)) || \
	  { echo "make test: cannot install chromium (apt-get install chromium failed: not root, or no Debian \
	registry); the report's browser test needs /usr/bin/chromium" >&2; exit 1; }

# What the benchmarks need beside the test extras (comocma, for benchmarks/cma_choice.py): the bench extra.
$(BENCH_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	touch $(BENCH_STAMP)

bench: $(BENCH_STAMP)
	$(BIN)/python -m benchmarks

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
