"""The trained populations of a :class:`~maritime_jax_experiments.common.Context`: each preset's
expert-seeded training and its no-expert ablation, trained at most once (or taken from existing run
directories) and reused by every experiment.

One seed trains with ``run_training`` into ``DIR/<preset>/train_{expert,ablation}`` (resumable run
directories); K seeds train each preset's K expert-seeded and K no-expert members in one sweep (one
compiled call per preset: ``pd_episodes`` is traced) into ``DIR/<preset>/sweep``.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from maritime_jax import files
from maritime_jax.tasks import following
from maritime_jax_experiments import stats
from maritime_jax_experiments.runinfo import say

WHICH = ("expert", "ablation")
"""The two trainings of every preset: expert-seeded (the paper protocol) and the no-expert ablation."""

TARGET_KEYS = ("target_met", "target_met_episodes", "target_met_env_steps", "time_to_target_s")
"""A run's target-based stop record (``summary.json`` of a run, ``member_results`` of a sweep)."""

RECORD_STATS = ("success_all", "success_learner", "success_last_500", "success_learner_last_500",
                "first_learner_success_episode", "critic_loss_last100", "episodes", "learner_episodes")
"""The per-member training statistics (:func:`~maritime_jax_experiments.stats.phase_stats`) of a training record."""


@dataclass
class Population:
    """The K trained members (seeds ``seed + i``) of one preset and training (``"expert"`` / ``"ablation"``).

    ``cols``: per-member per-episode columns (``runs.read_metrics``); ``params``: the actors' flat
    parameters stacked on a leading member axis; ``record``: where it was trained and how long it took.
    ``observation``: what the members see when the waypoint-tracking evaluator flies them (their
    task's ``tracking_observation``: the paper's four numbers for the waypoint task, seven with the
    turn preview and the rudder angle for the path task); every evaluation passes it.
    """

    preset: str
    which: str
    configs: list
    cols: list
    actor_apply: Callable
    params: Any
    record: dict
    observation: Callable = following.segment_observation

    @property
    def task(self) -> str:
        """The training task's name (``waypoint`` / ``path``)."""
        return self.configs[0].task

    @property
    def k(self) -> int:
        return len(self.configs)

    def member(self, i: int):
        return self.params[i]


class Trainings:
    """The trainings part of :class:`~maritime_jax_experiments.common.Context` (its fields ``presets``,
    ``seeds``, ``runs``, ``overrides``, ``vessel``, ``algo``, ``ablation_episodes``, ``timings``; cache ``_pops``)."""

    def config(self, preset: str, which: str):
        """The TrainConfig of preset ``preset``'s ``"expert"`` (paper protocol) or ``"ablation"`` run.

        A shortened ablation (``ablation_episodes``) keeps this config (so its compiled program is the
        expert run's, and the run can be resumed to the full protocol) and stops early instead.
        """
        from maritime_jax.training.presets import preset_config

        algo = {} if self.algo is None else {"algo": self.algo}
        cfg = preset_config(preset, **{"vessel": self.vessel, **algo, **self.overrides})
        if which == "expert":
            return cfg
        if which == "ablation":
            return cfg.replace(pd_episodes=0)
        raise ValueError(f"unknown training {which!r}")

    @property
    def learner(self) -> str:
        """The learners' names for titles (``DDPG``, ``TD3``, ``SAC``; ``DDPG/TD3`` where the presets differ)."""
        return "/".join(dict.fromkeys(self.config(p, "expert").algo.upper() for p in self.presets))

    def stop_after_chunks(self, preset: str, which: str) -> int | None:
        """Chunks after which a one-seed ``which`` run stops early (None: the whole protocol)."""
        cfg = self.config(preset, which)
        if which != "ablation" or self.ablation_episodes is None or self.ablation_episodes >= cfg.episodes:
            return None
        return max(1, math.ceil(self.ablation_episodes / cfg.chunk_episodes))

    def population(self, preset: str, which: str = "expert") -> Population:
        """The trained members of ``preset``'s ``which`` training (trained once, or loaded from ``runs``)."""
        key = (preset, which)
        if key not in self._pops:
            if self.seeds == 1:
                self._pops[key] = train_one(self, preset, which)
            else:
                self._pops.update(train_sweep(self, preset))
        return self._pops[key]

    def training_record(self, preset: str, which: str) -> dict:
        """Run (or sweep) dir, config, members, wall/compile times and per-member training statistics."""
        pop = self.population(preset, which)
        phases = [stats.phase_stats(c) for c in pop.cols]
        return {**pop.record, "preset": preset, "which": which, "seeds": [c.seed for c in pop.configs],
                "task": pop.task, "stats": {k: stats.stat([ph[k] for ph in phases]) for k in RECORD_STATS},
                "target": target_record(pop)}


def target_record(pop: Population) -> dict | None:
    """The target-based stop of ``pop``'s members (None without one): the target, the members that met
    it, and per member the episodes, env steps and wall time at which (statistics over the members)."""
    cfg = pop.configs[0]
    if cfg.target_success <= 0.0:
        return None
    rows = pop.record["targets"]
    return {"target_success": cfg.target_success, "target_window": cfg.target_window,
            "met": int(sum(bool(r["target_met"]) for r in rows)), "of": len(rows),
            **{k: stats.stat([r[k] for r in rows]) for k in TARGET_KEYS[1:]}}


def tracking_observation(cfg) -> Callable:
    """What a policy trained with ``cfg`` sees on the evaluator's paths: its task's observation."""
    from maritime_jax.tasks import get_task

    return get_task(cfg.task).tracking_observation


