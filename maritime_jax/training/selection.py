"""Policy selection on held-out validation paths (``select_every`` > 0; docs/beyond.md).

During training the loop keeps the policy the run would deploy each time the learner's finished episodes
cross a multiple of ``select_every`` (:func:`record`, inside the compiled block; the slots are part of the
:class:`~maritime_jax.training.loop.TrainState`, so a checkpoint holds them and a resume is exact). After
training, :func:`select` scores every snapshot taken from the end of the expert phase on, and the last
iterate, on a validation set that no evaluation uses, and the run deploys the best one
(:func:`~maritime_jax.training.loop.deployed_policy`).

The validation set (:func:`validation_cases`): ``select_paths`` random paths of the path task's
generator (seed :data:`VALIDATION_SEED`; the evaluation's random paths use another), each once in calm
water and once in a wind of its own (speed uniform in [0, :data:`WIND_MAX`] U, capped at the vessel's
``wind_max``, direction uniform), from :data:`JITTER` jittered starts. A policy's score is the mean over
those cases of its d_RMSE divided by that of LOS-PD with the run's expert gains on the same case
(floored at :data:`PD_FLOOR` L), so a straight path, where both are near zero, counts as much as a
turning one. Lower is better; 1 is level with the expert.
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

VALIDATION_SEED = 777
"""The validation paths' seed (the evaluation's random paths use ``path.RANDOM_PATHS_SEED``)."""
WIND_MAX = 6.0
"""Highest validation wind (U): the strongest of the paper's Table 3 cases."""
PD_FLOOR = 1e-3
"""Floor (L) on the PD's d_RMSE in a score's denominator."""
JITTER = 2
"""Jittered starts per validation case."""


@struct.dataclass
class Snapshots:
    """The policy kept at each multiple of ``select_every`` episodes below ``episodes`` (slot k: the first
    block end with at least ``(k + 1) * select_every`` finished episodes), and the selection's outcome."""

    params: Any  # the deployed policy's parameters, a leading slot axis (K, ...) on every leaf
    at: jax.Array  # (K,) int32: finished episodes when the slot was written; -1 while it is empty
    selected: jax.Array  # () int32: the deployed slot; K = the last iterate; -1 before selection


def slots(config) -> int:
    """Snapshot slots of ``config``: the multiples of ``select_every`` below ``episodes``."""
    return 0 if config.select_every <= 0 else (config.episodes - 1) // config.select_every


def init(config, policy) -> Snapshots:
    """Empty slots shaped like ``policy`` (the deployed policy's parameters)."""
    k = slots(config)
    return Snapshots(params=jax.tree_util.tree_map(lambda p: jnp.zeros((k,) + p.shape, p.dtype), policy),
                     at=jnp.full((k,), -1, jnp.int32), selected=jnp.asarray(-1, jnp.int32))


