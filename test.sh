#!/usr/bin/env bash
# Tests: set up on first use, then the whole suite (extra arguments go to pytest; `-n 0` runs it in one process).
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup.sh
# One worker per core; a file's tests stay on one worker, so its module fixtures are built once;
# files go out dearest first (tests/conftest.py).
exec .venv/bin/python -m pytest -q -n auto --dist loadfile --no-loadscope-reorder "$@"
