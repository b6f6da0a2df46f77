"""A training run on disk: compile once, run in chunks with a progress bar, write metrics and checkpoints.

Directory layout of a run (``maritime-jax train --out DIR``):

- ``config.json``: the :class:`~maritime_jax.training.config.TrainConfig` and the name of the preset it
  started from (``"preset"``).
- ``metrics.csv``: one row per finished episode (return, success, length, the learner's metrics,
  behaviour, env steps).
- ``checkpoint.npz``: the whole :class:`~maritime_jax.training.loop.TrainState` (params, optimiser states,
  replay buffer, RNG, counters), written atomically after every chunk; ``--resume`` continues from it
  and gives the same result as an uninterrupted run on the same machine.
- ``summary.json``: wall and compile time, counts, success rates, the preset and where the config
  differs from it; ``returns.png``, ``losses.png``.

The chunking is only for the Python side: ``run_blocks`` is the same compiled program whatever the
chunk, and the blocks it runs are a deterministic function of the state.
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from maritime_jax.training import checkpoint
from maritime_jax.training import config as config_mod
from maritime_jax.agents import learner as learner_mod
from maritime_jax.training.config import TrainConfig
from maritime_jax.training.loop import BLOCK_STEPS, BOOK_FIELDS, EPISODE_FIELDS, TrainState, make_train

CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.csv"
CHECKPOINT_FILE = "checkpoint.npz"
SUMMARY_FILE = "summary.json"
RUN_FILES = (CONFIG_FILE, METRICS_FILE, CHECKPOINT_FILE, SUMMARY_FILE)
_BUFFER_KEY = ".buffer.data"


class RunDirError(ValueError):
    """The output directory cannot be used as asked (exists, not a run, config mismatch)."""


def _write_atomic(path: str, text: str) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def episode_log(ts, fields=None) -> dict[str, np.ndarray]:
    """The per-episode log of a (host) state as columns, only finished episodes.

    ``fields``: the log's columns (default ``ts.log_fields``, which the state carries).
    """
    fields = tuple(fields or ts.log_fields)
    log = np.asarray(jax.device_get(ts.log))
    done = log[:, fields.index("done")] > 0
    return {f: log[done, i] for i, f in enumerate(fields)} | {"episode": np.nonzero(done)[0]}


def metric_names(cols: dict) -> tuple[str, ...]:
    """The learner's metric columns of ``episode_log`` / ``read_metrics`` columns (in log order)."""
    return tuple(k for k in cols if k not in EPISODE_FIELDS + BOOK_FIELDS + ("episode",))


def metrics_csv(cols: dict[str, np.ndarray]) -> str:
    """``metrics.csv``: episode, return, success, length, the learner's metrics, behaviour, env_steps."""
    names = metric_names(cols)
    out = io.StringIO()
    w = csv.writer(out)
    w.writerow(["episode", "return", "success", "length", *names, "behaviour", "env_steps"])
    for i in range(len(cols["episode"])):
        w.writerow([int(cols["episode"][i]), f"{cols['return'][i]:.6g}", int(cols["success"][i]),
                    int(cols["length"][i]), *(f"{cols[k][i]:.6g}" for k in names),
                    "pd" if cols["expert"][i] > 0 else "rl", int(cols["env_steps"][i])])
    return out.getvalue()


def read_metrics(path: str) -> dict[str, np.ndarray]:
    """``metrics.csv`` as numpy columns (behaviour as 1 = expert, 0 = learner)."""
    with open(path) as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        names = [k for k in reader.fieldnames if k != "behaviour"]
    cols = {k: np.array([float(r[k]) for r in rows]) for k in names}
    cols["expert"] = np.array([r["behaviour"] == "pd" for r in rows], float)
    return cols


def prepare_run_dir(out: str, config: TrainConfig, resume: bool, overwrite: bool) -> bool:
    """Check/prepare ``out``; returns True when resuming from a checkpoint there."""
    if resume and overwrite:
        raise RunDirError("--resume and --overwrite exclude each other")
    if os.path.exists(out) and not os.path.isdir(out):
        raise RunDirError(f"--out {out} exists and is not a directory")
    entries = os.listdir(out) if os.path.isdir(out) else []
    if resume:
        if not os.path.exists(os.path.join(out, CHECKPOINT_FILE)):
            raise RunDirError(f"--resume: no {CHECKPOINT_FILE} in {out}")
        saved = config_mod.from_dict(json.load(open(os.path.join(out, CONFIG_FILE))))
        diff = [k for k, v in saved.to_dict().items() if v != config.to_dict()[k] and k != "chunk_episodes"]
        if diff:
            raise RunDirError(f"--resume: config differs from the run in {out} in {', '.join(diff)}; "
                              "resume with the same settings (or none)")
        return True
    if entries and not overwrite:
        raise RunDirError(f"--out {out} is not empty; pass --resume to continue it or --overwrite to replace it")
    os.makedirs(out, exist_ok=True)
    if overwrite:
        for name in RUN_FILES + ("returns.png", "losses.png"):
            p = os.path.join(out, name)
            if os.path.exists(p):
                os.remove(p)
    return False


