# The README's two commands: `make run` (the main job) and `make test` (the suite).
# Both create the virtual environment .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test test-standalone bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The paper's experiment (preset paper, 100 x 53, seed 0) into runs/paper; run again, it resumes
# an interrupted run or says the run is finished.
run: $(STAMP)
	@if [ -f runs/paper/config.toml ]; then $(BIN)/brachiate evolve --resume runs/paper; \
	else $(BIN)/brachiate evolve --preset paper --out runs/paper; fi

# The report's browser test needs Debian's chromium (Playwright drives it; no browser download).
CHROMIUM := /usr/bin/chromium

test: $(STAMP) $(CHROMIUM)
	$(BIN)/python -m pytest -q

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

bench: $(STAMP)
	$(BIN)/python -m benchmarks

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
