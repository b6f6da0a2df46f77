"""The expert's gains tuned by gradient descent, against grids over the gains (``maritime-jax tune``).

    python -m maritime_jax_experiments.tune_gains --vessel kcs --out benchmarks/results/tune_kcs
    python -m maritime_jax_experiments.tune_gains --vessel kvlcc2 --out benchmarks/results/tune_kvlcc2 --rl-sweep

1. ``maritime-jax tune`` (a subprocess, wall-timed) on the tuning paths (default eight-bottom-first
   and ellipse-starboard) and conditions (``--tune-arg`` passes more flags, e.g. winds).
2. The tuned gains and the authors' (4 / 2 / 2 L; ILOS sigma 0.05) (and ``--reference`` gains) on every named calm
   path and the six Table 3 wind cases, with the standard evaluator.
3. Evaluator-only grids over the gains (``tracking.run_policies``, one vmapped call per grid, compile
   included in its wall time): n x n x n log-spaced K_p in [1, 16], K_d in [0.5, 8], Delta in [1, 8] L;
   the smallest grid that reaches the tuned objective on the tuning cases is the "grid of equal quality".
4. ``--rl-sweep``: the 32-member gain sweep of training runs (the KVLCC2 K_d 4 scan), wall-timed right
   after the tune subprocess. Both commands run without the persistent compile cache, so their wall
   times include compilation.

Writes ``OUT/results.json`` and ``OUT/summary.md`` (and the tune run's files under ``OUT/tune``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from maritime_jax import files, sim
from maritime_jax.control import guidance
from maritime_jax.control import gains as G
from maritime_jax.diff.tune import controller_fn
from maritime_jax.tasks import tracking
from maritime_jax_experiments.common import machine_info, say

RL_SWEEP = ["sweep", "--episodes", "500", "--pd-episodes", "500", "--set", "kp=1,2,4,8", "--set", "kd=1,2,4,8",
            "--set", "lookahead=2,4", "--eval-path", "none"]
GRID_RANGES = {"kp": (1.0, 16.0), "kd": (0.5, 8.0), "lookahead": (1.0, 8.0), "ilos_sigma": (0.01, 1.0)}


def _cli(args: list[str]) -> tuple[float, subprocess.CompletedProcess]:
    """Run ``maritime-jax ARGS`` cold (no persistent compile cache: compile time counts) and time it."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "maritime_jax", *args, "--no-compile-cache"], capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"maritime-jax {' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    return wall, proc


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def evaluate_all(kind, vessel, gains_sets: dict) -> dict:
    """Evaluator d_RMSE of each gains set on the 10 calm paths and the 6 Table 3 wind cases."""
    cases = tracking.paper_cases()
    fn = controller_fn(kind, vessel)
    out = {}
    for label, g in gains_sets.items():
        res = tracking.run_cases(fn, G.los_params(g), cases, vessel)
        out[label] = tracking.results_to_records(cases, res)
    return out


def grid_points(names, ranges: dict, n: int) -> np.ndarray:
    """``(n^d, d)`` float32: the n x ... x n log-spaced grid of the gains ``names`` over ``ranges[name]``."""
    return product_points([np.geomspace(*ranges[k], n) for k in names])


def product_points(axes) -> np.ndarray:
    """``(prod len(axes[j]), d)`` float32: every combination of the values of the d ``axes``, the last
    axis varying fastest."""
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(axes)).astype(np.float32)


def params_of(K: np.ndarray, names) -> guidance.LOSParams:
    """Controller parameters of the gain sets ``K`` (P, d), column j being gain ``names[j]``, on a leading
    member axis (ILOS sigma 0.05 where not among ``names``)."""
    P = K.shape[0]
    cols = {k: jnp.asarray(K[:, j]) for j, k in enumerate(names)}
    return guidance.LOSParams(kp=cols["kp"], kd=cols["kd"], lookahead=cols["lookahead"],
                              sigma=cols.get("ilos_sigma", jnp.full(P, 0.05)), dt=jnp.full(P, sim.DT))


def grid_scan(kind, vessel, cases, n: int) -> dict:
    """Best mean evaluator d_RMSE on ``cases`` over an n^d log grid of the d gains of ``kind``, and its
    wall time (compile included)."""
    names = G.FIELDS[kind]
    K = grid_points(names, GRID_RANGES, n)
    params = params_of(K, names)
    fn = controller_fn(kind, vessel)
    t0 = time.perf_counter()
    d = np.asarray(jax.block_until_ready(tracking.run_policies(fn, params, cases, vessel).d_rmse))
    wall = time.perf_counter() - t0
    mean = d.mean(axis=1)
    i = int(np.argmin(mean))
    return {"n": n, "members": K.shape[0], "wall_s": wall, "best_mean_d_rmse": float(mean[i]),
            "best_gains": dict(zip(names, map(float, K[i]))), "load": _load()}


