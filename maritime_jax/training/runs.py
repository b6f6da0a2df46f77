"""A training run on disk: compile once, run in chunks with a progress bar, write metrics and checkpoints.

Directory layout of a run (``maritime-jax train --out DIR``; directory policy: :mod:`.records`):

- ``config.json``: the :class:`~maritime_jax.training.config.TrainConfig` and the name of the preset it
  started from (``"preset"``).
- ``metrics.csv``: one row per finished episode (return, success, length, the learner's metrics,
  behaviour, env steps).
- ``checkpoint.npz``: the whole :class:`~maritime_jax.training.loop.TrainState` (params, optimiser states,
  replay buffer, RNG, counters), written atomically after every chunk, before the metrics and summary;
  ``--resume`` continues from it (even after ``kill -9``) and gives the same result as an
  uninterrupted run on the same machine. A resume takes the saved config: only
  :data:`RESULT_NEUTRAL` fields may change (:func:`resume_config`).
- ``summary.json``: wall and compile time, whether the persistent compile cache served the programs
  (``compile_cache``), counts, success rates, the preset and where the config differs from it, the
  machine (``host``); ``returns.png``, ``losses.png``.
- ``tensorboard/``: TensorBoard event files, flushed every chunk (:mod:`.tensorboard`).

Every file of a run is read through :mod:`maritime_jax.files`: a damaged one is a one-line error.

The chunking is only for the Python side: ``run_blocks`` is the same compiled program whatever the
chunk, and the blocks it runs are a deterministic function of the state.
"""

from __future__ import annotations

import csv
import io
import os
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from maritime_jax import files, host
from maritime_jax.training import checkpoint, chunks, guards, records
from maritime_jax.training import config as config_mod
from maritime_jax.training import presets
from maritime_jax.training import target as target_mod
from maritime_jax.agents import learner as learner_mod
from maritime_jax.training.config import TrainConfig
from maritime_jax.training.episodes import episode_log, metric_names  # noqa: F401 (public here too)
from maritime_jax.training.loop import TrainState, deployed_policy, make_train
from maritime_jax.training.records import CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, SUMMARY_FILE

RUN_FILES = (CONFIG_FILE, METRICS_FILE, CHECKPOINT_FILE, SUMMARY_FILE, "returns.png", "losses.png", "tensorboard")
RESULT_NEUTRAL = ("chunk_episodes",)
"""Config fields a resume may change: they never change results."""
_BUFFER_KEY = ".buffer.data"


class RunDirError(records.RecordError):
    """The output directory cannot be used as asked (exists, not a run, config mismatch, unreadable files)."""


def metrics_columns(names) -> tuple[str, ...]:
    """``metrics.csv``'s header: episode, return, success, length, the learner's metrics, behaviour, env_steps."""
    return ("episode", "return", "success", "length", *names, "behaviour", "env_steps")


def metrics_rows(cols: dict[str, np.ndarray], names=None) -> list[list]:
    """The :func:`metrics_columns` cells of every finished episode of :func:`episode_log` columns;
    ``names``: the metric columns (default the learner's own; a name it does not log is an empty cell)."""
    names = metric_names(cols) if names is None else names
    return [[int(cols["episode"][i]), f"{cols['return'][i]:.6g}", int(cols["success"][i]), int(cols["length"][i]),
             *(f"{cols[k][i]:.6g}" if k in cols else "" for k in names), "pd" if cols["expert"][i] > 0 else "rl",
             int(cols["env_steps"][i])] for i in range(len(cols["episode"]))]


def metrics_csv(cols: dict[str, np.ndarray]) -> str:
    return records.csv_text(metrics_columns(metric_names(cols)), metrics_rows(cols))


