# Two commands do all the set-up on a fresh machine with Python 3.11 and git:
#   make run    the main job
#   make test   lint, format check and the test suite
# While working, make quick: lint, format check and the tests not marked slow (those that start the
# command as a process or simulate for seconds).
# Both create .venv and install the package (editable) with its test extras.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test quick lint format clean

# Foxglove's own TypeScript reader and schemas check the logs in the suite (tests/test_foxglove_check.py),
# and Foxglove Studio 1.48 itself opens them (tests/test_foxglove_app.py), where Node.js is installed.
CHECK := tools/foxglove_check
APP := tools/foxglove_app
ifneq ($(shell command -v npm),)
NODE_DEPS := $(CHECK)/node_modules/.installed $(APP)/node_modules/.installed
endif

# The install compiles the kernels (hatch_build.py): a change to their C source installs again.
$(STAMP): pyproject.toml hatch_build.py sm_drake/kernels/_kernels.c
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,peers]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/sm-drake run --overwrite
	$(BIN)/sm-drake figures --overwrite logs/puma560_spray_painting.mcap

$(CHECK)/node_modules/.installed: $(CHECK)/package-lock.json
	cd $(CHECK) && npm ci --no-audit --no-fund --loglevel=error
	touch $@

$(APP)/node_modules/.installed: $(APP)/package-lock.json
	cd $(APP) && npm ci --no-audit --no-fund --loglevel=error
	touch $@

test: lint $(NODE_DEPS)
	$(BIN)/pytest

quick: lint
	$(BIN)/pytest -q -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache .ruff_cache $(CHECK)/node_modules $(APP)/node_modules
	rm -f sm_drake/kernels/_kernels*.so
