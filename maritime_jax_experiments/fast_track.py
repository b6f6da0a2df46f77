"""Fast-track: time to a competent controller, for the presets and a grid of fast configurations.

Inputs are ``maritime-jax sweep`` directories (members with a target-based stop record when they met
it) and ``maritime-jax train`` runs (one seed each, timed alone):

- ``--grid DIR`` (repeatable): a sweep over fast configurations; per grid point (cell) the members that met the
  target, the episodes, env steps and gradient updates at that point, and eight-bottom-first d_RMSE;
  with ``--time-cells`` each cell's base seed is also trained alone (``run_training``, in memory) for
  its wall time to target, the Pareto front's time axis: the median of ``--repeats`` runs (3) after one
  that fills the persistent compile cache, so that the programs load from it as a user's repeated
  run's do.
- ``--sweep NAME=DIR`` with ``--single NAME=RUN``: a preset's 16-seed sweep and one timed run of it.
  Success (moving average over 100 episodes) against wall time, median and interquartile band over the
  members; a member's episode is placed at the single run's wall time for the same env steps
  (compile time plus run time scaled by env steps), since sweep members share their wall time.
- ``--random-goals NAME``: that sweep's actors on the 200 fresh random destinations of
  :mod:`maritime_jax_experiments.random_goals` (success rate per member).

``python -m maritime_jax_experiments.fast_track --grid G --sweep fast=F --single fast=RUN ... --out DIR``
writes ``results.json``, ``table.md``, ``success_vs_wall.png`` and ``pareto.png``.
"""

from __future__ import annotations

import argparse
import csv
import io
import os

import numpy as np

from maritime_jax import files
from maritime_jax.training import config as config_mod
from maritime_jax.training import sweep

WINDOW = 100


def _summary(d: str) -> dict:
    return files.read_json(os.path.join(d, sweep.SUMMARY_FILE), "sweep summary")


def grid_cells(grid_dir: str, time_cells: bool, repeats: int = 1) -> list[dict]:
    """Per grid point of a sweep: its members' target records and eight d_RMSE (and a timed run)."""
    cells: dict[str, dict] = {}
    for r in _summary(grid_dir)["member_results"]:
        c = cells.setdefault(r["label"], {"label": r["label"], "config": r["config"], "rows": []})
        c["rows"].append(r)
    out = []
    for c in cells.values():
        rows = c["rows"]
        met = [r for r in rows if r.get("target_met")]
        eight = [r["eval"]["eight-bottom-first"]["d_rmse"] for r in rows if "eight-bottom-first" in r["eval"]]
        name = os.path.basename(os.path.normpath(grid_dir))
        label = name if c["label"] == "all seeds" else f"{name}: {c['label']}"
        cell = {"label": label, "members": len(rows), "target_met": len(met),
                **{k: float(np.median([r[k] for r in met])) if met else None
                   for k in ("target_met_episodes", "target_met_env_steps", "updates")},
                "eight_mean": float(np.mean(eight)) if eight else None,
                "eight_std": float(np.std(eight, ddof=1)) if len(eight) > 1 else None}
        if time_cells:
            cell["timed"] = timed_run(config_mod.from_dict(c["config"]), repeats)
        out.append(cell)
    return out


