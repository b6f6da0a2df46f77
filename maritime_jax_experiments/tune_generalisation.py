"""Can gains tuned on two paths beat the authors' on 8 of the 10 calm paths? An exhaustive check.

    python -m maritime_jax_experiments.tune_generalisation --out benchmarks/results/tune_kcs/generalisation

1. An evaluator grid (``tracking.run_policies``, one vmapped call) of n x n x n log-spaced LOS-PD gains
   around the authors' (K_p in [2, 8], K_d in [0.8, 4], Delta in [1, 5] L) on the 10 calm paths and the
   6 Table 3 wind cases: per gain set, on how many calm paths it is below 4 / 2 / 2 (the straight path
   is 0 for every gain set from the exact start, so it can never count), and its mean on the two
   tuning paths (eight-bottom-first, ellipse-starboard), the quantity ``tune`` minimises.
2. ``tune`` (``maritime_jax.diff.tune.tune``) on the two tuning paths with ``--jitter`` copies of each
   (jittered starts, ``tracking.jittered``): a robust version of the objective and of the selection.
3. The gains of ``--tuned`` (``maritime-jax tune``'s gains.json), the jitter-tuned ones and the best
   grid sets, with the standard evaluator and as the mean over 16 jittered starts per case.

Writes ``OUT/results.json`` and ``OUT/summary.md``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from maritime_jax import files, sim
from maritime_jax.control import gains as G
from maritime_jax.diff import tune
from maritime_jax.tasks import tracking
from maritime_jax_experiments.common import machine_info, say
from maritime_jax_experiments.tune_gains import grid_points, params_of

AUTHORS = {"kp": 4.0, "kd": 2.0, "lookahead": 2.0}
TUNING = ("eight-bottom-first", "ellipse-starboard")
NAMES = G.FIELDS["pd"]
AXES = {"kp": (2.0, 8.0), "kd": (0.8, 4.0), "lookahead": (1.0, 5.0)}
JITTER_EVAL = 16


def evaluate(K: np.ndarray, vessel, jitter: int = 0) -> np.ndarray:
    """``(P, 16)`` evaluator d_RMSE of the gain sets ``K`` (P, 3) on the paper's cases (mean over
    ``jitter`` jittered starts per case when ``jitter`` > 0)."""
    cases = tracking.paper_cases()
    if jitter:
        cases = tracking.jittered(cases, jitter, seed=7)
    d = np.asarray(tracking.run_policies(tune.controller_fn("pd", vessel), params_of(K, NAMES), cases, vessel).d_rmse)
    return d.reshape(K.shape[0], -1, jitter).mean(-1) if jitter else d


def _row(label, g, single, jit, ref_single, ref_jit, names) -> str:
    """One table row: gains, tuning-path mean, then calm paths below 4/2/2, calm and wind means (single, jittered)."""
    single, jit, ref_single, ref_jit = map(np.asarray, (single, jit, ref_single, ref_jit))
    tun = [names.index(p) for p in TUNING]
    cells = [f"{g[0]:.3f} / {g[1]:.3f} / {g[2]:.3f}", f"{single[tun].mean():.4f}"]
    for d, ref in ((single, ref_single), (jit, ref_jit)):
        cells += [f"{int((d[:10] < ref[:10]).sum())} / 10", f"{d[:10].mean():.4f}", f"{d[10:].mean():.4f}"]
    return f"| {label} | " + " | ".join(cells) + " |"


def summary(r: dict) -> str:
    """The markdown summary of a results document (:func:`main`'s ``results.json``)."""
    names, sets, grid = r["cases"], r["sets"], r["grid"]
    ref = sets[next(iter(sets))]
    lines = ["Vessel kcs, LOS-PD. Columns: the gains (K_p / K_d / Delta L); the mean evaluator d_RMSE on the two "
             "tuning paths (what `tune` minimises); with the standard evaluator (exact starts) the calm paths "
             "below 4 / 2 / 2, the calm mean (10 paths) and the Table 3 mean (the 6 wind cases); the same as means "
             f"over {JITTER_EVAL} jittered starts per case (position within 0.05 L, heading within 1 deg).", "",
             "| gains | K_p / K_d / Delta | tuning-path mean (L) | calm paths below 4/2/2 | calm mean | Table 3 mean "
             "| jittered: calm paths below | jittered calm mean | jittered Table 3 mean |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += [_row(k, v["gains"], v["single"], v["jittered"], ref["single"], ref["jittered"], names)
              for k, v in sets.items()]
    hist = grid["below_authors_histogram"]
    ge8 = grid["tuning_path_means_of_sets_at_8_or_more"]
    lines += ["", f"Grid: {grid['members']} gain sets ({grid['n']}^3; {grid['wall_s']:.1f} s, one vmapped call). Gain sets "
              "by the number of calm paths on which they are below 4 / 2 / 2 (standard evaluator): "
              + ", ".join(f"{k}: {v}" for k, v in hist.items() if v) + ".",
              (f"{len(ge8)} grid sets are below 4 / 2 / 2 on 8 or more calm paths; their tuning-path means are "
               f"{', '.join(f'{x:.4f}' for x in ge8)} L. The grid's lowest tuning-path mean is "
               f"{grid['lowest_tuning_path_mean']:.4f} L; `tune` reaches {r['tune_tuning_path_mean']:.4f} L.")
              if ge8 else "No gain set of the grid is below 4 / 2 / 2 on 8 of the 10 calm paths.",
              f"Jitter-tuned: {r['jitter_tune']['copies']} copies x 2 paths x {tune.STARTS} starts x "
              f"{tune.ITERATIONS} iterations, {r['jitter_tune']['wall_s']:.1f} s."]
    return "\n".join(lines)


def grid_check(n: int, vessel, names) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """The n^3 grid: gain sets K, calm paths below 4/2/2 per set, tuning-path means, and its record."""
    K = grid_points(NAMES, AXES, n)
    t0 = time.perf_counter()
    ref = evaluate(np.asarray([[4.0, 2.0, 2.0]], np.float32), vessel)[0]
    d = evaluate(K, vessel)
    wall = time.perf_counter() - t0
    better = (d[:, :10] < ref[:10]).sum(1)
    objective = d[:, [names.index(x) for x in TUNING]].mean(1)
    say(f"grid {K.shape[0]} sets in {wall:.1f} s; most calm paths below 4/2/2: {better.max()}")
    record = {"n": n, "members": int(K.shape[0]), "axes": AXES, "wall_s": wall,
              "below_authors_histogram": {int(k): int((better == k).sum()) for k in range(11)},
              "tuning_path_means_of_sets_at_8_or_more": np.sort(objective[better >= 8]).tolist(),
              "lowest_tuning_path_mean": float(objective.min())}
    return K, better, objective, record


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--grid", type=int, default=14, help="n of the n^3 grid")
    p.add_argument("--tuned", default="benchmarks/results/tune_kcs/tune/gains.json")
    p.add_argument("--jitter", type=int, default=4, help="jittered copies of each tuning case for the robust tune")
    a = p.parse_args(argv)
    vessel = sim.KCS
    names = list(tracking.paper_cases().names)
    K, better, objective, grid = grid_check(a.grid, vessel, names)
    _, tuned, _ = G.read_gains(a.tuned)
    t0 = time.perf_counter()
    rj = tune.tune("pd", vessel, tracking.jittered(tracking.make_cases(list(TUNING)), a.jitter, seed=1), AUTHORS)
    jit_tune_s = time.perf_counter() - t0
    gains3 = lambda g: [g[k] for k in NAMES]  # noqa: E731
    sets = {"authors 4 / 2 / 2": [4.0, 2.0, 2.0], "tuned (`maritime-jax tune`, exact starts)": gains3(tuned),
            f"tuned on {a.jitter} jittered starts per path": gains3(rj.gains)}
    best_obj = int(np.argmin(objective))
    sets["grid: lowest tuning-path mean"] = K[best_obj].tolist()
    for rank, i in enumerate(np.argsort(-better * 10.0 + objective)[:3], 1):
        if i != best_obj:
            sets[f"grid: most calm paths below 4/2/2, #{rank}"] = K[i].tolist()
    S = np.asarray(list(sets.values()), np.float32)
    single, jit = evaluate(S, vessel), evaluate(S, vessel, JITTER_EVAL)
    r = {"cases": names, "sets": {k: {"gains": g, "single": s.tolist(), "jittered": j.tolist()}
                                  for (k, g), s, j in zip(sets.items(), single, jit)},
         "grid": grid, "tune_tuning_path_mean": float(single[1][[names.index(x) for x in TUNING]].mean()),
         "jitter_tune": {"copies": a.jitter, "gains": rj.gains, "wall_s": jit_tune_s}, "machine": machine_info()}
    os.makedirs(a.out, exist_ok=True)
    files.write_json(os.path.join(a.out, "results.json"), r)
    files.write_atomic(os.path.join(a.out, "summary.md"), summary(r) + "\n")
    print(summary(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
