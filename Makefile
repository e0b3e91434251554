# The two README commands (docs/contract.md): `make run` and `make test`.
# Each creates .venv when missing; the stamp makes a second call skip the
# install unless pyproject.toml, the lock or the compiled perception's source changed.
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.installed-stamp
BIN    := $(VENV)/bin
LOCK   := config/lock

.PHONY: run test check lint typecheck figures figures-long clean lock

# The dependencies come from the lock, hash-checked (docs/install.md); the package
# itself is installed editable on top, without touching them. A .venv whose making
# failed halfway (no pip in it: python3-venv missing) is made again, not used.
$(STAMP): pyproject.toml $(LOCK)/test.txt $(wildcard slave/_perception.pyx)
	@$(BIN)/python -m pip --version >/dev/null 2>&1 || { rm -rf $(VENV); $(PYTHON) -m venv $(VENV) >/dev/null 2>&1 \
	  && $(BIN)/python -m pip --version >/dev/null 2>&1; } || { rm -rf $(VENV); \
	  echo "make: '$(PYTHON) -m venv' cannot make a virtual environment with pip; on Debian or Ubuntu: apt install python3-venv" >&2; exit 2; }
	@echo "make: installing telehaptic and its locked dependencies into $(VENV) (about a minute the first time)"
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --require-hashes -r $(LOCK)/test.txt
	@# setuptools' notice on every editable install of a package whose folder is in the
	@# working directory (ours is: the fixed layout) is the one warning silenced, by its text
	PYTHONWARNINGS="ignore:Editable installation" $(BIN)/python -m pip install --quiet --no-deps -e .
	@# our own modules' bytecode, as pip writes it for an installed package: where
	@# PYTHONDONTWRITEBYTECODE is set each process compiled them anew (0.13 s of a `sim` start)
	$(BIN)/python -m compileall -q -j 0 telehaptic common master slave netem
	@touch $(STAMP)

# pip-tools in a throwaway venv: the two locks, made anew from pyproject.toml (runtime
# constrained to what the test lock picked, so that both name the same versions)
lock:
	rm -rf build/locktools && $(PYTHON) -m venv build/locktools && build/locktools/bin/pip install --quiet pip-tools
	cd $(LOCK) && CUSTOM_COMPILE_COMMAND="make lock" ../../build/locktools/bin/pip-compile -q --generate-hashes --allow-unsafe --strip-extras --no-emit-index-url \
	  --no-emit-find-links --extra test -o test.txt ../../pyproject.toml
	cd $(LOCK) && CUSTOM_COMPILE_COMMAND="make lock" ../../build/locktools/bin/pip-compile -q --generate-hashes --allow-unsafe --strip-extras --no-emit-index-url \
	  --no-emit-find-links -c test.txt -o runtime.txt ../../pyproject.toml

run: $(STAMP)
	$(BIN)/telehaptic run --map map1 --algorithm prf --delay-ms 200 --deadband relative:0.2

# Six workers on two cores: most of the suite waits on real-time sessions, not the CPU
# (pytest-xdist; a module whose tests share a session runs on one, its xdist_group)
TEST_WORKERS ?= 6
test: lint $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

# The inner loop (about 20 s here): lint, types and the unit tests of the pure layers and
# of the figures' staleness. `make test` stays the whole suite.
UNIT := tests/common tests/master tests/slave tests/netem tests/bench tests/app/test_layering.py
check: lint $(STAMP)
	$(BIN)/python -m pytest -q -n 2 $(UNIT)

# ruff (lint and format) and mypy, on the whole tree (pyproject.toml configures them)
lint: $(STAMP) typecheck
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# mypy cannot follow setuptools' package-dir mapping: check a tree of links laid out
# as installed (telehaptic/{common,master,slave,netem}), made anew each time
TC := build/typecheck/telehaptic
typecheck: $(STAMP)
	@rm -rf build/typecheck && mkdir -p $(TC)
	@for f in telehaptic/*; do ln -s ../../../$$f $(TC)/; done
	@for d in common master slave netem; do ln -s ../../../$$d $(TC)/$$d; done
	$(BIN)/mypy $(TC) bench docs/screenshot_web_viewer.py

# BENCHMARKS.md, README's and docs/' figures made anew (bench/regen.py): the simulated
# sessions' tables, then the distributed sessions, the thesis's grids and the suite's time
figures: $(STAMP)
	$(BIN)/python -m bench.regen --quick

figures-long: $(STAMP)
	$(BIN)/python -m bench.regen --long

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
