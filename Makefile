# The README's two commands: `make demo` and `make test`. Both build .venv from this
# repo's own files the first time (and again whenever pyproject.toml changes).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench clean

# [dev] pulls in every extra ([vr], [cluster], [plots]) plus the test tools, so both commands
# below have all they need; `pip install .` alone gives the base package (README, "Install").
$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

# --- the 3-D view's bundle (swarmgcs view; web/, docs/web.md): npm ci && npm run build -------
# built into gcs/web/static (package data of gcs.web), rebuilt when web/'s sources change;
# without npm the script says so and the server still runs
WEB_STAMP := gcs/web/static/.stamp
$(WEB_STAMP): web/package.json web/package-lock.json web/build.mjs $(wildcard web/src/*)
	@bash scripts/build-web.sh
# ----------------------------------------------------------------------------------------------

demo: $(STAMP) $(WEB_STAMP)
	$(BIN)/swarmgcs demo

# two pytest workers, a test file each at a time (a file's module fixtures stay in one process);
# the port blocks and PX4's own ports are held by file locks across processes (tests/conftest.py).
# Most of the suite waits on vehicles and lockstep clocks rather than the CPU: on 2 cores with a
# CPU hog on one, 14 min in one process, 8-9 min in two (docs/reliability.md, "The suite"; three
# workers were faster and failed tests that two pass).
# The files with slow tests go first (tests/conftest.py; --no-loadscope-reorder keeps that order).
# PYTEST_WORKERS=0 runs it in one process.
PYTEST_WORKERS ?= 2
test: $(STAMP) $(WEB_STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile --no-loadscope-reorder --durations=25 $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/swarmgcs bench all

clean:
	rm -rf $(VENV) runs build dist *.egg-info gcs/web/static gcs/web/static.part web/node_modules