def record(s: Snapshots, before, after, policy, every: int) -> Snapshots:
    """Write ``policy`` into the latest slot whose threshold the finished episodes crossed between
    ``before`` and ``after`` (a block that crosses several thresholds fills the latest; the others stay
    empty and are not candidates)."""
    k = s.at.shape[0]
    j = after // every - 1
    write = (after // every > before // every) & (j < k)
    jj = jnp.clip(j, 0, k - 1)
    params = jax.tree_util.tree_map(lambda a, p: a.at[jj].set(jnp.where(write, p, a[jj])), s.params, policy)
    return s.replace(params=params, at=s.at.at[jj].set(jnp.where(write, after, s.at[jj])))


def deployed(s: Snapshots, last):
    """The selected slot's parameters, or ``last`` (the last iterate) where it is K or not yet chosen;
    works with a leading member axis on ``s`` and ``last`` too."""
    k = s.at.shape[-1]
    if k == 0:
        return last
    sel = s.selected
    use = (sel >= 0) & (sel < k)
    idx = jnp.clip(sel, 0, k - 1)

    def pick(a, b):
        taken = jnp.take_along_axis(a, idx.reshape(idx.shape + (1,) * (a.ndim - idx.ndim)), axis=idx.ndim)
        return jnp.where(use.reshape(use.shape + (1,) * (b.ndim - use.ndim)), jnp.squeeze(taken, idx.ndim), b)

    return jax.tree_util.tree_map(pick, s.params, last)


def candidates(at: np.ndarray, completed: int, pd_episodes: int) -> list[int]:
    """Slots that compete with the last iterate: written, from the end of the expert phase on."""
    return [k for k, a in enumerate(np.asarray(at)) if 0 <= a < completed and a >= pd_episodes]


def validation_cases(n: int, max_wind: float = WIND_MAX, seed: int = VALIDATION_SEED, jitter: int = JITTER):
    """``n`` random paths in calm water and the same ``n`` each in a wind of its own, ``jitter`` starts each."""
    from maritime_jax.tasks import path, tracking

    paths = path.random_paths(n, seed=seed)
    u = np.random.default_rng(seed).uniform(size=(n, 2))
    winds = [(0.0, 0.0)] * n + [(max_wind * a, 2.0 * math.pi * b - math.pi) for a, b in u]
    return tracking.jittered(tracking.make_cases(paths + paths, winds, product=False), jitter, seed=seed)


def _pd_rmse(config, cases, vessel, cache: dict) -> np.ndarray:
    """LOS-PD's d_RMSE on ``cases`` with ``config``'s expert gains (cached per gains)."""
    from maritime_jax.control.controllers import pd_controller
    from maritime_jax.control.guidance import LOSParams
    from maritime_jax.tasks import tracking

    key = (config.kp, config.kd, config.lookahead)
    if key not in cache:
        fn, p = pd_controller(vessel.max_rudder, LOSParams(kp=config.kp, kd=config.kd, lookahead=config.lookahead))
        cache[key] = np.asarray(jax.device_get(tracking.run_cases(fn, p, cases, vessel).d_rmse), np.float64)
    return cache[key]


def scores(config, policies: np.ndarray, cases, vessel, pd_cache: dict | None = None) -> np.ndarray:
    """Score of each of ``policies`` (leading axis: one per policy; lower is better; see the module)."""
    from maritime_jax.agents import learner as learner_mod
    from maritime_jax.control.controllers import rl_controller
    from maritime_jax.tasks import get_task, tracking

    pd = _pd_rmse(config, cases, vessel, {} if pd_cache is None else pd_cache)
    fn = rl_controller(learner_mod.policy_apply(config), vessel.max_rudder)
    res = tracking.run_policies(fn, policies, cases, vessel, get_task(config.task).tracking_observation)
    rl = np.asarray(jax.device_get(res.d_rmse), np.float64)
    return (rl / np.maximum(pd, PD_FLOOR)).mean(-1)


def select(config, at, params, last, completed: int, cases, vessel, pd_cache: dict | None = None):
    """``(selected slot, record)`` of one run from its host snapshots (``at`` (K,), ``params`` (K, ...)),
    last iterate and finished episodes: the best-scoring candidate (K: the last iterate)."""
    cand = candidates(at, completed, config.pd_episodes)
    policies = np.stack([np.asarray(params[k]) for k in cand] + [np.asarray(last)])
    s = scores(config, policies, cases, vessel, pd_cache)
    best = int(np.argmin(s))
    slot = cand[best] if best < len(cand) else len(np.asarray(at))
    eps = [int(at[k]) for k in cand] + [int(completed)]
    return slot, {"episodes": eps, "scores": [round(float(x), 6) for x in s], "chosen_episodes": eps[best],
                  "chosen_score": round(float(s[best]), 6), "last_score": round(float(s[-1]), 6)}


def setup(config):
    """``(validation cases, vessel)`` of ``config``'s selection."""
    from maritime_jax.sim import get_vessel

    vessel = get_vessel(config.vessel)
    return validation_cases(config.select_paths, min(WIND_MAX, vessel.wind_max)), vessel


def describe(config) -> dict:
    """The selection's settings, for ``summary.json``."""
    return {"every": config.select_every, "validation_paths": config.select_paths, "validation_jitter": JITTER,
            "validation_seed": VALIDATION_SEED, "wind_max": WIND_MAX, "pd_floor": PD_FLOOR}