def read_metrics(path: str) -> dict[str, np.ndarray]:
    """``metrics.csv`` as numpy columns (behaviour as 1 = expert, 0 = learner); one-line ``ValueError`` if bad."""
    try:
        rows = list(csv.reader(io.StringIO(files.read_text(path, "metrics file"), newline="")))
    except csv.Error as e:
        raise ValueError(f"{path}: not a metrics file ({files.one_line(e)[:100]})") from None
    head = tuple(rows[0]) if rows else ()
    if len(head) < 6 or head != metrics_columns(head[4:-2]) or len(set(head)) != len(head):
        raise ValueError(f"{path}: not a metrics file (expected the header {','.join(metrics_columns(['...']))})")
    b = head.index("behaviour")
    numeric = [k for k in head if k != "behaviour"]
    cols = {k: np.empty(len(rows) - 1) for k in numeric + ["expert"]}
    for n, r in enumerate(rows[1:]):
        try:
            if len(r) != len(head) or r[b] not in ("pd", "rl"):
                raise ValueError
            for i, k in enumerate(head):
                if i != b:
                    cols[k][n] = float(r[i])
        except ValueError:
            raise ValueError(f"{path} line {n + 2}: expected {len(head)} cells ({','.join(head)})") from None
        cols["expert"][n] = r[b] == "pd"
    return cols


def read_config(path: str, with_preset: bool = False):
    """The :class:`TrainConfig` of a ``config.json`` (one-line ``ValueError`` naming the file and field);
    ``with_preset``: ``(config, preset name or None)``."""
    data = files.read_json(path, "run config")
    try:
        config = config_mod.from_dict(data)
        preset = data.get("preset")
        if preset is not None:
            presets.check_preset_name(preset)
    except ValueError as e:
        raise ValueError(f"run config {path}: {e}") from None
    return (config, preset) if with_preset else config


def _diff(saved: TrainConfig, given: dict) -> list[str]:
    return [k for k, v in given.items() if k not in RESULT_NEUTRAL and v != getattr(saved, k)]


def check_resume(out: str, saved: TrainConfig, given: dict, flags: bool = False, what: str = "run") -> None:
    """``RunDirError`` naming the fields of ``given`` (field -> value) that differ from ``saved``.

    Only :data:`RESULT_NEUTRAL` fields may differ. ``flags``: the values came from command-line flags
    (the message then says to omit them); ``what``: "run" or "sweep".
    """
    diff = _diff(saved, given)
    if diff:
        shown = "; ".join(f"{k}: {what} {_show(getattr(saved, k))}, given {_show(given[k])}" for k in diff)
        how = f"omit those flags to keep the {what}'s values" if flags else f"resume with the {what}'s config"
        raise RunDirError(f"--resume: config differs from the {what} in {out} in {', '.join(diff)} ({shown}); "
                          f"{how} (only {', '.join(RESULT_NEUTRAL)} may change)")


def _show(v) -> str:
    return "x".join(map(str, v)) if isinstance(v, tuple) else str(v)


def check_preset(out: str, saved: str | None, given: str | None, what: str = "run") -> None:
    """``RunDirError`` when a ``--preset`` given on resume is not the one the run started from."""
    if given is not None and given != (saved or presets.DEFAULT_PRESET):
        raise RunDirError(f"--resume: --preset {given} differs from the {what} in {out} (preset "
                          f"{saved or presets.DEFAULT_PRESET}); omit it to keep the {what}'s")


def resume_config(out: str, changes: dict, preset: str | None = None) -> tuple[TrainConfig, str | None]:
    """``(config, preset)`` to resume the run in ``out`` with: its saved config and preset name, with
    the explicitly given ``changes`` (field -> value) allowed only in :data:`RESULT_NEUTRAL` fields and
    a given ``preset`` only if it is the run's (``RunDirError`` naming what differs)."""
    records.prepare_dir(out, RUN_FILES, resume=True, needs=(CHECKPOINT_FILE, CONFIG_FILE))
    _refuse_sweep(out)
    try:
        saved, saved_preset = read_config(os.path.join(out, CONFIG_FILE), with_preset=True)
    except ValueError as e:
        raise RunDirError(str(e)) from None
    check_preset(out, saved_preset, preset)
    check_resume(out, saved, changes, flags=True)
    return saved.replace(**{k: v for k, v in changes.items() if k in RESULT_NEUTRAL}), saved_preset