@dataclass
class Compiled:
    init: object
    run_blocks: object
    compile_s: float


def compile_run(config: TrainConfig, hp) -> Compiled:
    """AOT-compile ``init`` and the chunk runner for ``config`` (donating the state buffers)."""
    init, run_blocks, _ = make_train(config)
    key = jax.random.PRNGKey(config.seed)
    t0 = time.perf_counter()
    init_c = jax.jit(init).lower(key, hp).compile()
    state_shape = jax.eval_shape(init, key, hp)
    run_c = jax.jit(run_blocks, donate_argnums=0).lower(state_shape, hp, jnp.int32(1)).compile()
    return Compiled(init=init_c, run_blocks=run_c, compile_s=time.perf_counter() - t0)


def _postfix(cols) -> dict:
    if len(cols["episode"]) == 0:
        return {}
    last = slice(-100, None)
    out = {"succ100": f"{cols['success'][last].mean():.2f}", "ret100": f"{cols['return'][last].mean():.1f}"}
    for k in metric_names(cols):
        v = cols[k][last]
        out[k] = f"{np.nanmean(v):.3g}" if np.isfinite(v).any() else "-"
    return out | {"phase": "pd" if cols["expert"][-1] > 0 else "rl"}


def summarise(config: TrainConfig, ts: TrainState, cols, wall_s: float, compile_s: float,
              preset: str | None = None) -> dict:
    succ = cols["success"]
    expert = cols["expert"] > 0
    named = {} if preset is None else {"preset": preset,
                                       "differs_from_preset": config_mod.differs_from_preset(config, preset)}
    return {
        **named,
        "episodes": int(len(cols["episode"])),
        "env_steps": int(ts.env_steps),
        "updates": int(ts.agent.updates),
        "wall_s": round(wall_s, 3),
        "compile_s": round(compile_s, 3),
        "run_s": round(wall_s - compile_s, 3),
        "env_steps_per_s": round(int(ts.env_steps) / max(wall_s - compile_s, 1e-9), 1),
        "updates_per_s": round(int(ts.agent.updates) / max(wall_s - compile_s, 1e-9), 1),
        "success_rate_last_500": float(succ[-500:].mean()) if len(succ) else 0.0,
        "success_rate_all": float(succ.mean()) if len(succ) else 0.0,
        "success_rate_expert": float(succ[expert].mean()) if expert.any() else None,
        "success_rate_learner": float(succ[~expert].mean()) if (~expert).any() else None,
        "first_learner_success_episode": (int(cols["episode"][(~expert) & (succ > 0)][0])
                                          if ((~expert) & (succ > 0)).any() else None),
        "seed": config.seed,
        "num_envs": config.num_envs,
        "devices": [str(d) for d in jax.devices()],
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "machine": platform.machine(),
        "jax": jax.__version__,
    }


