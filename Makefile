# The two commands of the README: `make demo` and `make test`. Both build .venv from nothing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= osmesa

.PHONY: demo test lint native system-deps clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

# The compiled rollout loop (core/native/rollout.cpp, ~3 min the first time; then only when the
# source changed).
native: $(STAMP)
	$(BIN)/python -m core.native.build

# Offscreen rendering (libosmesa6) and the browser of the dashboard tests (chromium).
system-deps:
	@if ! command -v chromium >/dev/null || ! ldconfig -p | grep -q libOSMesa; then \
		apt-get update -qq && apt-get install -y -qq chromium libosmesa6 >/dev/null; fi

demo: native
	$(BIN)/tcopt demo

test: native system-deps
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .pytest_cache core/native/_rollout*.so
