# The two README commands (docs/contract.md): `make run` and `make test`.
# Each creates .venv when missing; the stamp makes a second call skip the
# install unless pyproject.toml changed.
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.installed-stamp
BIN    := $(VENV)/bin

.PHONY: run test lint typecheck bench clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

run: $(STAMP)
	$(BIN)/telehaptic run --map map1 --algorithm prf --delay-ms 200 --deadband relative:0.2

test: lint $(STAMP)
	$(BIN)/python -m pytest -q

# ruff (lint and format) and mypy, on the whole tree (pyproject.toml configures them)
lint: $(STAMP) typecheck
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# mypy cannot follow setuptools' package-dir mapping: check a tree of links laid out
# as installed (telehaptic/{common,master,slave,netem}), made anew each time
TC := build/typecheck/telehaptic
typecheck: $(STAMP)
	@rm -rf build/typecheck && mkdir -p $(TC)
	@for f in telehaptic/*.py; do ln -s ../../../$$f $(TC)/; done
	@for d in common master slave netem; do ln -s ../../../$$d $(TC)/$$d; done
	$(BIN)/mypy $(TC) bench docs/screenshot_web_viewer.py

bench: $(STAMP)
	$(BIN)/python bench/realtime_factor.py
	$(BIN)/python bench/acceptance_sim.py
	$(BIN)/python bench/thesis_grid.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