def prepare_run_dir(out: str, config: TrainConfig, resume: bool, overwrite: bool) -> records.OutDir:
    """Check/prepare ``out`` (:func:`records.open_dir`; commit it once the new run's first files are
    written, roll it back on failure); on resume ``config`` must be the run's."""
    outdir = records.open_dir(out, RUN_FILES, resume=resume, overwrite=overwrite,
                              needs=(CHECKPOINT_FILE, CONFIG_FILE),
                              hint="pass --resume to continue it or --overwrite to replace it")
    if outdir.resuming:
        _refuse_sweep(out)
        try:
            saved = read_config(os.path.join(out, CONFIG_FILE))
        except ValueError as e:
            raise RunDirError(str(e)) from None
        check_resume(out, saved, {k: getattr(config, k) for k in config_mod.FIELDS})
    return outdir


def _refuse_sweep(out: str) -> None:
    """``RunDirError`` pointing to ``sweep --resume`` when ``out`` is a sweep directory."""
    try:
        data = files.read_json(os.path.join(out, CONFIG_FILE), "run config")
    except ValueError:
        return  # read_config names the problem
    if isinstance(data, dict) and "base" in data and "grid" in data:
        raise RunDirError(f"--resume: {out} is a sweep directory; continue it with "
                          f"'maritime-jax sweep --resume --out {out}'")


@dataclass
class Compiled:
    init: object
    run_blocks: object
    timing: records.CompileTiming

    @property
    def compile_s(self) -> float:
        return self.timing.seconds


def compile_run(config: TrainConfig, hp) -> Compiled:
    """AOT-compile ``init`` and the chunk runner for ``config`` (donating the state buffers)."""
    init, run_blocks, _ = make_train(config)
    key = jax.random.PRNGKey(config.seed)
    with records.timed_compile() as timing:
        init_c = records.aot_compile(init, key, hp)
        run_c = records.aot_compile(run_blocks, init_c.out_info, hp, jnp.int32(1), donate_argnums=0)
    return Compiled(init=init_c, run_blocks=run_c, timing=timing)


def _postfix(cols) -> dict:
    if len(cols["episode"]) == 0:
        return {}
    last = slice(-100, None)
    out = {"succ100": f"{cols['success'][last].mean():.2f}", "ret100": f"{cols['return'][last].mean():.1f}"}
    for k in metric_names(cols):
        v = cols[k][last]
        out[k] = f"{np.nanmean(v):.3g}" if np.isfinite(v).any() else "-"
    return out | {"phase": "pd" if cols["expert"][-1] > 0 else "rl"}


def summarise(config: TrainConfig, ts: TrainState, cols, wall_s: float, timing: records.CompileTiming,
              preset: str | None = None, time_to_target_s: float | None = None) -> dict:
    """``summary.json``: counts, times, success rates, the target's record (where the run has one: the
    episodes, env steps and wall time ``time_to_target_s`` at which it was met), the preset, the compile
    cache's events, the machine."""
    run_s = max(wall_s - timing.seconds, 1e-9)
    named = {} if preset is None else {"preset": preset,
                                       "differs_from_preset": presets.differs_from_preset(config, preset)}
    return {
        **named,
        "episodes": int(len(cols["episode"])),
        "env_steps": int(ts.env_steps),
        "updates": int(ts.agent.updates),
        "wall_s": round(wall_s, 3),
        **timing.record(),
        "run_s": round(wall_s - timing.seconds, 3),
        "env_steps_per_s": round(int(ts.env_steps) / run_s, 1),
        "updates_per_s": round(int(ts.agent.updates) / run_s, 1),
        **records.success_stats(cols),
        **target_mod.summary(ts.target, time_to_target_s),
        "seed": config.seed,
        "num_envs": config.num_envs,
        "host": host.machine_info(),
    }


def _prior_timing(out: str) -> tuple[float, records.CompileTiming, float | None]:
    """Wall and compile time of the earlier sessions of a resumed run, and the wall time at which its
    target was met if it was (from its ``summary.json``)."""
    path = os.path.join(out, SUMMARY_FILE)
    if not os.path.exists(path):
        return 0.0, records.CompileTiming(), None
    try:
        prev = files.read_json(path, "run summary")
        if not isinstance(prev, dict):
            raise ValueError(f"run summary {path}: expected a JSON object")
        wall = files.finite_number(prev.get("wall_s", 0.0), f"run summary {path}: wall_s")
        comp = files.finite_number(prev.get("compile_s", 0.0), f"run summary {path}: compile_s")
        met_s = prev.get("time_to_target_s")
        met_s = None if met_s is None else files.finite_number(met_s, f"run summary {path}: time_to_target_s")
    except ValueError as e:
        raise RunDirError(str(e)) from None
    return wall, records.CompileTiming(seconds=comp), met_s


