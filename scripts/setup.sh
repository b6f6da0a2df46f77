#!/usr/bin/env bash
# Create .venv and install maritime-jax with its test extras (idempotent; needs python3 >= 3.11 and pip).
# uv (from PyPI, into .venv) resolves and installs the same packages as pip in a fraction of the time;
# where it cannot be had, pip does the install.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=.venv/.maritime-jax-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  if .venv/bin/python -m pip install -q uv 2>/dev/null \
      && .venv/bin/python -m uv pip install -q --python .venv/bin/python -e ".[test]"; then
    :
  else
    echo "setup: uv unavailable or failed; installing with pip" >&2
    .venv/bin/python -m pip install -q -e ".[test]"
  fi
  touch "$stamp"
fi
