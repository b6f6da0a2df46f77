"""The expert on an estimated vessel: LOS-PD's success on fresh random destinations with three gain sets.

    python -m maritime_jax_experiments.estimate_experts --out benchmarks/results/estimate/pd_random_goals.json

For each estimated vessel (``benchmarks/results/estimate/{kcs,kvlcc2}_est.json``) LOS-PD without noise
flies the 200 fresh random destinations of ``reproduce``'s check (``random_goals``' seed, the waypoint
task's 160-step limit, through the evaluator as ``random_goals.evaluate_paths``) with:

- the authors' gains (4 / 2 / 2 L);
- the gains ``maritime-jax tune`` found for the vessel on eight-bottom-first and ellipse-starboard
  (``{v}_est_gains.json``);
- gains tuned (``maritime_jax.diff.tune.tune``, its defaults) on 32 other random destinations (another
  seed) as two-waypoint paths, i.e. on the training task's own geometry;
- the gain set that reaches the most of 200 other random destinations (that seed) on a 12 x 12 x 8
  log grid (K_p 0.2-20, K_d 0.25-16 and 0, Delta 1-10 L), the fastest of equals: selection by the
  training task's own success, not by tracking error.

Reports per gain set the share reached, passed and timed out. docs/physics.md has the reading.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from maritime_jax import files
from maritime_jax.control import gains as G
from maritime_jax.diff import tune
from maritime_jax.sim import vessel_io
from maritime_jax.tasks import following
from maritime_jax_experiments import common, random_goals
from maritime_jax_experiments.tune_gains import params_of, product_points

HERE = os.path.join("benchmarks", "results", "estimate")
AUTHORS = {"kp": 4.0, "kd": 2.0, "lookahead": 2.0}
TUNE_GOALS, TUNE_SEED, MAX_STEPS = 32, 777, 160
GRID = {"kp": np.geomspace(0.2, 20.0, 12), "kd": np.concatenate([[0.0], np.geomspace(0.25, 16.0, 11)]),
        "lookahead": np.geomspace(1.0, 10.0, 8)}


def _fly(vessel, K: np.ndarray, n: int, seed: int) -> list[dict]:
    """LOS-PD with each gain set of ``K`` (P, 3) on ``n`` random destinations of ``seed``, in one call."""
    return random_goals.evaluate_paths(tune.controller_fn("pd", vessel), params_of(K, G.FIELDS["pd"]), n, seed,
                                       MAX_STEPS, vessel, following.segment_observation)


def outcomes(vessel, gains: dict, n: int = 200) -> dict:
    """LOS-PD with ``gains`` on ``n`` random destinations: the shares reached, passed and timed out."""
    out = _fly(vessel, np.asarray([[gains[k] for k in G.FIELDS["pd"]]], np.float32), n, common.RANDOM_GOAL_SEED)[0]
    reached, passed = np.asarray(out["reached"]), np.asarray(out["passed"]) & ~np.asarray(out["reached"])
    return {"gains": gains, "reached": float(reached.mean()), "passed": float(passed.mean()),
            "time_limit": float(1.0 - reached.mean() - passed.mean())}


def most_reached(vessel, n: int = 200) -> dict:
    """The :data:`GRID` gain set reaching the most of ``n`` random destinations of :data:`TUNE_SEED`; among
    equals the fastest (fewest steps on average over the destinations)."""
    K = product_points(list(GRID.values()))
    out = _fly(vessel, K, n, TUNE_SEED)
    reached = np.stack([np.asarray(r["reached"]) for r in out]).mean(1)
    steps = np.stack([np.asarray(r["steps"]) for r in out]).mean(1)
    best = int(np.lexsort((steps, -reached))[0])
    return {k: float(K[best, j]) for j, k in enumerate(GRID)}


def run(name: str) -> dict:
    vessel = vessel_io.load_vessel(os.path.join(HERE, f"{name}_est.json"))
    _, path_tuned, _ = G.read_gains(os.path.join(HERE, f"{name}_est_gains.json"))
    cases, _ = random_goals.goal_cases(TUNE_GOALS, TUNE_SEED, MAX_STEPS)
    goal_tuned = tune.tune("pd", vessel, cases, AUTHORS).gains
    common.say(f"{name}: goal-tuned gains {goal_tuned}")
    return {"authors": outcomes(vessel, AUTHORS), "tuned on the eight and the ellipse": outcomes(vessel, path_tuned),
            f"tuned on {TUNE_GOALS} random destinations (seed {TUNE_SEED})": outcomes(vessel, goal_tuned),
            f"most destinations reached on the grid (200, seed {TUNE_SEED})": outcomes(vessel, most_reached(vessel))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    result = {name + "-est": run(name) for name in ("kcs", "kvlcc2")}
    result["machine"] = common.machine_info()
    files.write_json(a.out, result)
    for v, rows in result.items():
        if v != "machine":
            for label, r in rows.items():
                print(f"{v:11s} {label:45s} reached {r['reached']:.3f}  passed {r['passed']:.3f}  time limit "
                      f"{r['time_limit']:.3f}  gains {' / '.join(f'{x:.3f}' for x in r['gains'].values())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
