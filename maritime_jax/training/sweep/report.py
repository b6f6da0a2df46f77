"""What a sweep reports: per-member metrics, the evaluation of every member, the summary, the files.

The files of a sweep directory (:data:`~maritime_jax.training.sweep.state.SWEEP_FILES`) are written here,
and :func:`load_member_policy` reads one member's policy back.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Sequence

import numpy as np

from maritime_jax import files, host
from maritime_jax.agents import learner as learner_mod
from maritime_jax.control import controllers
from maritime_jax.sim.vessel_io import get_vessel
from maritime_jax.tasks import get_task
from maritime_jax.training import config as config_mod
from maritime_jax.training import episodes, records
from maritime_jax.training.config import FIELDS
from maritime_jax.training.sweep.grid import STATIC_FIELDS, SUCCESS_TARGET, Member, SweepError, format_value
from maritime_jax.training.sweep.state import (
    ACTORS_FILE, METRICS_FILE, README_FILE, SUMMARY_CSV, SUMMARY_FILE, policy_shape,
)

def member_cols(log: np.ndarray, fields: Sequence[str]) -> dict[str, np.ndarray]:
    """Per-episode columns of one member's log with columns ``fields`` (finished episodes only), as ``episode_log``."""
    return episodes.columns(log, fields)


def last_success(log: np.ndarray, fields: Sequence[str], n: int = 100) -> np.ndarray:
    """Success rate over each member's last ``n`` finished episodes; log (M, E, F)."""
    done = log[..., fields.index("done")] > 0
    succ = log[..., fields.index("success")]
    out = np.zeros(log.shape[0])
    for m in range(log.shape[0]):
        s = succ[m][done[m]][-n:]
        out[m] = s.mean() if len(s) else 0.0
    return out


def metrics_csv(members: Sequence[Member], cols: Sequence[dict], swept: Sequence[str]) -> str:
    """One long CSV: member, seed, the swept values, then the columns of a training run's metrics.

    The metric columns are the union over the members' learners (first-appearance order); a member's
    cell of a metric its learner does not log is empty.
    """
    from maritime_jax.training.episodes import metric_names
    from maritime_jax.training.runs import metrics_columns, metrics_rows

    names = tuple(dict.fromkeys(k for c in cols for k in metric_names(c)))
    rows = ([m.index, m.seed, *(format_value(m.values[s]) for s in swept), *r] for m, c in zip(members, cols)
            for r in metrics_rows(c, names))
    return records.csv_text(["member", "seed", *swept, *metrics_columns(names)], rows)


def _mean_std(x) -> dict:
    x = np.asarray(x, float)
    return {"mean": float(x.mean()), "std": float(x.std(ddof=1)) if len(x) > 1 else 0.0, "n": int(len(x))}


@dataclasses.dataclass
class SweepResult:
    """What :func:`run_sweep` returns: per-member host arrays and the summary written to disk."""

    members: list[Member]
    logs: list[np.ndarray]  # (episodes, len(log_fields[m])) per member
    actors: list[np.ndarray]  # final flat actor params per member (the deployed policy, loop.deployed_policy)
    summary: dict
    states: list | None = None  # per-member final TrainState (host), when keep_states
    log_fields: list | None = None  # per-member columns of ``logs`` (the learner's metric names inside)



def evaluate_members(members, actors, groups, eval_paths) -> list[list[dict]]:
    """Evaluation records (one per path) of every member, via :func:`tracking.run_policies`."""
    from maritime_jax.tasks import tracking

    if not eval_paths:
        return [[] for _ in members]
    cases = tracking.make_cases(list(eval_paths))
    out: list = [None] * len(members)
    for group in groups:
        apply = learner_mod.policy_apply(group[0].config)
        params = np.stack([actors[m.index] for m in group])
        vessel = get_vessel(group[0].config.vessel)  # static field: one vessel per group
        obs_fn = get_task(group[0].config.task).tracking_observation
        res = tracking.run_policies(controllers.rl_controller(apply, vessel.max_rudder), params, cases, vessel, obs_fn)
        res = tracking.Results(**{f.name: getattr(res, f.name) for f in dataclasses.fields(res) if f.name != "track"},
                               track=None)
        import jax

        res = jax.tree_util.tree_map(np.asarray, res)
        for j, m in enumerate(group):
            one = jax.tree_util.tree_map(lambda a, j=j: a[j], res)
            recs = tracking.results_to_records(cases, one)
            out[m.index] = [{k: r[k] for k in ("path", "d_rmse", "waypoints_reached_fraction", "completed",
                                                "waypoints_reached", "waypoints_total", "steps")} for r in recs]
    return out