def _load_state(out: str, config: TrainConfig, hp) -> TrainState:
    template = jax.eval_shape(make_train(config)[0], jax.random.PRNGKey(config.seed), hp)
    path = os.path.join(out, CHECKPOINT_FILE)
    try:
        ts = checkpoint.load(path, template)
    except ValueError as e:
        raise RunDirError(str(e)) from None
    bad = guards.nonfinite_leaves(ts.agent)
    if bad:
        raise RunDirError(f"checkpoint {path} holds non-finite parameters ({bad[0]}): the run diverged; "
                          "train it again with smaller learning rates")
    return ts


def _bar_callback(bar) -> chunks.ProgressFn:
    """Advance the progress bar by the chunk's episodes; its postfix from the chunk's episode log."""
    def on_chunk(chunk: chunks.Chunk) -> None:
        bar.update(int(chunk.completed[0] - chunk.previous[0]))
        bar.set_postfix(_postfix(chunk.metrics), refresh=False)

    return on_chunk


def _files_callback(outdir: records.OutDir, config: TrainConfig, summary_now) -> chunks.ProgressFn:
    """Write the run's checkpoint, then ``metrics.csv`` and ``summary.json``, after every chunk: the
    metrics and summary never run ahead of the state a resume starts from. The first chunk, once it
    is ready to write, commits ``outdir`` (a replaced run's files are deleted only then)."""
    out = outdir.out

    def on_chunk(chunk: chunks.Chunk) -> None:
        outdir.commit()
        save_checkpoint(os.path.join(out, CHECKPOINT_FILE), chunk.state, config)
        files.write_atomic(os.path.join(out, METRICS_FILE), metrics_csv(chunk.metrics))
        files.write_json(os.path.join(out, SUMMARY_FILE), summary_now(chunk.state, chunk.metrics))

    return on_chunk


def _start(config: TrainConfig, outdir: records.OutDir | None, preset: str | None):
    """``(compiled, state, hp, prior wall time, timing, target times)`` of a fresh or resumed run (a
    resumed state is validated before anything compiles; compiled is None when it had finished)."""
    resuming = outdir is not None and outdir.resuming
    out = outdir.out if outdir is not None else None
    hp = config_mod.hyperparams(config)
    prior_wall, timing, met_s = _prior_timing(out) if resuming else (0.0, records.CompileTiming(), None)
    ts = jax.device_put(_load_state(out, config, hp)) if resuming else None
    if ts is not None and _finished(config, ts):
        return None, ts, hp, prior_wall, timing, None
    comp = compile_run(config, hp)
    timing += comp.timing
    if ts is None:
        ts = comp.init(jax.random.PRNGKey(config.seed), hp)
        if out:
            files.write_json(os.path.join(out, CONFIG_FILE), presets.with_preset(config, preset))
    return comp, ts, hp, prior_wall, timing, target_mod.FirstTime({} if met_s is None else {0: met_s})


def _finished(config: TrainConfig, ts: TrainState) -> bool:
    """Whether the run has trained all its episodes (or met its target)."""
    return int(target_mod.done_episodes(ts.completed, target_mod.met(ts.target), config.episodes)) >= config.episodes


