# The two README commands (CONTRACT.md): `make run` and `make test`.
# Each creates .venv when missing; the stamp makes a second call skip the
# install unless pyproject.toml changed.
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.installed-stamp
BIN    := $(VENV)/bin

.PHONY: run test bench clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

run: $(STAMP)
	$(BIN)/telehaptic run --map map1 --algorithm prf --delay-ms 200 --deadband relative:0.2

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/realtime_factor.py
	$(BIN)/python bench/acceptance_sim.py
	$(BIN)/python bench/thesis_grid.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