def _by_value(rows: list[dict], members, eval_paths) -> list[dict]:
    """Per grid value: its members, success (mean ± std), members >= 95 %, the target's record and the
    evaluation paths' d_RMSE and reached fraction (mean ± std)."""
    by_value = []
    labels = list(dict.fromkeys(m.label for m in members))
    for label in labels:
        rs = [r for r in rows if r["label"] == label]
        s500 = np.array([r["success_rate_last_500"] for r in rs])
        entry = {"label": label, "values": rs[0]["values"], "members": [r["member"] for r in rs],
                 "n": len(rs), "success_rate_last_500": _mean_std(s500),
                 "reach_95_last_500": int((s500 >= SUCCESS_TARGET).sum()),
                 "eval": {}}
        if "target_met" in rs[0]:
            met = [r for r in rs if r["target_met"]]
            entry["target_met"] = len(met)
            for k in ("time_to_target_s", "target_met_episodes", "target_met_env_steps"):
                entry[k] = _mean_std([r[k] for r in met if r[k] is not None]) if met else None
        for p in eval_paths:
            entry["eval"][p] = {"d_rmse": _mean_std([r["eval"][p]["d_rmse"] for r in rs]),
                                "reached_fraction": _mean_std([r["eval"][p]["reached_fraction"] for r in rs])}
        by_value.append(entry)
    return by_value


def build_summary(base, seeds, grid, members, cols, counters, evals, eval_paths, *, wall_s, train_wall_s,
                  timing: records.CompileTiming, eval_s, groups, devices, targets=None) -> dict:
    """``summary.json`` of a sweep. ``targets``: member index -> its target's record (members of a run
    with a target-based stop: ``target_met``, the episodes, env steps and sweep wall time at which)."""
    import jax

    rows = []
    for m, c, ev in zip(members, cols, evals):
        rows.append({
            "member": m.index, "seed": m.seed, "values": {k: format_value(v) if isinstance(v, tuple) else v
                                                          for k, v in m.values.items()},
            "label": m.label,
            **records.success_stats(c),
            "episodes": int(len(c["episode"])),
            **{k: counters[m.index][k] for k in ("env_steps", "updates")},
            **(targets or {}).get(m.index, {}),
            "eval": {r["path"]: {"d_rmse": r["d_rmse"], "reached_fraction": r["waypoints_reached_fraction"],
                                 "completed": r["completed"]} for r in ev},
            "config": m.config.to_dict(),
        })
    by_value = _by_value(rows, members, eval_paths)
    total_steps = sum(r["env_steps"] for r in rows)
    total_updates = sum(r["updates"] for r in rows)
    run_s = max(train_wall_s - timing.seconds, 1e-9)
    return {
        "members": len(members), "seeds": seeds, "grid": {k: [format_value(v) for v in vs] for k, vs in grid.items()},
        "compiled_groups": len(groups),
        "grouping": ("members differing only in traced fields (and seed) share one compiled, sharded, "
                     "vmapped run_blocks; each distinct value of a static field "
                     f"({', '.join(STATIC_FIELDS)}) is a separate compiled group, run one after another"),
        "wall_s": round(wall_s, 3), "train_wall_s": round(train_wall_s, 3), **timing.record(),
        "run_s": round(run_s, 3), "eval_s": round(eval_s, 3),
        "members_per_s": round(len(members) / max(wall_s, 1e-9), 5),
        "env_steps_per_s": round(total_steps / run_s, 1), "updates_per_s": round(total_updates / run_s, 1),
        "reach_95_last_500": int(sum(r["success_rate_last_500"] >= SUCCESS_TARGET for r in rows)),
        "eval_paths": list(eval_paths),
        "by_value": by_value,
        "groups": groups,
        "devices": [str(d) for d in devices], "device_count": len(devices),
        "process_count": jax.process_count(),
        "host": host.machine_info(),
        "base_config": base.to_dict(),
        "member_results": rows,
    }


def summary_csv(summary: dict) -> str:
    rows = summary["member_results"]
    paths = summary["eval_paths"]
    swept = list(summary["grid"])
    cfg_fields = list(FIELDS)
    header = ["member", "seed", *swept, "success_rate_last_500", "success_rate_all", "episodes", "env_steps",
              "updates", *[f"d_rmse[{p}]" for p in paths], *[f"reached_fraction[{p}]" for p in paths],
              *[f"cfg.{f}" for f in cfg_fields]]
    return records.csv_text(header, (
        [r["member"], r["seed"], *(r["values"][s] for s in swept), f"{r['success_rate_last_500']:.6g}",
         f"{r['success_rate_all']:.6g}", r["episodes"], r["env_steps"], r["updates"],
         *[f"{r['eval'][p]['d_rmse']:.6g}" for p in paths],
         *[f"{r['eval'][p]['reached_fraction']:.6g}" for p in paths],
         *[format_value(r["config"][f]) if not isinstance(r["config"][f], list) else
           "x".join(map(str, r["config"][f])) for f in cfg_fields]] for r in rows))