def _reuse_run(ctx, preset: str, which: str, given: str):
    """``(config, state, summary)`` of an existing run, which must have trained ``ctx``'s vessel and learner."""
    from maritime_jax.training.runs import SUMMARY_FILE, RunDirError, load_run

    cfg, ts = load_run(given)  # validates (RunDirError) before anything else runs
    if ctx.ship(cfg.vessel) != ctx.ship():
        raise RunDirError(f"{given} trained vessel {cfg.vessel!r}, not {ctx.vessel!r}")
    want = ctx.config(preset, which).algo
    if cfg.algo != want:
        raise RunDirError(f"{given} trained learner {cfg.algo!r}, not preset {preset}'s {want!r} "
                          f"(give --algo {cfg.algo})")
    try:
        summary = files.read_json(os.path.join(given, SUMMARY_FILE), "run summary")
    except ValueError as e:
        raise RunDirError(str(e)) from None
    say(f"[{preset}/{which}] reusing the trained run {given}")
    return cfg, ts, summary


def _train_run(ctx, preset: str, which: str, d: str):
    """``(config, state, summary)`` of a one-seed training into run directory ``d``."""
    from maritime_jax.training.runs import run_training

    cfg = ctx.config(preset, which)
    stop = ctx.stop_after_chunks(preset, which)
    short = (f", stopped after {stop} chunk(s) of {cfg.chunk_episodes} (about {stop * cfg.chunk_episodes} "
             f"episodes)" if stop else "")
    say(f"[{preset}/{which}] training preset {preset}: {cfg.episodes} episodes, {cfg.pd_episodes} expert "
        f"(LOS-PD) episodes, seed {cfg.seed}, {cfg.num_envs} ship(s){short} -> {d}")
    t0 = time.perf_counter()
    ts, summary = run_training(cfg, d, overwrite=True, progress=ctx.progress, stop_after_chunks=stop, preset=preset)
    ctx.timings[f"train_{preset}_{which}_s"] = round(time.perf_counter() - t0, 2)
    say(f"[{preset}/{which}] done in {summary['wall_s']:.1f} s (compile {summary['compile_s']:.1f} s); "
        f"success all {summary['success_rate_all']:.3f}, last 500 {summary['success_rate_last_500']:.3f}")
    return cfg, ts, summary


def train_one(ctx, preset: str, which: str) -> Population:
    """The one-seed population of ``preset``'s ``which`` training: the given run, or one trained now."""
    from maritime_jax.agents import learner as learner_mod
    from maritime_jax.training.loop import deployed_policy
    from maritime_jax.training.runs import METRICS_FILE, read_metrics

    given = ctx.runs.get((preset, which))
    d = given or ctx.path(preset, f"train_{which}")
    cfg, ts, summary = _reuse_run(ctx, preset, which, given) if given else _train_run(ctx, preset, which, d)
    params = np.asarray(deployed_policy(learner_mod.make(cfg), ts))[None]
    record = {"run_dir": d, "trained_here": not given, "summary": summary, "config": cfg.to_dict(),
              "members": 1, "wall_s": summary["wall_s"], "compile_s": summary["compile_s"],
              "targets": [{k: summary.get(k) for k in TARGET_KEYS}]}
    return Population(preset, which, [cfg], [read_metrics(os.path.join(d, METRICS_FILE))],
                      learner_mod.policy_apply(cfg), params, record, tracking_observation(cfg))


def train_sweep(ctx, preset: str) -> dict:
    """Both trainings of ``preset`` over ``ctx.seeds`` seeds: one sweep, one compiled call."""
    from maritime_jax.host import select_devices
    from maritime_jax.training.sweep import run_sweep

    cfg = ctx.config(preset, "expert")
    grid = {"pd_episodes": (cfg.pd_episodes, 0)} if cfg.pd_episodes else {}
    d = os.path.join(ctx.out_dir, preset, "sweep")
    say(f"[{preset}] sweep: preset {preset}, {ctx.seeds} seeds ({cfg.seed}..{cfg.seed + ctx.seeds - 1}) x "
        f"pd_episodes {', '.join(map(str, grid.get('pd_episodes', (0,))))}, {cfg.episodes} episodes each -> {d}")
    t0 = time.perf_counter()
    res = run_sweep(cfg, ctx.seeds, grid, d, eval_paths=(), devices=ctx.devices or select_devices(),
                    progress=ctx.progress, overwrite=True, preset=preset, log=say)
    ctx.timings[f"train_{preset}_sweep_s"] = round(time.perf_counter() - t0, 2)
    return {(preset, which): _sweep_population(res, cfg, preset, which, d) for which in WHICH}


def _sweep_population(res, cfg, preset: str, which: str, d: str) -> Population:
    """The members of one training (``pd_episodes`` of ``cfg`` or 0) of a reproduce sweep."""
    from maritime_jax.agents import learner as learner_mod
    from maritime_jax.training.sweep import member_cols

    s = res.summary
    pd = cfg.pd_episodes if which == "expert" else 0
    ms = [m for m in res.members if m.config.pd_episodes == pd]
    rows = [s["member_results"][m.index] for m in ms]
    record = {"run_dir": d, "trained_here": True, "members": len(ms), "wall_s": s["wall_s"],
              "compile_s": s["compile_s"], "config": ms[0].config.to_dict(), "sweep_members": s["members"],
              "member_summaries": [{k: r[k] for k in ("member", "seed", "success_rate_last_500", "success_rate_all",
                                                      "episodes", "env_steps", "updates")} for r in rows],
              "targets": [{k: r.get(k) for k in TARGET_KEYS} for r in rows]}
    return Population(preset, which, [m.config for m in ms],
                      [member_cols(res.logs[m.index], res.log_fields[m.index]) for m in ms],
                      learner_mod.policy_apply(cfg), np.stack([np.asarray(res.actors[m.index]) for m in ms]), record,
                      tracking_observation(cfg))
