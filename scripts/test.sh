#!/usr/bin/env bash
# Run the test suite headless and offline. Extra arguments go to pytest (e.g. -m slow, -k record).
set -uo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl HF_HUB_OFFLINE=1 PYTHONUNBUFFERED=1
if [ $# -eq 0 ]; then  # the whole suite starts with lint, format and import order
    .venv/bin/ruff check . && .venv/bin/ruff format --check . || { echo "error: ruff found problems (ruff check --fix . && ruff format .)" >&2; exit 1; }
fi
args=("$@")
[ ${#args[@]} -eq 0 ] && args=(-m "not slow")
.venv/bin/python -m pytest -q -ra "${args[@]}"
rc=$?
if [ $rc -eq 5 ]; then
    echo "error: pytest collected no tests; that is a failure of the suite, not a pass" >&2
    exit 1
fi
exit $rc
