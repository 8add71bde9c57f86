# The two commands of the README: `make demo` and `make test`. Both build .venv from nothing.
# Installing tcopt (`pip install -e '.[dev]'`) is the package build, which compiles the rollout
# loop (core/native, CMakeLists.txt; ~3 min): it runs again when its sources change.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= osmesa

.PHONY: demo test lint system-deps clean

$(STAMP): pyproject.toml CMakeLists.txt core/native/rollout.cpp
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	@echo "make: installing tcopt into $(VENV) (compiles the rollout loop: ~3 min)"
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

# Offscreen rendering (libosmesa6) and the browser of the dashboard tests (chromium).
system-deps:
	@if ! command -v chromium >/dev/null || ! ldconfig -p | grep -q libOSMesa; then \
		apt-get update -qq && apt-get install -y -qq chromium libosmesa6 >/dev/null; fi

# DEMO_ARGS=--exit stops the stack when the sweep ends (scripts); without it, Ctrl-C does.
demo: $(STAMP)
	$(BIN)/tcopt demo $(DEMO_ARGS)

test: $(STAMP) system-deps
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .pytest_cache
