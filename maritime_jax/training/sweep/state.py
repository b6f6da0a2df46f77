"""The sweep directory's state: its ``config.json`` (settings a resume must keep) and its checkpoint.

After every chunk the sweep writes ``checkpoint.npz`` atomically: the finished members' logs, actors
and counters, the running batch's whole training state with its replay buffers trimmed to the filled
rows, and where it stands (group, batch, compactions, timings). A resume with the same devices,
``vmap_width`` and compaction decisions runs the same compiled program from the same state, so its
result equals the uninterrupted sweep's bit for bit.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Sequence

import numpy as np

from maritime_jax import files
from maritime_jax.agents import learner as learner_mod
from maritime_jax.training import checkpoint, records
from maritime_jax.training import config as config_mod
from maritime_jax.training import presets
from maritime_jax.training import target as target_mod
from maritime_jax.training.config import FIELDS, TrainConfig
from maritime_jax.training.records import CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, SUMMARY_FILE
from maritime_jax.training.sweep.grid import SWEEPABLE, SweepError, make_members, static_key

SUMMARY_CSV = "summary.csv"
ACTORS_FILE = "actors.npz"
README_FILE = "README.md"
SWEEP_FILES = (CONFIG_FILE, METRICS_FILE, SUMMARY_FILE, SUMMARY_CSV, ACTORS_FILE, "success.png",
               "returns.png", README_FILE, CHECKPOINT_FILE, "tensorboard")



def config_record(base: TrainConfig, seeds: int, grid: dict, eval_paths: Sequence[str],
                  preset: str | None = None) -> dict:
    """The sweep's ``config.json``: base config, the preset it started from, seeds, grid, evaluation paths."""
    return {"base": base.to_dict(), **({} if preset is None else {"preset": preset}), "seeds": seeds,
            "grid": {k: list(v) for k, v in grid.items()}, "eval_paths": list(eval_paths)}


def read_config(sweep_dir: str) -> tuple[TrainConfig, int, dict[str, tuple], list[str], str | None]:
    """``(base, seeds, grid, eval_paths, preset)`` of a sweep directory's ``config.json``; one-line ``SweepError``."""
    from maritime_jax.tasks.paths import PATH_NAMES

    path = os.path.join(sweep_dir, CONFIG_FILE)
    where = f"sweep config {path}"
    try:
        d = files.check_fields(files.read_json(path, "sweep config"), where, ("base", "seeds", "grid", "eval_paths"),
                               ("preset",))
        base = config_mod.from_dict(d["base"])
        preset = d.get("preset")
        if preset is not None:
            presets.check_preset_name(preset, f"{where}: ")
        seeds = files.finite_number(d["seeds"], f"{where}: seeds", integer=True)
        if not isinstance(d["grid"], dict) or not isinstance(d["eval_paths"], list):
            raise ValueError(f"{where}: grid must be an object and eval_paths a list")
        grid = {}
        for k, vs in d["grid"].items():
            if k not in SWEEPABLE or not isinstance(vs, list) or not vs:
                raise ValueError(f"{where}: grid entry {files.one_line(repr(k))[:40]} is not a sweepable field "
                                 f"with a list of values")
            grid[k] = tuple(tuple(v) if isinstance(v, list) else v for v in vs)
        make_members(base, seeds, grid)  # every member's config must be valid
        bad = [p for p in d["eval_paths"] if p not in PATH_NAMES]
        if bad:
            raise ValueError(f"{where}: unknown evaluation path {files.one_line(repr(bad[0]))[:40]}")
    except (ValueError, TypeError) as e:  # TypeError: an unhashable grid value
        raise SweepError(f"{where}: {e}" if where not in str(e) else str(e)) from None
    return base, seeds, grid, list(d["eval_paths"]), preset


def resume_args(sweep_dir: str, changes: dict, seeds: int | None = None, grid: dict | None = None,
                eval_paths: Sequence[str] | None = None, flags: bool = True, preset: str | None = None):
    """``(base, seeds, grid, eval_paths, preset)`` to resume ``sweep_dir`` with: its saved ones, where
    the explicitly given values (None: not given) may differ only in fields that never change results."""
    from maritime_jax.training.runs import check_preset, check_resume

    records.prepare_dir(sweep_dir, SWEEP_FILES, resume=True, needs=(CONFIG_FILE,))
    s_base, s_seeds, s_grid, s_paths, s_preset = read_config(sweep_dir)
    check_preset(sweep_dir, s_preset, preset, what="sweep")
    check_resume(sweep_dir, s_base, changes, flags=flags, what="sweep")
    for flag, given, saved in (("--seeds", seeds, s_seeds), ("--set", grid, s_grid),
                               ("--eval-path", None if eval_paths is None else list(eval_paths), s_paths)):
        if given is not None and given != saved:
            raise SweepError(f"--resume: {flag} differs from the sweep in {sweep_dir} (sweep: {saved}, given: "
                             f"{given}); omit it to keep the sweep's")
    neutral = {k: v for k, v in changes.items() if k not in s_base.to_dict() or v != getattr(s_base, k)}
    return s_base.replace(**neutral), s_seeds, s_grid, s_paths, s_preset


def prepare(out, base, seeds, grid, eval_paths, resume, overwrite, preset) -> records.OutDir:
    """Check/prepare the sweep directory (process 0; :func:`records.open_dir`: commit it after the first
    checkpoint, roll it back on failure); on resume, the saved config must be ``base`` etc."""
    outdir = records.open_dir(out, SWEEP_FILES, resume=resume, overwrite=overwrite, needs=(CONFIG_FILE,),
                              hint="pass --resume to continue its sweep or --overwrite to replace its files")
    try:
        if outdir.resuming:
            resume_args(out, {k: getattr(base, k) for k in FIELDS}, seeds, grid, eval_paths, flags=False,
                        preset=preset)
        else:
            files.write_json(os.path.join(out, CONFIG_FILE), config_record(base, seeds, grid, eval_paths, preset))
    except BaseException:
        outdir.rollback()
        raise
    return outdir


@dataclasses.dataclass
class Batch:
    """The running batch of a group: its members (batch order) and where its training stands."""

    group: int
    members: list
    state: Any = None  # host TrainState, member axis len(members); None: not started
    prev: Any = None  # episodes completed per member at the last chunk
    eps_per_block: float | None = None
    compactions: list = dataclasses.field(default_factory=list)
    run_s: float = 0.0  # training time of this group in earlier sessions


@dataclasses.dataclass
class Progress:
    """Per-member results so far and the finished groups' records: what the sweep checkpoint holds."""

    logs: list
    actors: list
    counters: dict  # member index -> {"env_steps", "updates", "completed"}
    fields: list  # per member: the columns of its log
    groups: list = dataclasses.field(default_factory=list)
    timing: records.CompileTiming = dataclasses.field(default_factory=records.CompileTiming)
    wall_s: float = 0.0  # wall time of earlier sessions
    states: list | None = None
    targets: dict = dataclasses.field(default_factory=dict)  # member index -> its target's record
    met_at: target_mod.FirstTime = dataclasses.field(default_factory=target_mod.FirstTime)  # sweep wall time
    snapshots: dict = dataclasses.field(default_factory=dict)  # member index -> (at (K,), params (K, P))

    @classmethod
    def empty(cls, n_members: int, keep_states: bool) -> "Progress":
        """Nothing trained yet."""
        return cls(logs=[None] * n_members, actors=[None] * n_members, counters={}, fields=[None] * n_members,
                   states=[None] * n_members if keep_states else None)

    def harvest(self, batch, host_state, rows) -> None:
        """Take the results of batch rows ``rows`` from a host state (member axis first)."""
        import jax

        from maritime_jax.training.loop import deployed_policy

        policies = deployed_policy(learner_mod.make(batch[0].config), host_state)
        for j in rows:
            m = batch[j]
            self.logs[m.index] = host_state.log[j]
            self.fields[m.index] = host_state.log_fields
            self.actors[m.index] = np.asarray(jax.tree_util.tree_map(lambda a, j=j: a[j], policies))
            self.counters[m.index] = {"env_steps": int(host_state.env_steps[j]),
                                      "updates": int(host_state.agent.updates[j]),
                                      "completed": int(host_state.completed[j])}
            if host_state.target is not None:
                t = jax.tree_util.tree_map(lambda a, j=j: a[j], host_state.target)
                self.targets[m.index] = target_mod.summary(t, self.met_at.times.get(m.index))
            if host_state.snapshots is not None:
                self.snapshots[m.index] = (np.asarray(host_state.snapshots.at[j]),
                                           np.asarray(host_state.snapshots.params[j]))
            if self.states is not None:
                self.states[m.index] = jax.tree_util.tree_map(lambda a, j=j: a[j], host_state)


_COUNTS = ("env_steps", "updates", "completed")
_BATCH_BUFFER_KEY = "['batch'].buffer.data"


def save_checkpoint(path: str, prog: Progress, next_group: int, batch: Batch | None, wall_s: float) -> None:
    """Atomically write the sweep checkpoint: finished members, the running batch's state (its
    replay buffers trimmed to the filled rows) and where to go on."""
    done = {f"m{i}": {"log": prog.logs[i], "actor": prog.actors[i],
                      "counts": np.array([c[k] for k in _COUNTS], np.int64),
                      **({"snap_at": prog.snapshots[i][0], "snap_params": prog.snapshots[i][1]}
                         if i in prog.snapshots else {})} for i, c in prog.counters.items()}
    meta = {"group": next_group, "finished": sorted(prog.counters), "groups": prog.groups,
            "compile_s": prog.timing.seconds, "wall_s": wall_s, "batch": None,
            "targets": {str(i): t for i, t in prog.targets.items()},
            "target_times": {str(i): s for i, s in prog.met_at.times.items()}}
    trim = {}
    if batch is not None:
        meta["batch"] = {"members": [m.index for m in batch.members], "prev": [int(x) for x in batch.prev],
                         "eps_per_block": batch.eps_per_block, "compactions": batch.compactions,
                         "run_s": batch.run_s}
        trim = {_BATCH_BUFFER_KEY: int(np.max(batch.state.buffer.size))}
    checkpoint.save(path, {"done": done, "batch": batch.state if batch is not None else {}}, meta=meta,
                    trim=trim, trim_axis={_BATCH_BUFFER_KEY: 1})