def _select_policy(config: TrainConfig, ts: TrainState, out: str | None, summary: dict, progress: bool):
    """Run the policy selection of a finished run that keeps snapshots and has not selected yet: record the
    chosen slot in the state (and its checkpoint) and the scores in a new summary (``summary["selection"]``;
    the caller writes it). Without a selection to run, returns ``ts`` and ``summary`` themselves."""
    from maritime_jax.training import selection

    if ts.snapshots is None or int(ts.snapshots.selected) >= 0 or not _finished(config, ts):
        return ts, summary
    cases, vessel = selection.setup(config)
    host_snaps = jax.device_get(ts.snapshots)
    last = jax.device_get(deployed_policy(learner_mod.make(config), ts))
    if progress:
        print(f"policy selection: {len(selection.candidates(host_snaps.at, int(ts.completed), config.pd_episodes)) + 1}"
              f" policies on {cases.num_cases} validation runs", flush=True)
    t0 = time.perf_counter()
    slot, rec = selection.select(config, host_snaps.at, host_snaps.params, last, int(ts.completed), cases, vessel)
    rec["seconds"] = round(time.perf_counter() - t0, 3)
    ts = ts.replace(snapshots=ts.snapshots.replace(selected=jnp.asarray(slot, jnp.int32)))
    summary = {**summary, "wall_s": round(summary["wall_s"] + rec["seconds"], 3),
               "selection": {**selection.describe(config), **rec}}
    if out:
        save_checkpoint(os.path.join(out, CHECKPOINT_FILE), ts, config)
    return ts, summary


def _tensorboard_callback(tb, wall_now) -> chunks.ProgressFn:
    """Log the chunk's episodes to the run's TensorBoard event files (before its checkpoint is written)."""
    def on_chunk(chunk: chunks.Chunk) -> None:
        tb.on_chunk(chunk.metrics, int(chunk.state.env_steps), wall_now())

    return on_chunk


def run_training(config: TrainConfig, out: str | None, resume: bool = False, overwrite: bool = False,
                 progress: bool = True, stop_after_chunks: int | None = None,
                 preset: str | None = None, progress_fn: chunks.ProgressFn | None = None,
                 tensorboard: bool = True) -> tuple[TrainState, dict]:
    """Train ``config``, writing the run to ``out`` (None: in memory only). Returns (state, summary).

    ``resume``: continue the run in ``out`` from its checkpoint; ``config`` must equal the run's
    (except :data:`RESULT_NEUTRAL` fields; :func:`resume_config` builds it from explicit changes).
    Every file of ``out`` is checked before anything is written. ``stop_after_chunks`` ends the run
    early after that many chunks (as an interruption would), leaving a resumable checkpoint.
    ``preset``: the name of the preset the config started from, recorded in ``config.json`` and
    ``summary.json`` (with the fields that differ from it). ``progress_fn``: called after every chunk
    with its :class:`~maritime_jax.training.chunks.Chunk` (``metrics``: the episode log's columns),
    after the progress bar and the run's files; returning True stops the run there. ``tensorboard``:
    write TensorBoard event files into ``out/tensorboard`` (:mod:`.tensorboard`).
    """
    guards.check_fits(config)
    outdir = prepare_run_dir(out, config, resume, overwrite) if out else None
    try:
        result = _train(config, outdir, progress, stop_after_chunks, preset, progress_fn, tensorboard)
    except BaseException:
        if outdir is not None:
            outdir.rollback()  # before the first chunk's files: the old run (or no directory) is back
        raise
    if outdir is not None:
        outdir.commit()
    return result


def _completed_summary(out: str | None, ts: TrainState, config: TrainConfig, preset: str | None) -> dict:
    """The summary of a resumed run that had already finished: its ``summary.json`` (nothing rewritten)."""
    path = os.path.join(out, SUMMARY_FILE)
    try:
        summary = files.read_json(path, "run summary") if os.path.exists(path) else None
    except ValueError as e:
        raise RunDirError(str(e)) from None
    if not isinstance(summary, dict):
        summary = summarise(config, ts, episode_log(ts), 0.0, records.CompileTiming(), preset)
    return summary


def _kept_text(outdir: records.OutDir | None) -> str:
    if outdir is None:
        return "nothing was written"
    if outdir.committed:
        return f"{outdir.out} keeps the checkpoint of its last finite chunk (--overwrite replaces it)"
    return f"{outdir.out} is left as it was" if outdir.aside or outdir.resuming else "nothing was written"


