#!/usr/bin/env bash
# `fast` against `default` back to back (docs/performance.md, "Fast-track"): per round `paper`,
# `default` and `fast` here, and, given a checkout of another commit as BASE, `paper` and `default`
# there; then `bench sim` on each side. One line per run: side, preset, round, time, load average
# and the run's summary.json fields. Warm the compile cache with one round first.
#
#   bash benchmarks/fast_track_timing.sh OUT [ROUNDS [BASE]]
set -euo pipefail
OUT=${1:?usage: bash benchmarks/fast_track_timing.sh OUT [ROUNDS [BASE]]}
ROUNDS=${2:-3}
BASE=${3:-}
HERE=$(cd "$(dirname "$0")/.." && pwd)
PY=${PYTHON:-$HERE/.venv/bin/python}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)

run() {  # side dir preset round
  local side=$1 dir=$2 p=$3 i=$4 out="$OUT/$1_$3_$4"
  rm -rf "$out"
  (cd "$dir" && "$PY" -m maritime_jax train --preset "$p" --out "$out" --quiet --no-tensorboard > /dev/null)
  "$PY" - "$out" "$side" "$p" "$i" <<'PY'
import json, sys, time
out, side, preset, i = sys.argv[1:]
s = json.load(open(f"{out}/summary.json"))
keys = ("wall_s", "compile_s", "run_s", "episodes", "env_steps", "updates", "success_rate_last_500",
        "time_to_target_s", "target_met_episodes")
print(side, preset, i, time.strftime("%H:%M:%S"), "load", open("/proc/loadavg").read().split()[0],
      {k: s.get(k) for k in keys}, "hit", s.get("compile_cache", {}).get("hit"))
PY
}

sim() {  # side dir
  (cd "$2" && "$PY" -m maritime_jax bench sim --json | tail -1) | "$PY" -c \
    "import json, sys; d = json.loads(sys.stdin.read()); print('$1 sim', {k: d[k] for k in ('ship_steps_per_s', 'ships', 'steps')})"
}

for i in $(seq 1 "$ROUNDS"); do
  [ -n "$BASE" ] && run base "$BASE" paper "$i"
  run new "$HERE" paper "$i"
  run new "$HERE" default "$i"
  run new "$HERE" fast "$i"
  [ -n "$BASE" ] && run base "$BASE" default "$i"
  [ -n "$BASE" ] && sim base "$BASE"
  sim new "$HERE"
done
