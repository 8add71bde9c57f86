#!/usr/bin/env bash
# Build times of tcopt as a package, from a fresh clone of this checkout's HEAD (the README's
# "Installing tcopt" and "Quick start" figures): `pip install .`, `pip install -e .` and
# `pip wheel .` each into a fresh virtual environment, then the README's `make test` and
# `make demo` (with --exit). pip's cache is used as it is (warm after the first install).
# Run: bash bench/install_times.sh [--no-make]
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d /tmp/tcopt-install-XXXXXX)
trap 'rm -rf "$work"' EXIT

timed() {  # timed NAME COMMAND...: prints NAME and the wall time, or the log's tail on failure
    local name=$1 start=$SECONDS
    shift
    if ! "$@" >"$work/log" 2>&1; then
        echo "$name: failed"; tail -30 "$work/log"; exit 1
    fi
    echo "$name: $((SECONDS - start)) s"
}

fresh() {  # a fresh clone and an empty venv
    rm -rf "$work/tcopt" "$work/venv"
    git clone -q "$src" "$work/tcopt"
    python3 -m venv "$work/venv"
}

fresh; timed "pip install ." "$work/venv/bin/pip" install -q "$work/tcopt"
fresh; timed "pip install -e ." "$work/venv/bin/pip" install -q -e "$work/tcopt"
fresh; timed "pip wheel --no-deps ." "$work/venv/bin/pip" wheel -q --no-deps -w "$work/wheel" \
    "$work/tcopt"
if [[ "${1:-}" != "--no-make" ]]; then
    fresh; timed "make test" make -C "$work/tcopt" test
    grep -E " passed| failed" "$work/log" | tail -1
    fresh; timed "make demo" make -C "$work/tcopt" demo DEMO_ARGS=--exit
fi