def timed_run(cfg, repeats: int = 1) -> dict:
    """In-memory training runs of ``cfg`` (as ``maritime-jax train``) after one that fills the persistent
    compile cache: the wall, compile and time to target of the run with the median time of ``repeats``
    (an odd count), and every run's time to target (``times_s``)."""
    from maritime_jax.training.runs import run_training

    keys = ("wall_s", "compile_s", "run_s", "time_to_target_s", "target_met_episodes", "env_steps", "updates",
            "success_rate_last_500")
    run_training(cfg, None, progress=False, tensorboard=False)
    runs = [run_training(cfg, None, progress=False, tensorboard=False)[1] for _ in range(repeats)]
    times = [r["time_to_target_s"] if r.get("time_to_target_s") is not None else r["wall_s"] for r in runs]
    median = runs[int(np.argsort(times)[len(times) // 2])]
    return {**{k: median.get(k) for k in keys}, "times_s": times}


def success_vs_wall(sweep_dir: str, run_dir: str, grid_s: np.ndarray) -> dict:
    """Per member of a sweep: the moving average of its learner episodes' success against the single run's
    wall time (NaN before the first ``WINDOW`` learner episodes)."""
    single = files.read_json(os.path.join(run_dir, "summary.json"), "run summary")
    per_step = single["run_s"] / single["env_steps"]
    cols = _sweep_metrics(os.path.join(sweep_dir, sweep.METRICS_FILE))
    curves = []
    for m in np.unique(cols["member"]):
        sel = (cols["member"] == m) & ~cols["expert"]  # the learner's episodes
        succ, steps = cols["success"][sel], cols["env_steps"][sel]
        order = np.argsort(steps, kind="stable")
        succ, steps = succ[order], steps[order]
        ma = np.convolve(succ, np.ones(WINDOW) / WINDOW, mode="full")[: len(succ)]
        ma[: WINDOW - 1] = np.nan  # fewer than WINDOW episodes so far
        wall = single["compile_s"] + per_step * steps
        idx = np.searchsorted(wall, grid_s, side="right") - 1
        curve = np.where(idx >= 0, ma[np.clip(idx, 0, None)], np.nan)
        curve[grid_s > wall[-1]] = ma[-1]  # a run that stopped holds its last value
        curves.append(curve)
    c = np.array(curves)
    return {"single": {k: single.get(k) for k in ("wall_s", "compile_s", "run_s", "env_steps", "time_to_target_s")},
            "members": int(len(c)), "median": np.nanmedian(c, 0).tolist(),
            "q25": np.nanpercentile(c, 25, 0).tolist(), "q75": np.nanpercentile(c, 75, 0).tolist()}


def _sweep_metrics(path: str) -> dict[str, np.ndarray]:
    """The member, success, env steps and expert columns of a sweep's ``metrics.csv``."""
    rows = list(csv.DictReader(io.StringIO(files.read_text(path, "sweep metrics file"), newline="")))
    return {"member": np.array([int(r["member"]) for r in rows]),
            "success": np.array([float(r["success"]) for r in rows]),
            "env_steps": np.array([float(r["env_steps"]) for r in rows]),
            "expert": np.array([r["behaviour"] == "pd" for r in rows])}


def random_goal_success(sweep_dir: str) -> list[float]:
    """Success rate of each member's actor on the 200 fresh random destinations (random_goals' seed)."""
    from maritime_jax.sim import get_vessel
    from maritime_jax_experiments import common, random_goals

    rows = _summary(sweep_dir)["member_results"]
    actors = files.read_npz(os.path.join(sweep_dir, sweep.ACTORS_FILE), "sweep actors file")
    cfg = config_mod.from_dict(rows[0]["config"])
    params = np.stack([actors[f"m{r['member']}"] for r in rows])
    both = random_goals.evaluate(sweep.member_actor_apply(cfg), params, 200, common.RANDOM_GOAL_SEED, cfg.max_steps,
                                 cfg.substeps, get_vessel(cfg.vessel))
    return [float(np.mean(o["reached"])) for o in both["rl"]] + [float(np.mean(both["pd"]["reached"]))]


def plot_success(file: str, grid_s: np.ndarray, curves: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for name, c in curves.items():
        line, = ax.plot(grid_s, c["median"], label=f"{name} (median of {c['members']} seeds)")
        ax.fill_between(grid_s, c["q25"], c["q75"], color=line.get_color(), alpha=0.25, lw=0)
    ax.axhline(0.95, color="k", lw=0.6, ls=":")
    ax.set_xlabel("wall time of one run (s; compile included)")
    ax.set_ylabel(f"success, last {WINDOW} episodes")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(file, dpi=120)
    plt.close(fig)


def plot_pareto(file: str, cells: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = [(c["timed"]["time_to_target_s"], c["eight_mean"], c["label"]) for c in cells
           if c.get("timed") and c["timed"]["time_to_target_s"] is not None and c["eight_mean"] is not None]
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for t, e, label in pts:
        ax.scatter(t, e, color="tab:blue")
        ax.annotate(label, (t, e), fontsize=6, xytext=(3, 3), textcoords="offset points")
    front = pareto_front([(t, e) for t, e, _ in pts])
    if front:
        ax.plot(*zip(*front), color="tab:red", lw=1, label="Pareto front")
    ax.axhline(0.3549, color="k", lw=0.6, ls=":", label="paper's RL eight (0.3549 L)")
    ax.set_xlabel("wall time to target, one seed (s; compile included)")
    ax.set_ylabel("eight-bottom-first d_RMSE (L), mean over seeds")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(file, dpi=120)
    plt.close(fig)


def pareto_front(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The points no other point beats on both time and d_RMSE, by increasing time."""
    front, best = [], np.inf
    for t, e in sorted(points):
        if e < best:
            front.append((t, e))
            best = e
    return front


def table(doc: dict) -> str:
    lines = ["| cell | seeds met target | episodes at target (median) | env steps | updates | eight d_RMSE (L) "
             "| one seed: time to target, median (range) (s) |", "|---|---|---|---|---|---|---|"]
    for c in doc.get("grid", []):
        t = c.get("timed") or {}
        eight = "-" if c["eight_mean"] is None else f"{c['eight_mean']:.4f} ± {c['eight_std'] or 0:.4f}"
        lines.append(f"| {c['label']} | {c['target_met']}/{c['members']} | {c['target_met_episodes']} "
                     f"| {c['target_met_env_steps']} | {c['updates']} | {eight} "
                     f"| {_times(t)} |")
    for name, rg in doc.get("random_goals", {}).items():
        lines += ["", f"{name}: success on 200 fresh random destinations per seed: min {min(rg[:-1]):.3f}, "
                      f"median {np.median(rg[:-1]):.3f}; LOS-PD {rg[-1]:.3f}"]
    return "\n".join(lines) + "\n"


def _times(t: dict) -> str:
    """A timed cell's median time to target and the range of its runs ("-" if it was not timed)."""
    if not t:
        return "-"
    times = t.get("times_s") or [t.get("time_to_target_s")]
    return f"{t.get('time_to_target_s')} ({min(times):.2f}-{max(times):.2f})"


def _pairs(items: list[str], what: str) -> dict[str, str]:
    out = {}
    for it in items:
        name, sep, d = it.partition("=")
        if not sep:
            raise SystemExit(f"{what}: expected NAME=DIR, got {it!r}")
        out[name] = d
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m maritime_jax_experiments.fast_track", description=__doc__.split("\n\n")[0])
    p.add_argument("--grid", action="append", default=[], metavar="DIR")
    p.add_argument("--time-cells", action="store_true")
    p.add_argument("--repeats", type=int, default=3, help="timed runs per cell (odd); the median is kept")
    p.add_argument("--sweep", action="append", default=[], metavar="NAME=DIR")
    p.add_argument("--single", action="append", default=[], metavar="NAME=RUN")
    p.add_argument("--random-goals", action="append", default=[], metavar="NAME")
    p.add_argument("--max-wall", type=float, default=60.0)
    p.add_argument("--out", required=True, metavar="DIR")
    a = p.parse_args(argv)
    if a.repeats < 1 or a.repeats % 2 == 0:
        p.error(f"--repeats must be an odd count >= 1, got {a.repeats}")
    sweeps, singles = _pairs(a.sweep, "--sweep"), _pairs(a.single, "--single")
    os.makedirs(a.out, exist_ok=True)
    doc: dict = {}
    if a.time_cells:
        from maritime_jax import host

        host.setup_compile_cache()
    if a.grid:
        doc["grid"] = [c for g in a.grid for c in grid_cells(g, a.time_cells, a.repeats)]
        if a.time_cells:
            plot_pareto(os.path.join(a.out, "pareto.png"), doc["grid"])
    grid_s = np.linspace(0.0, a.max_wall, 241)
    curves = {n: success_vs_wall(d, singles[n], grid_s) for n, d in sweeps.items() if n in singles}
    if curves:
        doc["success_vs_wall"] = {"wall_s": grid_s.tolist(), **curves}
        plot_success(os.path.join(a.out, "success_vs_wall.png"), grid_s, curves)
    doc["random_goals"] = {n: random_goal_success(sweeps[n]) for n in a.random_goals}
    files.write_json(os.path.join(a.out, "results.json"), doc)
    files.write_atomic(os.path.join(a.out, "table.md"), table(doc))
    print(table(doc))


if __name__ == "__main__":
    main()
