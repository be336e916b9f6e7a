# Two entry points for a fresh clone (see README): `make demo` and `make test`.
# Both create .venv with Python 3.11, install the package with everything it needs and
# compile its kernels into numba's cache and `estimate`'s ahead of time (`powertrain-sim
# warmup`: the one wait of a fresh machine, here and not in the middle of the first
# estimate or live stream). compileall writes the package's bytecode: an editable install
# leaves that to the first import, which never writes it where PYTHONDONTWRITEBYTECODE is
# set (as on this machine), and compiling ~70 modules costs every command ~0.1 s.
# The suite runs in 4 processes (pytest-xdist: most tests wait on DDS or on subprocesses),
# each test file in one of them (its module fixtures computed once): on fresh clones of
# this 2-core machine, `.ci/run` (install and warm-up included) took 5 min 25 s to 8 min
# 33 s and pytest 3 min 57 s to 5 min 45 s (six runs, 2026-12-24 13:36-15:01 UTC; the
# machine's speed moved by ~25 % between those hours).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[ros,plot,foxglove,test,io,fleet]"
	$(BIN)/python -m compileall -q src/powertrain_sim
	$(BIN)/powertrain-sim warmup
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/powertrain-sim demo

test: $(STAMP)
	$(BIN)/ruff check src tests
	$(BIN)/mypy
	$(BIN)/python -m pytest -q --durations=15 -n 4 --dist loadfile

bench: $(STAMP)
	$(BIN)/powertrain-sim bench stepper --json

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache
