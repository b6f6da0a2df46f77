"""The sweep driver: compile every group, train each through the host chunk loop, evaluate, report.

:func:`run_sweep` is the entry point. Each group is trained by a :class:`_GroupTraining` through
:func:`maritime_jax.training.chunks.run_chunks`; after every chunk its callbacks update the progress
bar, compact the batch when that pays, and write the checkpoint (:mod:`.state`).
"""

from __future__ import annotations

import os
import time
from typing import Sequence

import numpy as np

from maritime_jax import host
from maritime_jax.training import chunks
from maritime_jax.training import presets
from maritime_jax.training import target as target_mod
from maritime_jax.training.config import TrainConfig
from maritime_jax.training.sweep.grid import (
    DEFAULT_EVAL_PATHS, STATIC_FIELDS, SweepError, format_value, group_members, make_members, member_keys,
    stack_hyperparams,
)
from maritime_jax.training.sweep.report import (
    SweepResult, build_summary, evaluate_members, last_success, member_cols, write_outputs,
)
from maritime_jax.training.sweep.runner import (
    RUNNERS, get_runner, member_layout, padded_members, runner_key, to_host, tree_to_host,
)
from maritime_jax.training.sweep import state as state_mod
from maritime_jax.training.sweep.state import CHECKPOINT_FILE, Batch, Progress


class _SweepRun:
    """One session of :func:`run_sweep`: trains the groups from a starting point, checkpointing each chunk."""

    def __init__(self, members, groups, base, devices, vmap_width, compact, out, writer, log, prog, bar):
        self.members, self.groups, self.base, self.devices = members, groups, base, devices
        self.vmap_width, self.compact, self.out, self.writer, self.log = vmap_width, compact, out, writer, log
        self.prog, self.bar = prog, bar
        self.tb = None  # a tensorboard.SweepLogger when event files are written
        self.outdir = None  # the records.OutDir of the sweep directory (process 0)
        self.t_start = time.perf_counter()
        self.progress_eps = {i: c["completed"] for i, c in prog.counters.items()}
        self.succ100: dict[int, float] = {i: float(last_success(prog.logs[i][None], prog.fields[i])[0])
                                          for i in prog.counters}

    def runner(self, cfg, n):
        """The group runner for ``n`` members of ``cfg`` and its compile time (0 when it was cached)."""
        key_known = runner_key(cfg, n, self.devices, self.vmap_width) in RUNNERS
        r = get_runner(cfg, n, self.devices, self.vmap_width)
        if not key_known:
            self.prog.timing += r.timing
        return r, (r.compile_s if not key_known else 0.0)

    def checkpoint(self, next_group: int, batch: Batch | None) -> None:
        if self.out and self.writer:
            if self.outdir is not None:
                self.outdir.commit()  # the first checkpoint is ready: a replaced sweep's files go only now
            state_mod.save_checkpoint(os.path.join(self.out, CHECKPOINT_FILE), self.prog, next_group, batch,
                                      self.prog.wall_s + time.perf_counter() - self.t_start)

    def static_diff(self, cfg) -> dict:
        return {f: format_value(getattr(cfg, f)) for f in STATIC_FIELDS if getattr(cfg, f) != getattr(self.base, f)}

    def show(self, g_i: int, batch: Batch, chunk: chunks.Chunk) -> None:
        """The progress bar: episodes of every member, finished members, success over the last 100."""
        for j, m in enumerate(batch.members):
            self.progress_eps[m.index] = int(chunk.completed[j])
        for j, v in enumerate(last_success(chunk.metrics, chunk.state.log_fields)):
            self.succ100[batch.members[j].index] = float(v)
        self.bar.update(sum(self.progress_eps.values()) - self.bar.n)
        sv = np.array(list(self.succ100.values()))
        done = sum(v >= self.members[i].config.episodes for i, v in self.progress_eps.items())
        self.bar.set_postfix({"group": f"{g_i + 1}/{len(self.groups)}", "finished": f"{done}/{len(self.members)}",
                              "succ100_mean": f"{sv.mean():.2f}", "succ100_min": f"{sv.min():.2f}"}, refresh=False)

    def train_group(self, g_i: int, batch: Batch, runner, compile_s: float) -> None:
        """Train group ``g_i`` from ``batch`` (fresh or resumed) to the end; harvest its members."""
        import jax

        group = _GroupTraining(self, g_i, batch, runner)
        ts = group.start()
        ts = chunks.run_chunks(group.advance, ts, episodes=group.cfg.episodes,
                               chunk_episodes=group.cfg.chunk_episodes, episodes_per_block=batch.eps_per_block,
                               completed=group.completed, metrics_fn=group.member_logs,
                               progress_fn=chunks.compose(group.see_targets, lambda c: self.show(g_i, batch, c),
                                                          group.log_chunk, group.on_chunk))
        jax.block_until_ready(ts)
        self.prog.harvest(batch.members, tree_to_host(ts), range(len(batch.members)))
        full = self.groups[g_i]
        self.prog.groups.append({
            "group": g_i, "members": [m.index for m in full],
            "padded_members": padded_members(len(full), len(self.devices), self.vmap_width),
            "vmap_width": member_layout(len(full), len(self.devices), self.vmap_width)[0],
            "static_overrides": self.static_diff(group.cfg), "compile_s": round(compile_s, 3),
            "run_s": round(time.perf_counter() - group.t_g, 3), "compactions": batch.compactions})
        self.checkpoint(g_i + 1, None)


class _GroupTraining:
    """The chunk loop's view of one group: its runner, hyperparameters and batch, and the per-chunk
    bookkeeping (compaction, checkpoint) of :meth:`on_chunk`."""

    def __init__(self, run: _SweepRun, g_i: int, batch: Batch, runner):
        self.run, self.g_i, self.batch, self.runner = run, g_i, batch, runner
        self.cfg = run.groups[g_i][0].config
        self.t_g = time.perf_counter() - batch.run_s
        self.hp = runner.put(stack_hyperparams([m.config for m in batch.members]))

    def start(self):
        """The batch's training state on the devices: fresh from the members' seeds, or the resumed one."""
        b = self.batch
        if b.state is not None:
            if self.run.tb:
                self.run.tb.start(b.members, b.state, b.run_s)
            return self.runner.put(b.state)
        b.prev, b.eps_per_block = np.zeros(len(b.members)), chunks.first_guess(self.cfg.num_envs)
        return self.runner.init(self.runner.put(member_keys([m.seed for m in b.members])), self.hp)

    def advance(self, ts, blocks: int):
        import jax.numpy as jnp

        return self.runner.run(ts, self.hp, jnp.int32(blocks))

    def completed(self, ts) -> np.ndarray:
        """Episodes done per member (a member that met its target counts as done: it is masked)."""
        n = len(self.batch.members)
        return target_mod.done_episodes(to_host(ts.completed)[:n], self.met_flags(ts), self.cfg.episodes)

    def met_flags(self, ts):
        """Whether each member met its target (False without a target)."""
        return False if ts.target is None else to_host(ts.target.met)[: len(self.batch.members)]

    def see_targets(self, chunk: chunks.Chunk) -> None:
        """Record the sweep's wall time for the members first seen to meet their target in this chunk."""
        if chunk.state.target is not None:
            self.run.prog.met_at.see(self.met_flags(chunk.state), [m.index for m in self.batch.members],
                                     self.run.prog.wall_s + time.perf_counter() - self.run.t_start)

    def member_logs(self, ts) -> np.ndarray:
        return to_host(ts.log)[: len(self.batch.members)]

    def log_chunk(self, chunk: chunks.Chunk) -> None:
        """The chunk's episodes into the members' TensorBoard event files (before any compaction)."""
        if self.run.tb:
            self.run.tb.on_chunk(self.batch.members, chunk.metrics, chunk.state.log_fields,
                                 time.perf_counter() - self.t_g)

    def on_chunk(self, chunk: chunks.Chunk) -> None:
        """Record where the batch stands; unless it has finished, compact it when that pays and write
        the checkpoint."""
        import jax

        b = self.batch
        b.prev, b.eps_per_block = chunk.completed, chunk.episodes_per_block
        if chunk.finished:
            return
        host_state = self.maybe_compact(chunk)
        if host_state is not None:  # compacted: a smaller batch, on a runner for its size
            chunk.replace_state(None)  # the full batch leaves the devices before the smaller one is put
            self.runner = get_runner(self.cfg, len(b.members), self.run.devices, self.run.vmap_width)
            self.hp = self.runner.put(stack_hyperparams([m.config for m in b.members]))
            chunk.replace_state(self.runner.put(host_state))
        elif self.run.out:
            host_state = jax.tree_util.tree_map(lambda a: a[: len(b.members)], tree_to_host(chunk.state))
        if self.run.out:
            b.state, b.run_s = host_state, time.perf_counter() - self.t_g
            self.run.checkpoint(self.g_i, b)
            b.state = None

    def maybe_compact(self, chunk: chunks.Chunk):
        """Compaction: finished members still cost a full vmapped block each; once enough of them are
        done, move the unfinished ones into a smaller batch (one more compilation, cached per size)
        when the time it saves clearly exceeds that compilation. Returns the new batch's host state."""
        import jax

        run, b, cfg = self.run, self.batch, self.cfg
        completed, rates = chunk.completed, chunk.rates
        left = completed < cfg.episodes
        n_left = int(left.sum())
        new_padded = padded_members(n_left, len(run.devices), run.vmap_width)
        if not run.compact or new_padded > self.runner.padded // 2:
            return None
        remaining = float(np.max((cfg.episodes - completed[left]) / np.maximum(rates[left], 1e-3)))
        saved = remaining * (chunk.seconds / chunk.blocks) * (1.0 - new_padded / self.runner.padded)
        cached = runner_key(cfg, n_left, run.devices, run.vmap_width) in RUNNERS
        if not (run.compact == "always" or saved > (0.0 if cached else 2.0 * self.runner.compile_s) + 5.0):
            return None
        host_state = tree_to_host(chunk.state)
        run.prog.harvest(b.members, host_state, np.nonzero(~left)[0])
        keep = np.nonzero(left)[0]
        new_runner, c_s = run.runner(cfg, n_left)
        b.members, b.prev = [b.members[k] for k in keep], completed[keep]
        b.compactions.append({"after_s": round(time.perf_counter() - self.t_g, 3), "members_left": n_left,
                              "padded_members": new_runner.padded, "compile_s": round(c_s, 3),
                              "estimated_saving_s": round(saved, 1)})
        run.log(f"group {self.g_i + 1}: {n_left} member(s) left, compacted to a batch of {new_runner.padded} "
                f"(compile {c_s:.1f} s, estimated saving {saved:.0f} s)")
        return jax.tree_util.tree_map(lambda a: a[keep], host_state)


def _start_session(base, seeds, grid, out, *, eval_paths, devices, vmap_width, compact, progress, overwrite,
                   resume, keep_states, log, preset, tensorboard):
    """The members, groups and :class:`_SweepRun` of a fresh or resumed sweep, and the batch to resume
    (``(session, start group, batch or None)``); the sweep directory is checked first."""
    import jax
    from tqdm.auto import tqdm

    members = make_members(base, seeds, grid)
    groups = group_members(members)
    devices = list(devices) if devices is not None else host.select_devices()
    if compact is None:  # per-block cost grows with the batch on CPU; on accelerators batching is ~free
        compact = devices[0].platform == "cpu"
    writer = jax.process_index() == 0
    if resume and not out:
        raise SweepError("resume needs the sweep directory (out)")
    outdir = None
    if out and writer:
        outdir = state_mod.prepare(out, base, seeds, grid, eval_paths, resume, overwrite, preset)
        resume = outdir.resuming
    ckpt = os.path.join(out, CHECKPOINT_FILE) if out else None
    if resume and os.path.exists(ckpt):
        prog, start, batch = state_mod.load_checkpoint(ckpt, members, groups, keep_states)
    else:
        prog, start, batch = Progress.empty(len(members), keep_states), 0, None
    log(f"sweep: {len(members)} member(s) = {seeds} seed(s) x {max(1, len(members) // seeds)} grid point(s); "
        f"{len(groups)} compiled group(s) (static fields: one compiled call per distinct value); "
        f"{len(devices)} {devices[0].platform} device(s), {jax.process_count()} process(es)"
        + (f"; resuming at group {start + 1}" if resume and start < len(groups) else ""))
    bar = tqdm(total=sum(m.config.episodes for m in members), unit="ep", desc="sweep", smoothing=0.1,
               disable=not (progress and writer), dynamic_ncols=True)
    session = _SweepRun(members, groups, base, devices, vmap_width, compact, out, writer, log, prog, bar)
    session.outdir = outdir
    if out and writer and tensorboard:
        from maritime_jax.training import tensorboard as tb_log

        session.tb = tb_log.SweepLogger(out, tuple(grid))
    bar.update(sum(session.progress_eps.values()))
    return session, start, batch


def _compile_groups(session: _SweepRun, start: int, batch: Batch | None) -> list[tuple]:
    """``[(first batch, runner, compile_s)]`` of every group from ``start``: all compiled before any
    trains, so the progress bar's rate and ETA measure training only."""
    runners = []
    groups, n_dev = session.groups, len(session.devices)
    for g_i in range(start, len(groups)):
        first = batch if batch is not None and g_i == start else Batch(g_i, list(groups[g_i]))
        runner, c_s = session.runner(groups[g_i][0].config, len(first.members))
        runners.append((first, runner, c_s))
        session.log(f"group {g_i + 1}/{len(groups)}: {len(first.members)} member(s) (padded to {runner.padded} "
                    f"over {n_dev} device(s), vmapped {runner.vmap_width} at a time), "
                    f"static {session.static_diff(groups[g_i][0].config) or 'as base'}; compiled in {c_s:.1f} s")
    return runners


def _select_policies(session: _SweepRun) -> dict | None:
    """The policy selection of every member that keeps snapshots (``select_every`` > 0): its deployed
    policy becomes the chosen one. Returns the summary's ``selection`` record (None without one)."""
    from maritime_jax.training import selection

    prog, chosen = session.prog, []
    cases, pd_cache = {}, {}
    for i in sorted(prog.snapshots):
        cfg = session.members[i].config
        key = (cfg.vessel, cfg.select_paths)
        if key not in cases:
            cases[key] = selection.setup(cfg)
            pd_cache[key] = {}
        at, params = prog.snapshots[i]
        slot, rec = selection.select(cfg, at, params, prog.actors[i], prog.counters[i]["completed"], *cases[key],
                                     pd_cache=pd_cache[key])
        if slot < len(at):
            prog.actors[i] = params[slot]
        if prog.states is not None and prog.states[i] is not None:  # keep_states: a state deploys its choice
            st = prog.states[i]
            prog.states[i] = st.replace(snapshots=st.snapshots.replace(selected=np.asarray(slot, np.int32)))
        chosen.append({"member": i, "seed": session.members[i].seed, **rec})
        session.log(f"member {i}: deploys the policy after {rec['chosen_episodes']} episodes, validation score "
                    f"{rec['chosen_score']:.4f} (last iterate {rec['last_score']:.4f})")
    if not chosen:
        return None
    return {**selection.describe(session.base), "members": chosen}


def _finish(session: _SweepRun, seeds, grid, eval_paths, preset, train_wall: float) -> SweepResult:
    """Select each member's policy where it keeps snapshots, evaluate every member (one vmapped call per
    group), build the summary, write the files."""
    prog, members, base = session.prog, session.members, session.base
    t_select = time.perf_counter()
    selected = _select_policies(session)
    select_s = time.perf_counter() - t_select
    if selected is not None:
        selected["seconds"] = round(select_s, 3)
    t_eval = time.perf_counter()
    evals = evaluate_members(members, prog.actors, session.groups, eval_paths)
    eval_s = time.perf_counter() - t_eval
    cols = [member_cols(lg, f) for lg, f in zip(prog.logs, prog.fields)]
    if session.tb:
        session.tb.close(members, cols)
    summary = build_summary(base, seeds, grid, members, cols, prog.counters, evals, eval_paths,
                            wall_s=train_wall + select_s + eval_s, train_wall_s=train_wall, timing=prog.timing,
                            eval_s=eval_s, groups=prog.groups, devices=session.devices, targets=prog.targets)
    if preset is not None:
        summary = {"preset": preset, "base_differs_from_preset": presets.differs_from_preset(base, preset),
                   **summary}
    if selected is not None:
        summary["selection"] = selected
    if session.out and session.writer:
        write_outputs(session.out, members, cols, prog.actors, summary, grid)
        session.log(f"sweep written to {session.out}")
    return SweepResult(members=members, logs=prog.logs, actors=prog.actors, summary=summary, states=prog.states,
                       log_fields=prog.fields)


def run_sweep(base: TrainConfig, seeds: int = 1, grid: dict[str, tuple] | None = None,
              out: str | None = None, *, eval_paths: Sequence[str] = DEFAULT_EVAL_PATHS,
              devices=None, vmap_width: int | None = None, compact=None, progress: bool = True,
              overwrite: bool = False, resume: bool = False, keep_states: bool = False, log=print,
              preset: str | None = None, tensorboard: bool = True) -> SweepResult:
    """Train every member of ``seeds`` × ``grid`` (see :mod:`maritime_jax.training.sweep`) and evaluate it.

    ``devices``: the devices to shard members over (default all of ``jax.devices()``). ``out``: the
    sweep directory (None: in memory only); a checkpoint is written there after every chunk.
    ``resume``: continue the sweep in ``out`` from its checkpoint (its config must be this one, up to
    ``chunk_episodes``); with the same devices, ``vmap_width`` and compaction decisions the result
    is the uninterrupted sweep's, bit for bit. ``keep_states``: also return each member's final
    ``TrainState`` (host; None for members finished before a resume). ``vmap_width``: see
    :class:`~maritime_jax.training.sweep.runner.GroupRunner`. ``compact``: once at most half of a batch
    is unfinished, move the unfinished members into a batch half the size (one more compilation,
    cached per size) if the time saved clearly exceeds that compilation: finished members otherwise
    keep costing a vmapped block each until the slowest one ends. Results do not change. None
    (default): on CPU only (on accelerators a batch's cost hardly depends on its size); ``"always"``:
    whenever the batch can halve (tests). Returns a :class:`SweepResult`; only process 0 writes files.
    ``preset``: the name of the preset ``base`` started from, recorded in ``config.json`` and
    ``summary.json``. ``tensorboard``: write TensorBoard event files, one run per member
    (:mod:`maritime_jax.training.tensorboard`), into ``out/tensorboard``.
    """
    t_start = time.perf_counter()
    grid = dict(grid or {})
    session, start, batch = _start_session(
        base, seeds, grid, out, eval_paths=eval_paths, devices=devices, vmap_width=vmap_width, compact=compact,
        progress=progress, overwrite=overwrite, resume=resume, keep_states=keep_states, log=log, preset=preset,
        tensorboard=tensorboard)
    try:
        for first, runner, c_s in _compile_groups(session, start, batch):
            session.train_group(first.group, first, runner, c_s)
        session.bar.close()
        result = _finish(session, seeds, grid, eval_paths, preset,
                         session.prog.wall_s + time.perf_counter() - t_start)
    except BaseException:
        if session.outdir is not None:
            session.outdir.rollback()  # before the first checkpoint: the replaced sweep (or nothing) is back
        raise
    if session.outdir is not None:
        session.outdir.commit()
    return result
