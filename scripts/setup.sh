#!/usr/bin/env bash
# Create .venv with Python >= 3.12 and install epg-lerobot into it (idempotent: a second run is quick).
set -euo pipefail
cd "$(dirname "$0")/.."

find_python() {
    local candidates=()
    if command -v pyenv >/dev/null 2>&1; then
        candidates+=("$(pyenv root)"/versions/3.12*/bin/python3.12 "$(pyenv root)"/versions/3.13*/bin/python3)
    fi
    candidates+=("$HOME"/.pyenv/versions/3.12*/bin/python3.12 python3.12 python3.13 python3)
    for py in "${candidates[@]}"; do
        if command -v "$py" >/dev/null 2>&1 && "$py" -c 'import sys; sys.exit(sys.version_info < (3, 12))' 2>/dev/null; then
            echo "$py"; return 0
        fi
    done
    echo "error: epg-lerobot needs Python >= 3.12 (found none via pyenv or PATH); install one, e.g. 'pyenv install 3.12'" >&2
    return 1
}

if [ ! -x .venv/bin/python ]; then
    py=$(find_python)
    echo "setup: creating .venv with $py ($("$py" --version))"
    "$py" -m venv .venv
fi
if ! .venv/bin/python -c 'import epg_lerobot, pytest' >/dev/null 2>&1 || [ pyproject.toml -nt .venv/.installed ] || [ constraints.txt -nt .venv/.installed ]; then
    free_gb=$(df -Pk .venv | awk 'NR == 2 { print int($4 / 1048576) }')
    if [ "$free_gb" -lt 10 ]; then
        echo "warning: ${free_gb} GB free where .venv lies; the first install needs about 10 GB (torch's CUDA build, its wheels and what they unpack to)" >&2
    fi
    echo "setup: installing epg-lerobot and its dependencies into .venv (first time: a few minutes, ~6 GB)"
    # no pip cache: a cached copy of torch's wheels would need another ~3 GB at the peak of a first install
    .venv/bin/pip install --quiet --no-cache-dir --upgrade pip
    .venv/bin/pip install --quiet --no-cache-dir -c constraints.txt -e ".[test]" -e plugins/lerobot_policy_epg_gaussian
    touch .venv/.installed
fi
echo "setup: ready ($(.venv/bin/python --version), $(.venv/bin/pip --version | cut -d' ' -f1-2))"