def _summary(kind, vessel, tuned, evals, tune_info, grids, rl, reference_label) -> str:
    calm = [r["path"] for r in evals["authors"][:10]]
    head = "| case | " + " | ".join(evals) + " |"
    lines = [f"Vessel {vessel.name}, controller {kind}; tuned gains " + " / ".join(f"{tuned[k]:.4g}" for k in G.FIELDS[kind])
             + f" ({' / '.join(G.FIELDS[kind])}) from `{tune_info['command']}`.", "", head, "|---|" + "---|" * len(evals)]
    for c in range(len(evals["authors"])):
        r0 = evals["authors"][c]
        name = r0["path"] + ("" if r0["wind_speed"] == 0 else f" (wind {r0['wind_speed']:g}, {r0['wind_dir']:+.3f})")
        lines.append(f"| {name} | " + " | ".join(f"{evals[k][c]['d_rmse']:.4f}" for k in evals) + " |")
    for lab, sl in (("calm mean", slice(0, 10)), ("Table 3 mean", slice(10, 16))):
        lines.append(f"| **{lab}** | " + " | ".join(f"{np.mean([r['d_rmse'] for r in evals[k][sl]]):.4f}"
                                                  for k in evals) + " |")
    better = sum(t["d_rmse"] < a["d_rmse"] for t, a in zip(evals["tuned"][:10], evals["authors"][:10]))
    lines += ["", f"Tuned below the authors' gains on {better} of {len(calm)} calm paths."]
    if reference_label:
        lines.append(f"Tuned eight-bottom-first {evals['tuned'][3]['d_rmse']:.4f} L against {reference_label} "
                     f"{evals[reference_label][3]['d_rmse']:.4f} L.")
    lines += ["", "| method | members / iterations | wall s | best mean d_RMSE on the tuning cases (L) | load |",
              "|---|---|---|---|---|",
              f"| tune (subprocess, compile included) | {tune_info['starts']} starts x {tune_info['iterations']} | "
              f"{tune_info['wall_s']:.1f} (optimisation {tune_info['optimisation_s']:.1f}) | "
              f"{tune_info['evaluator_mean']:.4f} | {tune_info['load']} |"]
    for g in grids:
        lines.append(f"| evaluator grid {g['n']}^{len(G.FIELDS[kind])} | {g['members']} | {g['wall_s']:.1f} | {g['best_mean_d_rmse']:.4f} | "
                     f"{g['load']} |")
    if rl:
        lines.append(f"| RL gain sweep (`maritime-jax {' '.join(RL_SWEEP)}`) | 32 trainings | {rl['wall_s']:.1f} | - | "
                     f"{rl['load']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vessel", default="kcs")
    p.add_argument("--controller", choices=G.CONTROLLERS, default="pd")
    p.add_argument("--out", required=True)
    p.add_argument("--path", action="append", default=None)
    p.add_argument("--iterations", type=int, default=60)
    p.add_argument("--starts", type=int, default=8)
    p.add_argument("--tune-arg", action="append", default=[], help="extra flag for maritime-jax tune (repeatable)")
    p.add_argument("--reference", default=None, metavar="LABEL=KP,KD,DELTA", help="another gains set to evaluate")
    p.add_argument("--grid", default="2,3,4,5,6,8,10,12,16,20,24", help="grid sizes n (n^3 members), or none")
    p.add_argument("--rl-sweep", action="store_true", help="also time the 32-member RL gain sweep")
    a = p.parse_args(argv)
    vessel = sim.get_vessel(a.vessel)
    paths = a.path or ["eight-bottom-first", "ellipse-starboard"]
    os.makedirs(a.out, exist_ok=True)
    tune_dir = os.path.join(a.out, "tune")
    tune_args = ["tune", "--controller", a.controller, "--vessel", a.vessel, *[x for n in paths for x in ("--path", n)], "--iterations",
                 str(a.iterations), "--starts", str(a.starts), *a.tune_arg, "--out", tune_dir, "--quiet"]
    say(f"load {_load()}: maritime-jax {' '.join(tune_args)}")
    load_tune = _load()
    wall, _ = _cli(tune_args)
    rl = None
    if a.rl_sweep:  # back to back with the tune run
        say(f"load {_load()}: maritime-jax {' '.join(RL_SWEEP)} --vessel {a.vessel}")
        load_rl = _load()
        rl_wall, _ = _cli([*RL_SWEEP, "--vessel", a.vessel, "--out", os.path.join(a.out, "rl_sweep"), "--quiet",
                           "--overwrite"])
        rl = {"wall_s": rl_wall, "load": load_rl, "command": "maritime-jax " + " ".join(RL_SWEEP) + f" --vessel {a.vessel}"}
        for big in ("actors.npz", "checkpoint.npz", "metrics.csv", "returns.png"):  # keep config, README, success
            path = os.path.join(a.out, "rl_sweep", big)
            if os.path.exists(path):
                os.remove(path)
    _, tuned, doc = G.read_gains(os.path.join(tune_dir, "gains.json"))
    tune_info = {"wall_s": wall, "optimisation_s": doc["optimisation"]["wall_s"], "load": load_tune,
                 "starts": a.starts, "iterations": a.iterations, "command": doc["command"],
                 "evaluator_mean": doc["objective"]["evaluator_mean_d_rmse"]}
    sets = {"authors": G.default_gains(a.controller), "tuned": tuned}
    label = None
    if a.reference:
        label, values = a.reference.split("=")
        sets[label] = dict(zip(("kp", "kd", "lookahead"), map(float, values.split(","))))
    evals = evaluate_all(a.controller, vessel, sets)
    ev = doc["evaluation"]  # the tuning cases, as tune ran them
    cases = tracking.make_cases([r["path"] for r in ev], [(r["wind_speed"], r["wind_dir"]) for r in ev],
                                currents=[(r["current_speed"], r["current_dir"]) for r in ev], product=False)
    grids = [] if a.grid == "none" else [grid_scan(a.controller, vessel, cases, int(n)) for n in a.grid.split(",")]
    text = _summary(a.controller, vessel, tuned, evals, tune_info, grids, rl, label)
    files.write_json(os.path.join(a.out, "results.json"),
                     {"vessel": vessel.name, "controller": a.controller, "tuning_paths": paths, "tuned": tuned, "tune": tune_info,
                      "evaluations": evals, "grids": grids, "rl_sweep": rl, "machine": machine_info()})
    files.write_atomic(os.path.join(a.out, "summary.md"), text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
