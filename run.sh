#!/usr/bin/env bash
# Main job: set up on first use, then a quick paper reproduction into runs/quick (report.md, plots).
# Extra arguments go to `maritime-jax reproduce` (e.g. `bash run.sh --out runs/full --full`).
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup.sh
if [ "$#" -eq 0 ]; then
  set -- --quick --out runs/quick --overwrite
fi
exec .venv/bin/maritime-jax reproduce "$@"