def _train(config, outdir, progress, stop_after_chunks, preset, progress_fn, tensorboard):
    from tqdm.auto import tqdm

    from maritime_jax.training import tensorboard as tb_log

    t_start = time.perf_counter()
    out = outdir.out if outdir is not None else None
    comp, ts, hp, prior_wall, timing, met_at = _start(config, outdir, preset)
    if comp is None:
        done = _completed_summary(out, ts, config, preset)
        ts, summary = _select_policy(config, ts, out, done, progress)
        if out and summary is not done:  # it selected in this call: the summary gains its record
            files.write_json(os.path.join(out, SUMMARY_FILE), summary)
        return ts, summary
    resuming = outdir is not None and outdir.resuming

    def wall_now():
        return prior_wall + time.perf_counter() - t_start

    def summary_now(state, cols):  # the first chunk callback records when the target was met
        return summarise(config, state, cols, wall_now(), timing, preset, met_at.times.get(0))

    tb = tb_log.for_run(out if tensorboard else None, config, preset, ts if resuming else None, wall_now())
    guard = guards.divergence_guard(
        lambda: _kept_text(outdir), "train again with smaller learning rates (--actor-lr, --critic-lr) or "
                                    "another --seed")
    bar = tqdm(total=config.episodes, initial=int(ts.completed), unit="ep", disable=not progress,
               dynamic_ncols=True, desc="train")
    ts = chunks.run_chunks(
        lambda state, blocks: comp.run_blocks(state, hp, jnp.int32(blocks)), ts, episodes=config.episodes,
        chunk_episodes=config.chunk_episodes, episodes_per_block=chunks.first_guess(config.num_envs),
        completed=lambda state: target_mod.done_episodes(state.completed, target_mod.met(state.target),
                                                         config.episodes),
        metrics_fn=episode_log,
        progress_fn=chunks.compose(lambda chunk: met_at.see(target_mod.met(chunk.state.target), [0], wall_now()),
                                   _bar_callback(bar), guard, _tensorboard_callback(tb, wall_now) if tb else None,
                                   _files_callback(outdir, config, summary_now) if out else None, progress_fn,
                                   chunks.stop_after(stop_after_chunks)))
    bar.close()
    jax.block_until_ready(ts)
    cols = episode_log(ts)
    ts, summary = _select_policy(config, ts, out, summary_now(ts, cols), progress)
    if out:
        files.write_json(os.path.join(out, SUMMARY_FILE), summary)
        from maritime_jax.viz import curves

        if tb:
            tb.close(cols)
        curves.plot_training(cols, out, title=f"{config.algo.upper()}, {config.pd_episodes} expert episodes, "
                                              f"seed {config.seed}", metrics=metric_names(cols))
    return ts, summary


def save_checkpoint(path: str, ts: TrainState, config: TrainConfig) -> None:
    checkpoint.save(path, ts, meta={"completed": int(ts.completed), "config": config.to_dict()},
                    trim={_BUFFER_KEY: min(int(ts.buffer.size), config.buffer_size)})


def load_config(run_dir: str) -> TrainConfig:
    """The :class:`TrainConfig` of a run directory (its ``vessel`` is the vessel the run trained);
    ``RunDirError`` (one line) if it is not a readable run."""
    cfg_path = os.path.join(run_dir, CONFIG_FILE)
    ckpt_path = os.path.join(run_dir, CHECKPOINT_FILE)
    if not os.path.isfile(cfg_path) or not os.path.isfile(ckpt_path):
        raise RunDirError(f"{run_dir} is not a training run (needs {CONFIG_FILE} and {CHECKPOINT_FILE})")
    try:
        return read_config(cfg_path)
    except ValueError as e:
        raise RunDirError(str(e)) from None


def load_run(run_dir: str) -> tuple[TrainConfig, TrainState]:
    """Config and final state of a run directory (``RunDirError``, one line, if it is not a readable run)."""
    config = load_config(run_dir)
    return config, _load_state(run_dir, config, config_mod.hyperparams(config))


def load_policy(run_dir: str):
    """``(actor_apply, actor_params)`` of a run: ``actor_apply(params, obs (..., 4)) -> action (...,)``.

    The learner's deterministic policy (no exploration), whatever ``config.algo``: the parameters the run
    deploys (:func:`~maritime_jax.training.loop.deployed_policy`).
    """
    config, ts = load_run(run_dir)
    return learner_mod.policy_apply(config), jax.device_put(deployed_policy(learner_mod.make(config), ts))
