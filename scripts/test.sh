#!/usr/bin/env bash
# Run the test suite headless and offline: lint, format and import order, then every test, the slow
# end-to-end ones last. --fast: the tests not marked slow only (the edit loop). Other arguments go to pytest
# instead (e.g. -m slow, -k record).
set -uo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl HF_HUB_OFFLINE=1 PYTHONUNBUFFERED=1
args=("$@")
if [ $# -eq 0 ] || [ "$*" = "--fast" ]; then
    .venv/bin/ruff check . && .venv/bin/ruff format --check . || { echo "error: ruff found problems (ruff check --fix . && ruff format .)" >&2; exit 1; }
    if [ "$*" = "--fast" ]; then args=(-m "not slow"); else args=(--durations=10); fi
fi
.venv/bin/python -m pytest -q -ra "${args[@]}"
rc=$?
if [ $rc -eq 5 ]; then
    echo "error: pytest collected no tests; that is a failure of the suite, not a pass" >&2
    exit 1
fi
exit $rc