_SHAPES: dict[tuple, Any] = {}


def policy_shape(config: TrainConfig):
    """Shape and dtype of one member's saved policy parameters (the learner's ``policy``)."""
    import jax

    return jax.eval_shape(learner_mod.make(config).policy, state_shapes(config).agent)


def state_shapes(config: TrainConfig):
    """``jax.eval_shape`` of one member's initial TrainState (cached per static config)."""
    import jax

    from maritime_jax.training.loop import make_train

    key = static_key(config)
    if key not in _SHAPES:
        _SHAPES[key] = jax.eval_shape(make_train(config)[0], jax.random.PRNGKey(0), config_mod.hyperparams(config))
    return _SHAPES[key]


def _checkpoint_meta(path: str, members, groups) -> dict:
    """The validated meta of a sweep checkpoint for these members and groups (one-line ``SweepError``)."""
    try:
        meta = checkpoint.read_meta(path)
    except ValueError as e:
        raise SweepError(str(e)) from None
    try:
        g = files.finite_number(meta.get("group"), "group", integer=True)
        finished = [files.finite_number(i, "finished", integer=True) for i in meta.get("finished")]
        for k in ("compile_s", "wall_s"):
            files.finite_number(meta.get(k), k)
        if not (0 <= g <= len(groups) and set(finished) <= set(range(len(members)))
                and isinstance(meta.get("groups"), list) and isinstance(meta.get("targets", {}), dict)
                and isinstance(meta.get("target_times", {}), dict)):
            raise ValueError("group or members out of range")
        b = meta.get("batch")
        if b is not None:
            group_idx = {m.index for m in groups[min(g, len(groups) - 1)]}
            idx = [files.finite_number(i, "batch", integer=True) for i in b["members"]]
            if g == len(groups) or not idx or not set(idx) <= group_idx or len(b["prev"]) != len(idx):
                raise ValueError("batch members do not belong to the group")
            [files.finite_number(x, "prev") for x in b["prev"]]
            files.finite_number(b["eps_per_block"], "eps_per_block")
            files.finite_number(b["run_s"], "run_s")
            if not isinstance(b["compactions"], list):
                raise ValueError("compactions must be a list")
    except (ValueError, TypeError, KeyError, AttributeError) as e:
        raise SweepError(f"sweep checkpoint {path} does not fit this sweep ({files.one_line(e)[:120]})") from None
    return meta


def load_checkpoint(path: str, members, groups, keep_states: bool):
    """``(progress, next_group, batch | None)`` saved by :func:`save_checkpoint` (one-line ``SweepError``)."""
    import jax

    meta = _checkpoint_meta(path, members, groups)
    template = {"done": {}, "batch": {}}
    for i in meta["finished"]:
        shapes = state_shapes(members[i].config)
        template["done"][f"m{i}"] = {"log": shapes.log, "actor": policy_shape(members[i].config),
                                     "counts": jax.ShapeDtypeStruct((len(_COUNTS),), np.int64)}
        if shapes.snapshots is not None:
            template["done"][f"m{i}"] |= {"snap_at": shapes.snapshots.at, "snap_params": shapes.snapshots.params}
    b = meta["batch"]
    if b is not None:
        n = len(b["members"])
        template["batch"] = jax.tree_util.tree_map(lambda s: jax.ShapeDtypeStruct((n,) + s.shape, s.dtype),
                                                   state_shapes(members[b["members"][0]].config))
    try:
        tree = checkpoint.load(path, template)
    except ValueError as e:
        raise SweepError(str(e)) from None
    prog = Progress(logs=[None] * len(members), actors=[None] * len(members), counters={},
                     fields=[state_shapes(m.config).log_fields for m in members], groups=meta["groups"],
                     timing=records.CompileTiming(seconds=meta["compile_s"]), wall_s=meta["wall_s"],
                     states=[None] * len(members) if keep_states else None,
                     targets={int(i): t for i, t in meta.get("targets", {}).items()},
                     met_at=target_mod.FirstTime({int(i): float(s) for i, s in meta.get("target_times", {}).items()}))
    for i in meta["finished"]:
        d = tree["done"][f"m{i}"]
        prog.logs[i], prog.actors[i] = d["log"], d["actor"]
        prog.counters[i] = {k: int(v) for k, v in zip(_COUNTS, d["counts"])}
        if "snap_at" in d:
            prog.snapshots[i] = (np.asarray(d["snap_at"]), np.asarray(d["snap_params"]))
    batch = None
    if b is not None:
        batch = Batch(group=meta["group"], members=[members[i] for i in b["members"]], state=tree["batch"],
                       prev=np.asarray(b["prev"]), eps_per_block=float(b["eps_per_block"]),
                       compactions=list(b["compactions"]), run_s=float(b["run_s"]))
    return prog, meta["group"], batch