def format_report(summary: dict) -> str:
    """Plain-text per-grid-value table (success and d_RMSE mean ± std)."""
    lines = []
    for e in summary["by_value"]:
        s = e["success_rate_last_500"]
        parts = [f"{e['label']}: n={e['n']}, success(last 500) {s['mean']:.3f} ± {s['std']:.3f}, "
                 f">= {SUCCESS_TARGET:.0%}: {e['reach_95_last_500']}/{e['n']}"]
        for p, v in e["eval"].items():
            d = v["d_rmse"]
            parts.append(f"  d_RMSE {p}: {d['mean']:.4f} ± {d['std']:.4f} L "
                         f"(reached {v['reached_fraction']['mean']:.2f})")
        lines.append("\n".join(parts))
    lines.append(f"members={summary['members']} groups={summary['compiled_groups']} "
                 f"devices={summary['device_count']} wall_s={summary['wall_s']} compile_s={summary['compile_s']} "
                 f"eval_s={summary['eval_s']}")
    return "\n".join(lines)


def _readme(summary: dict) -> str:
    return f"""# Sweep

{summary['members']} member(s): {summary['seeds']} seed(s) (base seed + i) × grid {summary['grid'] or '{}'}.

Grouping: {summary['grouping']}. This sweep compiled {summary['compiled_groups']} group(s) and ran on
{summary['device_count']} device(s) ({', '.join(summary['devices'])}); the member axis of each group is
padded to a multiple of the device count and sharded over a 1-D mesh.

Files:
- `config.json`: base config, seeds, grid, evaluation paths.
- `metrics.csv`: one row per member and finished episode (member, seed, swept values, episode metrics).
- `summary.json` / `summary.csv`: each member's config, final metrics (success_rate_last_500,
  success_rate_all, episodes, env_steps, updates) and d_RMSE / reached fraction per evaluation path;
  `by_value` in summary.json aggregates per grid value (mean ± std, members >= 95 % success).
- `actors.npz`: final flat actor parameters, key `m<member>`; `maritime_jax.training.sweep.load_member_policy(DIR, m)`.
- `success.png`, `returns.png`: 100-episode moving averages, median and interquartile band over seeds.

wall_s {summary['wall_s']} (compile {summary['compile_s']} s, evaluation {summary['eval_s']} s).
"""


def write_outputs(out: str, members, cols, actors, summary: dict, grid: dict) -> None:
    from maritime_jax.viz import curves

    swept = list(grid)
    files.write_atomic(os.path.join(out, METRICS_FILE), metrics_csv(members, cols, swept))
    files.write_json(os.path.join(out, SUMMARY_FILE), summary)
    files.write_atomic(os.path.join(out, SUMMARY_CSV), summary_csv(summary))
    arrays = {f"m{m.index}": np.asarray(a) for m, a in zip(members, actors)}
    files.write_atomic(os.path.join(out, ACTORS_FILE), lambda f: np.savez(f, **arrays))
    for key, fname, ylabel in (("success", "success.png", "success rate"), ("return", "returns.png", "return")):
        series = {}
        for m, c in zip(members, cols):
            series.setdefault(m.label, []).append(np.asarray(c[key], float))
        groups = {}
        for label, runs in series.items():
            n = min(len(r) for r in runs)
            groups[label] = np.stack([r[:n] for r in runs])
        curves.plot_sweep_curves(groups, os.path.join(out, fname), ylabel=ylabel,
                                 title=f"{ylabel}: median and IQR over seeds ({len(members)} members)")
    files.write_atomic(os.path.join(out, README_FILE), _readme(summary))


def load_member_policy(sweep_dir: str, member: int):
    """``(actor_apply, actor_params)`` of member ``member`` of a sweep directory (for re-evaluation);
    one-line ``SweepError`` if the directory's files are missing or unreadable."""
    import jax

    path = os.path.join(sweep_dir, SUMMARY_FILE)
    try:
        summary = files.read_json(path, "sweep summary")
        if not isinstance(summary, dict) or not isinstance(summary.get("member_results"), list):
            raise ValueError(f"sweep summary {path}: no member_results list")
        rows = {r.get("member"): r for r in summary["member_results"] if isinstance(r, dict)}
        if member not in rows:
            raise SweepError(f"{sweep_dir} has no member {member} (members 0..{len(rows) - 1})")
        config = config_mod.from_dict(rows[member].get("config"))
        arrays = files.read_npz(os.path.join(sweep_dir, ACTORS_FILE), "sweep actors file")
        params = arrays[f"m{member}"]
        want = policy_shape(config)
        if params.shape != want.shape or params.dtype != want.dtype:
            raise ValueError(f"{sweep_dir}: actor of member {member} has shape {params.shape} {params.dtype}, "
                             f"expected {want.shape} {want.dtype}")
    except (ValueError, TypeError, KeyError) as e:  # TypeError: member_results is not a list
        raise SweepError(files.one_line(e) if isinstance(e, ValueError) else
                         f"{sweep_dir}: not a readable sweep ({type(e).__name__}: {files.one_line(e)[:80]})") from None
    return learner_mod.policy_apply(config), jax.device_put(params)