def run_training(config: TrainConfig, out: str | None, resume: bool = False, overwrite: bool = False,
                 progress: bool = True, stop_after_chunks: int | None = None,
                 preset: str | None = None) -> tuple[TrainState, dict]:
    """Train ``config``, writing the run to ``out`` (None: in memory only). Returns (state, summary).

    ``stop_after_chunks`` ends the run early after that many chunks (as an interruption would), leaving
    a resumable checkpoint; used by the resume tests. ``preset``: the name of the preset the config
    started from, recorded in ``config.json`` and ``summary.json`` (with the fields that differ from it).
    """
    from tqdm.auto import tqdm

    t_start = time.perf_counter()
    resuming = prepare_run_dir(out, config, resume, overwrite) if out else False
    hp = config_mod.hyperparams(config)
    comp = compile_run(config, hp)
    prior_wall = prior_compile = 0.0
    if resuming:
        template = jax.eval_shape(make_train(config)[0], jax.random.PRNGKey(config.seed), hp)  # not comp.init: compiled
        template = jax.tree_util.tree_map(lambda s: np.zeros(s.shape, s.dtype), template)
        ts = checkpoint.load(os.path.join(out, CHECKPOINT_FILE), template)
        ts = jax.device_put(ts)
        prev = json.load(open(os.path.join(out, SUMMARY_FILE))) if os.path.exists(os.path.join(out, SUMMARY_FILE)) else {}
        prior_wall, prior_compile = prev.get("wall_s", 0.0), prev.get("compile_s", 0.0)
    else:
        ts = comp.init(jax.random.PRNGKey(config.seed), hp)
        if out:
            _write_atomic(os.path.join(out, CONFIG_FILE),
                          json.dumps(config_mod.with_preset(config, preset), indent=2) + "\n")

    episodes_per_block = BLOCK_STEPS * config.num_envs / 90.0  # first guess, refined as we go
    bar = tqdm(total=config.episodes, initial=int(ts.completed), unit="ep", disable=not progress,
               dynamic_ncols=True, desc="train")
    chunks = 0
    while int(ts.completed) < config.episodes:
        before = int(ts.completed)
        blocks = max(1, int(config.chunk_episodes / max(episodes_per_block, 1e-3)))
        ts = comp.run_blocks(ts, hp, jnp.int32(blocks))
        done_now = int(ts.completed)
        episodes_per_block = max((done_now - before) / blocks, 1e-3)
        cols = episode_log(ts)
        bar.update(done_now - before)
        bar.set_postfix(_postfix(cols), refresh=False)
        chunks += 1
        if out:
            _write_atomic(os.path.join(out, METRICS_FILE), metrics_csv(cols))
            save_checkpoint(os.path.join(out, CHECKPOINT_FILE), ts, config)
            summary = summarise(config, ts, cols, prior_wall + time.perf_counter() - t_start,
                                prior_compile + comp.compile_s, preset)
            _write_atomic(os.path.join(out, SUMMARY_FILE), json.dumps(summary, indent=2) + "\n")
        if stop_after_chunks is not None and chunks >= stop_after_chunks:
            break
    bar.close()
    jax.block_until_ready(ts)
    cols = episode_log(ts)
    summary = summarise(config, ts, cols, prior_wall + time.perf_counter() - t_start, prior_compile + comp.compile_s,
                        preset)
    if out:
        _write_atomic(os.path.join(out, SUMMARY_FILE), json.dumps(summary, indent=2) + "\n")
        from maritime_jax.viz import curves

        curves.plot_training(cols, out, title=f"{config.algo.upper()}, {config.pd_episodes} expert episodes, "
                                              f"seed {config.seed}", metrics=metric_names(cols))
    return ts, summary


def save_checkpoint(path: str, ts: TrainState, config: TrainConfig) -> None:
    checkpoint.save(path, ts, meta={"completed": int(ts.completed), "config": config.to_dict()},
                    trim={_BUFFER_KEY: int(ts.buffer.size) if int(ts.buffer.size) < config.buffer_size else config.buffer_size})


def load_config(run_dir: str) -> TrainConfig:
    """The :class:`TrainConfig` of a run directory (its ``vessel`` is the vessel the run trained)."""
    cfg_path = os.path.join(run_dir, CONFIG_FILE)
    ckpt_path = os.path.join(run_dir, CHECKPOINT_FILE)
    if not os.path.isfile(cfg_path) or not os.path.isfile(ckpt_path):
        raise RunDirError(f"{run_dir} is not a training run (needs {CONFIG_FILE} and {CHECKPOINT_FILE})")
    return config_mod.from_dict(json.load(open(cfg_path)))


def load_run(run_dir: str) -> tuple[TrainConfig, TrainState]:
    """Config and final state of a run directory."""
    ckpt_path = os.path.join(run_dir, CHECKPOINT_FILE)
    config = load_config(run_dir)
    init, _, _ = make_train(config)
    hp = config_mod.hyperparams(config)
    shapes = jax.eval_shape(init, jax.random.PRNGKey(config.seed), hp)
    template = jax.tree_util.tree_map(lambda s: np.zeros(s.shape, s.dtype), shapes)
    return config, checkpoint.load(ckpt_path, template)


def load_policy(run_dir: str):
    """``(actor_apply, actor_params)`` of a run: ``actor_apply(params, obs (..., 4)) -> action (...,)``.

    The learner's deterministic policy (no exploration), whatever ``config.algo``.
    """
    config, ts = load_run(run_dir)
    learner = learner_mod.make(config)

    def actor_apply(params, obs):
        return learner.actor_apply(params, obs)[..., 0]

    return actor_apply, jax.device_put(learner.policy(ts.agent))
