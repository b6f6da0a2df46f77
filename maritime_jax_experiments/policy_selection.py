"""Per-seed policy selection on held-out paths: snapshots of every member's policy during a preset's sweep,
each scored on validation cases that no evaluation uses, and the best one deployed.

    python -m maritime_jax_experiments.policy_selection --preset surpass --seeds 16 --every 200 --out DIR

trains ``maritime-jax sweep --preset P --seeds N`` in this process into ``DIR`` (its ``actors.npz``: each
member's last iterate) and keeps each member's policy after every chunk (``chunk_episodes`` = ``--every``,
which does not change the training) from the end of the expert phase on, the last iterate included.

Every snapshot flies the validation set: ``--val-paths`` random paths of the training task's generator
(seed :data:`VALIDATION_SEED`, not the evaluation's), each once in calm water and once in a wind of its
own (speed uniform in [0, :data:`WIND_MAX`] U, direction uniform), from ``--val-jitter`` jittered
starts. A snapshot's score is its mean, over the validation cases, of its d_RMSE divided by that of
LOS-PD with the run's expert gains on the same case (floored at :data:`PD_FLOOR` L), so a straight path, where both are near zero,
counts as much as a turning one. ``DIR_selected`` is the same sweep with each member's best-scoring
snapshot in ``actors.npz``; its ``selection.json`` holds every score. ``python -m
maritime_jax_experiments.beyond --sweep DIR --sweep DIR_selected --out E`` compares the two.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil

import numpy as np

from maritime_jax import files, host

VALIDATION_SEED = 777
"""The validation paths' seed (the evaluation's random paths use ``path.RANDOM_PATHS_SEED``)."""
WIND_MAX = 6.0
"""Highest validation wind (U): the strongest of the paper's Table 3 cases."""
PD_FLOOR = 1e-3
"""Floor (L) on the PD's d_RMSE in a score's denominator."""


def validation_cases(n: int, jitter: int, seed: int = VALIDATION_SEED):
    """``n`` random paths in calm water and the same ``n`` each in a wind of its own, ``jitter`` starts each."""
    from maritime_jax.tasks import path, tracking

    paths = path.random_paths(n, seed=seed)
    u = np.random.default_rng(seed).uniform(size=(n, 2))
    winds = [(0.0, 0.0)] * n + [(WIND_MAX * a, 2.0 * math.pi * b - math.pi) for a, b in u]
    return tracking.jittered(tracking.make_cases(paths + paths, winds, product=False), jitter, seed=seed)


def snapshot_keeper(policy, first_episode: int, store: dict):
    """A ``run_sweep`` ``progress_fn`` that appends ``(episodes done, policy parameters)`` of every member to
    ``store[member]`` after each chunk once the member has done ``first_episode`` episodes."""
    import jax

    def keep(members, chunk):
        if chunk.completed.max() < first_episode:
            return
        params = np.asarray(jax.device_get(policy(chunk.state.agent)))
        for row, m in enumerate(members):
            if chunk.completed[row] >= first_episode:
                store.setdefault(m, []).append((int(chunk.completed[row]), params[row]))

    return keep


def scores(cfg, snapshots: np.ndarray, cases) -> np.ndarray:
    """Score of each of ``snapshots`` (K, P): mean over ``cases`` of its d_RMSE over that of LOS-PD with the
    run's expert gains (``cfg.kp``, ``cfg.kd``, ``cfg.lookahead``; 4/2/2 in the presets)."""
    import jax

    from maritime_jax.control.controllers import pd_controller, rl_controller
    from maritime_jax.control.guidance import LOSParams
    from maritime_jax.sim import get_vessel
    from maritime_jax.tasks import get_task, tracking
    from maritime_jax.training import sweep

    vessel = get_vessel(cfg.vessel)
    fn, p = pd_controller(vessel.max_rudder, LOSParams(kp=cfg.kp, kd=cfg.kd, lookahead=cfg.lookahead))
    pd = np.asarray(jax.device_get(tracking.run_cases(fn, p, cases, vessel).d_rmse), np.float64)
    rl_fn = rl_controller(sweep.member_actor_apply(cfg), vessel.max_rudder)
    obs = get_task(cfg.task).tracking_observation
    rl = np.asarray(jax.device_get(tracking.run_policies(rl_fn, snapshots, cases, vessel, obs).d_rmse), np.float64)
    return (rl / np.maximum(pd, PD_FLOOR)).mean(-1)


def run(preset: str, seeds: int, every: int, out: str, val_paths: int = 100, val_jitter: int = 2,
        overrides: dict | None = None, progress: bool = True) -> str:
    """Train the sweep (``preset`` with ``overrides``) into ``out``, select each member's snapshot and write
    ``out + "_selected"``; returns the latter's path."""
    host.setup_compile_cache()
    from maritime_jax.agents import learner as learner_mod
    from maritime_jax.training import presets
    from maritime_jax.training.sweep import ACTORS_FILE, run_sweep

    cfg = presets.preset_config(preset, **{**(overrides or {}), "chunk_episodes": every})
    store: dict[int, list] = {}
    keep = snapshot_keeper(learner_mod.make(cfg).policy, cfg.pd_episodes, store)
    res = run_sweep(cfg, seeds=seeds, out=out, eval_paths=("eight-bottom-first",), preset=preset,
                    tensorboard=False, progress=progress, progress_fn=keep)
    members = sorted(store)
    every_score = scores(cfg, np.stack([p for m in members for _, p in store[m]]),
                         validation_cases(val_paths, val_jitter))  # one evaluation of PD and every snapshot
    per_member = np.split(every_score, np.cumsum([len(store[m]) for m in members])[:-1])
    chosen, record = {}, []
    for m, s in zip(members, per_member):
        eps, params = zip(*store[m])
        best = int(np.argmin(s))
        chosen[f"m{m}"] = params[best]
        record.append({"member": m, "seed": res.members[m].seed, "episodes": list(eps), "scores": s.tolist(),
                       "chosen_episodes": eps[best], "chosen_score": float(s[best]), "last_score": float(s[-1])})
        print(f"member {m}: snapshot at {eps[best]} episodes, score {s[best]:.4f} (last iterate {s[-1]:.4f})",
              flush=True)
    selected = out.rstrip(os.sep) + "_selected"
    shutil.copytree(out, selected)
    np.savez(os.path.join(selected, ACTORS_FILE), **chosen)
    files.write_json(os.path.join(selected, "selection.json"),
                     {"preset": preset, "every": every, "validation_paths": val_paths, "validation_jitter": val_jitter,
                      "validation_seed": VALIDATION_SEED, "wind_max": WIND_MAX, "pd_floor": PD_FLOOR,
                      "members": record})
    return selected


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m maritime_jax_experiments.policy_selection",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", default="surpass")
    p.add_argument("--seeds", type=int, default=16)
    p.add_argument("--every", type=int, default=200, help="episodes between snapshots (the sweep's chunk)")
    p.add_argument("--val-paths", type=int, default=100)
    p.add_argument("--val-jitter", type=int, default=2)
    p.add_argument("--vessel", default=None, help="train on this vessel instead of the preset's")
    p.add_argument("--kd", type=float, default=None, help="the expert's K_d instead of the preset's")
    p.add_argument("--out", required=True, metavar="DIR")
    a = p.parse_args(argv)
    overrides = {k: v for k, v in (("vessel", a.vessel), ("kd", a.kd)) if v is not None}
    print("wrote", a.out, "and", run(a.preset, a.seeds, a.every, a.out, a.val_paths, a.val_jitter, overrides))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
