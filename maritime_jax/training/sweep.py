"""Seed × hyperparameter sweeps: every member of a grid trained at once in one compiled, sharded call.

``maritime-jax sweep --out DIR --seeds K [--set FIELD=v1,v2,...]...`` trains the product of ``K``
seeds and every ``--set`` grid. Member seeds are ``config.seed + i`` (``i < K``), key
``PRNGKey(seed)``, exactly as ``maritime-jax train --seed`` would use, so member ``m`` of a sweep is
the same run as the single run of its config (up to float rounding, see ``tests/test_sweep.py``).

How the members are batched:

- Fields in :data:`~maritime_jax.training.config.TRACED_FIELDS` (learning rates, ``gamma``, ``tau``,
  ``pd_episodes``, ``update_every``, ``noise_*``, expert gains, wind, ...) are leaves of the
  ``HyperParams`` argument: members that differ only in them (and in the seed) form one *group*,
  trained by ONE ``jit(shard_map(vmapped run_blocks))`` compiled once for the whole group.
- Every other field (:data:`STATIC_FIELDS`) fixes array shapes or the program's structure (network
  sizes, ``buffer_size``, ``batch_size``, ``episodes``, ``num_envs``, ``expert``, ``critic_loss``,
  ``random_episodes``, ``max_steps``, ``substeps``, ``lr_decay_steps``, ``episode_end_update``, the
  learner ``algo``: ``--set algo=ddpg,td3,sac`` compiles one group per learner) and
  cannot be vmapped: each distinct static config is its own group with its own compilation; groups
  are compiled first, then trained one after the other. ``seed`` and ``chunk_episodes`` cannot be
  swept (use ``--seed``/``--seeds``; chunking never changes results).

The vmapped runner is ``make_train(config, member_axis=True)``'s ``run_blocks``: member by member the
same as ``vmap(run_blocks, in_axes=(0, 0, None))``, but with the block loop's predicate unbatched
("any member unfinished") around a vmapped block. ``vmap`` of the per-member while-loop turns it into
a select over the whole carry after every block, the 1M-row replay buffer included, which measured
~25x slower than the single run for a single member. The gradient-update loop inside a block still
runs, under ``vmap``, as many iterations as the member with the most updates in that block needs
(one per ``update_every`` steps plus one per finished episode); the others are masked.

Sharding: the member axis of a group is padded to a multiple of the device count (copies of the last
member, dropped afterwards) and split over a 1-D :class:`jax.sharding.Mesh` of the devices (axis
``"members"``, :class:`~jax.sharding.NamedSharding` inputs built with
``jax.make_array_from_callback``, so it works across processes). Inside, ``jax.shard_map`` gives every
device its own vmapped runner, so a device's loops run to *its* slowest member and the devices never
synchronise inside a chunk. The same code uses every core of a CPU host (one host device per core:
the CLI requests them before JAX starts, see :func:`setup_cpu_devices`; measured 2 devices ~2x faster
than 1 for 16 members on a 2-core CPU), every GPU of a box, and every host of a cluster after
``jax.distributed.initialize()`` (``--distributed`` or ``JAX_COORDINATOR_ADDRESS``; outputs are
gathered with ``multihost_utils.process_allgather`` and written by process 0).

Outputs of a sweep directory (:data:`SWEEP_FILES`): ``config.json`` (base config, grid, seeds),
``metrics.csv`` (one row per member × finished episode), ``summary.json`` / ``summary.csv`` (every
member's config, final metrics and evaluation; per grid value aggregates; wall and compile time),
``actors.npz`` (final actor parameters of every member, see :func:`load_member_policy`),
``success.png`` / ``returns.png`` (median and interquartile band over seeds per grid value) and
``README.md`` (what the directory holds and how the members were grouped).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import math
import os
import platform
import time
from types import SimpleNamespace
from typing import Any, Sequence

import numpy as np

from maritime_jax.agents import learner as learner_mod
from maritime_jax.control import controllers
from maritime_jax.sim.vessel_io import get_vessel
from maritime_jax.training import config as config_mod
from maritime_jax.training.config import FIELDS, TRACED_FIELDS, TrainConfig

DEFAULT_EVAL_PATHS = ("eight-bottom-first", "ellipse-starboard")
UNSWEEPABLE = ("seed", "chunk_episodes")
SWEEPABLE = tuple(f for f in FIELDS if f not in UNSWEEPABLE)
STATIC_FIELDS = tuple(f for f in FIELDS if f not in TRACED_FIELDS and f not in UNSWEEPABLE)
"""Fields that change the compiled program: one compiled group per distinct combination."""
SUCCESS_TARGET = 0.95
MEMBER_AXIS = "members"

CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.csv"
SUMMARY_FILE = "summary.json"
SUMMARY_CSV = "summary.csv"
ACTORS_FILE = "actors.npz"
README_FILE = "README.md"
SWEEP_FILES = (CONFIG_FILE, METRICS_FILE, SUMMARY_FILE, SUMMARY_CSV, ACTORS_FILE, "success.png",
               "returns.png", README_FILE)


class SweepError(ValueError):
    """A bad grid, member config or output directory (reported by the CLI as one line)."""


# ----------------------------------------------------------------------------- grid


def _fmt(v) -> str:
    if isinstance(v, tuple):
        return "x".join(map(str, v))
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def parse_grid(items: Sequence[str]) -> dict[str, tuple]:
    """``["FIELD=v1,v2", ...]`` -> ``{field: (v1, v2)}`` in the given order (``SweepError`` if bad).

    Values are parsed with :func:`maritime_jax.training.config.parse_value`; tuple fields (layer sizes) write
    their layers with ``x`` (``actor_hidden=64x64,128x128``) since ``,`` separates values. Dashes in
    field names are accepted (``pd-episodes``).
    """
    grid: dict[str, tuple] = {}
    valid = (f"traced, vmapped in one compiled call: {', '.join(f for f in SWEEPABLE if f in TRACED_FIELDS)}; "
             f"static, one compiled group per value: {', '.join(STATIC_FIELDS)}")
    for item in items:
        name, eq, text = item.partition("=")
        name = name.strip().replace("-", "_")
        if not eq or not name:
            raise SweepError(f"--set expects FIELD=v1,v2,..., got {item!r}; valid fields: {valid}")
        if name in UNSWEEPABLE:
            hint = "use --seed BASE and --seeds K" if name == "seed" else "it never changes results"
            raise SweepError(f"--set {name}: cannot be swept ({hint}); valid fields: {valid}")
        if name not in FIELDS:
            raise SweepError(f"--set: unknown config field {name!r}; valid fields: {valid}")
        if name in grid:
            raise SweepError(f"--set {name} given twice; list all its values in one --set {name}=v1,v2,...")
        parts = [t.strip() for t in text.split(",")]
        if not text.strip() or any(not p for p in parts):
            raise SweepError(f"--set {name}: empty value in {text!r} (expected {name}=v1,v2,...)")
        try:
            values = tuple(config_mod.parse_value(name, p) for p in parts)
        except ValueError as e:
            raise SweepError(f"--set {name}: {e}") from None
        if len(set(values)) != len(values):
            raise SweepError(f"--set {name}: repeated value in {text!r}")
        grid[name] = values
    return grid


@dataclasses.dataclass(frozen=True)
class Member:
    """One run of the sweep: its index, seed, swept values and full config."""

    index: int
    seed: int
    values: dict
    config: TrainConfig

    @property
    def label(self) -> str:
        """The member's grid point (without the seed), e.g. ``pd_episodes=0``."""
        return grid_label(self.values)


def grid_label(values: dict) -> str:
    return ", ".join(f"{k}={_fmt(v)}" for k, v in values.items()) or "all seeds"


def make_members(base: TrainConfig, seeds: int, grid: dict[str, tuple] | None = None) -> list[Member]:
    """Grid points (product of ``grid``, in order) × seeds ``base.seed + i``; seeds vary fastest."""
    if not isinstance(seeds, int) or seeds < 1:
        raise SweepError(f"--seeds must be a positive integer, got {seeds!r}")
    grid = dict(grid or {})
    names = list(grid)
    members = []
    for combo in itertools.product(*(grid[n] for n in names)):
        values = dict(zip(names, combo))
        for i in range(seeds):
            try:
                cfg = base.replace(**values, seed=base.seed + i)
            except ValueError as e:
                raise SweepError(f"grid point {grid_label(values)}: {e}") from None
            members.append(Member(index=len(members), seed=base.seed + i, values=values, config=cfg))
    return members


def static_key(config: TrainConfig) -> tuple:
    return tuple((f, getattr(config, f)) for f in STATIC_FIELDS) + (
        ("has_current", config_mod.has_current(config)), ("randomises", config_mod.randomises_disturbances(config)))


def group_members(members: Sequence[Member]) -> list[list[Member]]:
    """Members split by static config (first-appearance order): one compiled call per group."""
    groups: dict[tuple, list[Member]] = {}
    for m in members:
        groups.setdefault(static_key(m.config), []).append(m)
    return list(groups.values())


def stack_hyperparams(configs: Sequence[TrainConfig]):
    """:class:`HyperParams` with a leading member axis (numpy leaves, dtypes as ``hyperparams``)."""
    ref = config_mod.hyperparams(configs[0])
    vals = {}
    for name in TRACED_FIELDS:
        dtype = np.dtype(getattr(ref, name).dtype)
        vals[name] = np.asarray([config_mod.traced_value(c, name) for c in configs], dtype)
    return config_mod.HyperParams(**vals)


def member_keys(seeds: Sequence[int]) -> np.ndarray:
    import jax

    return np.stack([np.asarray(jax.random.PRNGKey(int(s))) for s in seeds])


# ----------------------------------------------------------------------------- devices


def maybe_initialize_distributed(flag: bool = False, num_processes: int | None = None,
                                 process_id: int | None = None) -> bool:
    """``jax.distributed.initialize()`` when ``flag`` or ``JAX_COORDINATOR_ADDRESS`` is set.

    JAX reads the coordinator from ``JAX_COORDINATOR_ADDRESS`` and detects the process count and id
    on SLURM, Open MPI, MPICH, Kubernetes and TPU pods; ``num_processes``/``process_id`` give them by
    hand. On CPU, cross-process gathers use JAX's gloo collectives (``jax_cpu_collectives_implementation``,
    set here unless already chosen).
    """
    if not (flag or os.environ.get("JAX_COORDINATOR_ADDRESS")):
        return False
    import jax

    if jax.config.jax_cpu_collectives_implementation is None:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(num_processes=num_processes, process_id=process_id)
    return True


_FORCE_FLAG = "--xla_force_host_platform_device_count"


def default_cpu_devices() -> int:
    """Host devices the sweep CLI asks for on CPU: one per core (see ``cli_sweep`` for the measurement)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, cores)


def setup_cpu_devices(n: int | None = None) -> int | None:
    """Request ``n`` CPU devices (default :func:`default_cpu_devices`) before JAX's backend starts.

    Does nothing (returns None) once a backend is initialised, when ``XLA_FLAGS`` already contains
    ``--xla_force_host_platform_device_count`` (the user chose) or ``MARITIME_JAX_NO_HOST_SETUP=1``.
    Only the CPU platform is affected; on a GPU host ``jax.devices()`` stays the GPUs.
    """
    import jax

    try:
        from jax._src import xla_bridge

        if xla_bridge.backends_are_initialized():
            return None
    except (ImportError, AttributeError):
        return None
    if _FORCE_FLAG in os.environ.get("XLA_FLAGS", "") or os.environ.get("MARITIME_JAX_NO_HOST_SETUP") == "1":
        return None
    n = int(n or default_cpu_devices())
    jax.config.update("jax_num_cpu_devices", n)
    return n


def select_devices(n: int | None = None):
    """The first ``n`` devices of every process (all of ``jax.devices()`` when None).

    ``SweepError`` if a process has fewer. With one process: the first ``n`` of ``jax.devices()``.
    """
    import jax

    devs = jax.devices()
    if n is None:
        return list(devs)
    out = []
    for p in range(jax.process_count()):
        local = [d for d in devs if d.process_index == p]
        if n > len(local):
            raise SweepError(f"--devices {n}: only {len(local)} device(s) available ({devs[0].platform}); "
                             "on CPU the device count is fixed when JAX starts (XLA_FLAGS)")
        out += local[:n]
    return out


def _to_host(x):
    import jax

    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return np.asarray(multihost_utils.process_allgather(x, tiled=True))
    return np.asarray(jax.device_get(x))


def _tree_to_host(tree):
    import jax

    return jax.tree_util.tree_map(_to_host, tree)


# ----------------------------------------------------------------------------- compiled group


class GroupRunner:
    """``init`` and the chunk runner of one static config for ``n_members`` members, sharded.

    ``init(keys (Mp, 2), hp (Mp,)) -> TrainState`` and ``run(ts, hp, max_blocks) -> TrainState``
    with a leading member axis ``Mp`` = ``n_members`` padded to a multiple of the device count (times
    ``vmap_width``). Both are AOT-compiled once (``compile_s``).

    ``vmap_width``: members per vmapped batch on a device. None (default): all of the device's
    members in one vmapped batch. ``w``: the device's members run as consecutive vmapped batches of
    ``w`` (``lax.map`` over batches, still one compiled call); ``1`` runs them one after the other
    unbatched, which avoids the masked updates of a vmapped batch (see the module docstring).
    """

    def __init__(self, config: TrainConfig, n_members: int, devices=None, vmap_width: int | None = None):
        import jax
        import jax.numpy as jnp
        from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

        from maritime_jax.training.loop import make_train

        self.config = config
        self.devices = list(devices) if devices is not None else select_devices()
        n_dev = len(self.devices)
        self.n_members = n_members
        per_dev = int(math.ceil(n_members / n_dev))
        width = per_dev if vmap_width is None else max(1, min(int(vmap_width), per_dev))
        per_dev = int(math.ceil(per_dev / width)) * width
        self.vmap_width = width
        self.padded = per_dev * n_dev
        self.mesh = Mesh(np.array(self.devices), (MEMBER_AXIS,))
        self.sharding = NamedSharding(self.mesh, P(MEMBER_AXIS))
        init, run_members, _ = make_train(config, member_axis=True)
        spec = P(MEMBER_AXIS)

        def local_init(keys, hp):
            return jax.vmap(init)(keys, hp)

        def local_run(ts, hp, max_blocks):  # = vmap(run_blocks, in_axes=(0, 0, None)), see make_train
            if width == per_dev:
                return run_members(ts, hp, max_blocks)
            split = lambda a: a.reshape((per_dev // width, width) + a.shape[1:])  # noqa: E731
            out = jax.lax.map(lambda c: run_members(c[0], c[1], max_blocks),
                              jax.tree_util.tree_map(split, (ts, hp)))
            return jax.tree_util.tree_map(lambda a: a.reshape((per_dev,) + a.shape[2:]), out)

        sm_init = jax.shard_map(local_init, mesh=self.mesh, in_specs=(spec, spec), out_specs=spec,
                                check_vma=False)
        sm_run = jax.shard_map(local_run, mesh=self.mesh, in_specs=(spec, spec, P()), out_specs=spec,
                               check_vma=False)
        t0 = time.perf_counter()
        keys_shape = jax.ShapeDtypeStruct((self.padded, 2), jnp.uint32, sharding=self.sharding)
        hp_shape = jax.tree_util.tree_map(
            lambda a: jax.ShapeDtypeStruct((self.padded,) + a.shape, a.dtype, sharding=self.sharding),
            config_mod.hyperparams(config))
        self.init = jax.jit(sm_init).lower(keys_shape, hp_shape).compile()
        ts_shape = jax.eval_shape(sm_init, keys_shape, hp_shape)
        ts_shape = jax.tree_util.tree_map(
            lambda s: jax.ShapeDtypeStruct(s.shape, s.dtype, sharding=self.sharding), ts_shape)
        self.run = jax.jit(sm_run, donate_argnums=0).lower(ts_shape, hp_shape, jnp.int32(1)).compile()
        self.compile_s = time.perf_counter() - t0

    def pad(self, x: np.ndarray) -> np.ndarray:
        """Pad a host array's member axis to ``padded`` with copies of the last member."""
        extra = self.padded - x.shape[0]
        return np.concatenate([x, np.repeat(x[-1:], extra, axis=0)]) if extra else x

    def put(self, tree):
        """Host arrays (member axis first, unpadded) -> padded global arrays sharded over members."""
        import chex
        import jax

        chex.assert_tree_shape_prefix(tree, (self.n_members,))  # padding copies the last *member*

        def one(x):
            x = self.pad(np.asarray(x))
            return jax.make_array_from_callback(x.shape, self.sharding, lambda idx: x[idx])

        return jax.tree_util.tree_map(one, tree)


_RUNNERS: dict[tuple, GroupRunner] = {}


def padded_members(n_members: int, n_devices: int, vmap_width: int | None = None) -> int:
    """The batch size :class:`GroupRunner` pads ``n_members`` to."""
    per_dev = int(math.ceil(n_members / n_devices))
    width = per_dev if vmap_width is None else max(1, min(int(vmap_width), per_dev))
    return int(math.ceil(per_dev / width)) * width * n_devices


def _runner_key(config, n_members, devices, vmap_width):
    return (static_key(config), n_members, tuple(str(d) for d in devices), vmap_width)


def get_runner(config: TrainConfig, n_members: int, devices, vmap_width: int | None = None) -> GroupRunner:
    """A :class:`GroupRunner`, reused within the process for the same static config and shape."""
    key = _runner_key(config, n_members, devices, vmap_width)
    if key not in _RUNNERS:
        _RUNNERS[key] = GroupRunner(config, n_members, devices, vmap_width)
    return _RUNNERS[key]


# ----------------------------------------------------------------------------- metrics


def member_cols(log: np.ndarray, fields: Sequence[str]) -> dict[str, np.ndarray]:
    """Per-episode columns of one member's log with columns ``fields`` (finished episodes only), as ``episode_log``."""
    from maritime_jax.training.runs import episode_log

    return episode_log(SimpleNamespace(log=log), fields)


def _last_success(log: np.ndarray, fields: Sequence[str], n: int = 100) -> np.ndarray:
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
    from maritime_jax.training.runs import metric_names

    names = tuple(dict.fromkeys(k for c in cols for k in metric_names(c)))
    out = io.StringIO()
    w = csv.writer(out)
    w.writerow(["member", "seed", *swept, "episode", "return", "success", "length", *names, "behaviour",
                "env_steps"])
    for m, c in zip(members, cols):
        head = [m.index, m.seed, *(_fmt(m.values[s]) for s in swept)]
        for i in range(len(c["episode"])):
            w.writerow(head + [int(c["episode"][i]), f"{c['return'][i]:.6g}", int(c["success"][i]),
                               int(c["length"][i]), *(f"{c[k][i]:.6g}" if k in c else "" for k in names),
                               "pd" if c["expert"][i] > 0 else "rl", int(c["env_steps"][i])])
    return out.getvalue()


def _mean_std(x) -> dict:
    x = np.asarray(x, float)
    return {"mean": float(x.mean()), "std": float(x.std(ddof=1)) if len(x) > 1 else 0.0, "n": int(len(x))}


@dataclasses.dataclass
class SweepResult:
    """What :func:`run_sweep` returns: per-member host arrays and the summary written to disk."""

    members: list[Member]
    logs: list[np.ndarray]  # (episodes, len(log_fields[m])) per member
    actors: list[np.ndarray]  # final flat actor params per member (the learner's ``policy``)
    summary: dict
    states: list | None = None  # per-member final TrainState (host), when keep_states
    log_fields: list | None = None  # per-member columns of ``logs`` (the learner's metric names inside)


# ----------------------------------------------------------------------------- driver


def prepare_out(out: str, overwrite: bool) -> None:
    if os.path.exists(out) and not os.path.isdir(out):
        raise SweepError(f"--out {out} exists and is not a directory")
    if os.path.isdir(out) and os.listdir(out):
        if not overwrite:
            raise SweepError(f"--out {out} is not empty; pass --overwrite to replace its sweep files")
        for name in SWEEP_FILES:
            p = os.path.join(out, name)
            if os.path.exists(p):
                os.remove(p)
    os.makedirs(out, exist_ok=True)


def _write(path: str, text: str) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)


def run_sweep(base: TrainConfig, seeds: int = 1, grid: dict[str, tuple] | None = None,
              out: str | None = None, *, eval_paths: Sequence[str] = DEFAULT_EVAL_PATHS,
              devices=None, vmap_width: int | None = None, compact=None, progress: bool = True,
              overwrite: bool = False, keep_states: bool = False, log=print,
              preset: str | None = None) -> SweepResult:
    """Train every member of ``seeds`` × ``grid`` (see the module docstring) and evaluate it.

    ``devices``: the devices to shard members over (default all of ``jax.devices()``). ``out``: the
    sweep directory (None: in memory only). ``keep_states``: also return each member's final
    ``TrainState`` (host). ``vmap_width``: see :class:`GroupRunner`. ``compact``: once at most half
    of a batch is unfinished, move the unfinished members into a batch half the size (one more
    compilation, cached per size) if the time saved clearly exceeds that compilation: finished
    members otherwise keep costing a vmapped block each until the slowest one ends. Results do not
    change. None (default): on CPU only (on accelerators a batch's cost hardly depends on its size);
    ``"always"``: whenever the batch can halve (tests). Returns a :class:`SweepResult`; only process
    0 writes files. ``preset``: the name of the preset ``base`` started from, recorded in
    ``config.json`` and ``summary.json``.
    """
    import jax
    import jax.numpy as jnp
    from tqdm.auto import tqdm

    from maritime_jax.training.loop import BLOCK_STEPS

    t_start = time.perf_counter()
    grid = dict(grid or {})
    members = make_members(base, seeds, grid)
    groups = group_members(members)
    devices = list(devices) if devices is not None else select_devices()
    if compact is None:  # per-block cost grows with the batch on CPU; on accelerators batching is ~free
        compact = devices[0].platform == "cpu"
    writer = jax.process_index() == 0
    if out and writer:
        prepare_out(out, overwrite)
        _write(os.path.join(out, CONFIG_FILE), json.dumps(
            {"base": base.to_dict(), **({} if preset is None else {"preset": preset}), "seeds": seeds, "grid": {k: list(v) for k, v in grid.items()},
             "eval_paths": list(eval_paths)}, indent=2) + "\n")
    log(f"sweep: {len(members)} member(s) = {seeds} seed(s) x {max(1, len(members) // seeds)} grid point(s); "
        f"{len(groups)} compiled group(s) (static fields: one compiled call per distinct value); "
        f"{len(devices)} {devices[0].platform} device(s), {jax.process_count()} process(es)")

    runners = []  # compile every group first, so the bar's rate and ETA measure training only
    compile_times = []  # time spent compiling here (0 for a runner reused within this process)
    for g_i, group in enumerate(groups):
        t_c = time.perf_counter()
        runners.append(get_runner(group[0].config, len(group), devices, vmap_width))
        compile_times.append(time.perf_counter() - t_c)
        static_diff = {f: _fmt(getattr(group[0].config, f)) for f in STATIC_FIELDS
                       if getattr(group[0].config, f) != getattr(base, f)}
        log(f"group {g_i + 1}/{len(groups)}: {len(group)} member(s) (padded to {runners[-1].padded} over "
            f"{len(devices)} device(s), vmapped {runners[-1].vmap_width} at a time), "
            f"static {static_diff or 'as base'}; compiled in {compile_times[-1]:.1f} s")

    n_total = sum(m.config.episodes for m in members)
    bar = tqdm(total=n_total, unit="ep", desc="sweep", disable=not (progress and writer), dynamic_ncols=True,
               smoothing=0.1)
    logs: list = [None] * len(members)
    actors: list = [None] * len(members)
    states: list = [None] * len(members)
    fields: list = [None] * len(members)
    counters: dict[int, dict] = {}
    group_info = []
    compile_total = 0.0
    progress_eps: dict[int, int] = {}  # member index -> finished episodes (members started so far)
    succ100: dict[int, float] = {}

    def harvest(batch, host, rows):
        policy = learner_mod.make(batch[0].config).policy
        for j in rows:
            m = batch[j]
            logs[m.index] = host.log[j]
            fields[m.index] = host.log_fields
            actors[m.index] = np.asarray(policy(jax.tree_util.tree_map(lambda a, j=j: a[j], host.agent)))
            counters[m.index] = {"env_steps": int(host.env_steps[j]), "updates": int(host.agent.updates[j]),
                                 "completed": int(host.completed[j])}
            if keep_states:
                states[m.index] = jax.tree_util.tree_map(lambda a, j=j: a[j], host)

    for g_i, group in enumerate(groups):
        cfg = group[0].config
        runner = runners[g_i]
        compile_total += compile_times[g_i]
        static_diff = {f: _fmt(getattr(cfg, f)) for f in STATIC_FIELDS if getattr(cfg, f) != getattr(base, f)}
        t_g = time.perf_counter()
        batch = list(group)  # the members in the running batch, in batch order
        hp_host = stack_hyperparams([m.config for m in batch])
        hp = runner.put(hp_host)
        ts = runner.init(runner.put(member_keys([m.seed for m in batch])), hp)
        E = cfg.episodes
        eps_per_block = BLOCK_STEPS * cfg.num_envs / 90.0
        prev = np.zeros(len(batch))
        compactions = []
        while True:
            blocks = max(1, int(cfg.chunk_episodes / max(eps_per_block, 1e-3)))
            t_c = time.perf_counter()
            ts = runner.run(ts, hp, jnp.int32(blocks))
            completed = _to_host(ts.completed)[: len(batch)]
            chunk_s = time.perf_counter() - t_c
            mlog = _to_host(ts.log)[: len(batch)]
            rates = np.maximum(completed - prev, 0) / blocks  # episodes per block, per member
            prev = completed
            left = completed < E
            if left.any() and rates[left].min() > 0:
                eps_per_block = float(rates[left].min())
            for j, m in enumerate(batch):
                progress_eps[m.index] = int(completed[j])
            for j, v in enumerate(_last_success(mlog, ts.log_fields)):
                succ100[batch[j].index] = float(v)
            bar.update(sum(progress_eps.values()) - bar.n)
            sv = np.array(list(succ100.values()))
            bar.set_postfix({"group": f"{g_i + 1}/{len(groups)}",
                             "finished": f"{sum(v >= members[i].config.episodes for i, v in progress_eps.items())}"
                                         f"/{len(members)}",
                             "succ100_mean": f"{sv.mean():.2f}", "succ100_min": f"{sv.min():.2f}"}, refresh=False)
            if not left.any():
                break
            # Compaction: finished members still cost a full vmapped block each; once enough of them are
            # done, move the unfinished ones into a smaller batch (one more compilation, cached per size)
            # when the time it saves clearly exceeds that compilation.
            n_left = int(left.sum())
            new_padded = padded_members(n_left, len(devices), vmap_width)
            if compact and new_padded <= runner.padded // 2:
                remaining = float(np.max((E - completed[left]) / np.maximum(rates[left], 1e-3)))
                saved = remaining * chunk_s / blocks * (1.0 - new_padded / runner.padded)
                cached = _runner_key(cfg, n_left, devices, vmap_width) in _RUNNERS
                if compact == "always" or saved > (0.0 if cached else 2.0 * runners[g_i].compile_s) + 5.0:
                    host = _tree_to_host(ts)
                    harvest(batch, host, np.nonzero(~left)[0])
                    keep = np.nonzero(left)[0]
                    t_c = time.perf_counter()
                    runner = get_runner(cfg, n_left, devices, vmap_width)
                    c_s = time.perf_counter() - t_c
                    compile_total += c_s
                    hp_host = jax.tree_util.tree_map(lambda a: np.asarray(a)[keep], hp_host)
                    hp = runner.put(hp_host)
                    del ts
                    ts = runner.put(jax.tree_util.tree_map(lambda a: a[keep], host))
                    del host
                    batch = [batch[k] for k in keep]
                    prev = completed[keep]
                    compactions.append({"after_s": round(time.perf_counter() - t_g, 3), "members_left": n_left,
                                        "padded_members": runner.padded, "compile_s": round(c_s, 3),
                                        "estimated_saving_s": round(saved, 1)})
                    log(f"group {g_i + 1}: {n_left} member(s) left, compacted to a batch of {runner.padded} "
                        f"(compile {c_s:.1f} s, estimated saving {saved:.0f} s)")
        jax.block_until_ready(ts)
        harvest(batch, _tree_to_host(ts), range(len(batch)))
        run_s = time.perf_counter() - t_g
        group_info.append({"group": g_i, "members": [m.index for m in group],
                           "padded_members": runners[g_i].padded, "vmap_width": runners[g_i].vmap_width,
                           "static_overrides": static_diff, "compile_s": round(compile_times[g_i], 3),
                           "run_s": round(run_s, 3), "compactions": compactions})
        del ts
    bar.close()
    train_wall = time.perf_counter() - t_start

    # Evaluation of every member (one vmapped call per group: parameter shapes differ between groups).
    t_eval = time.perf_counter()
    evals = evaluate_members(members, actors, groups, eval_paths)
    eval_s = time.perf_counter() - t_eval
    wall_s = time.perf_counter() - t_start

    cols = [member_cols(lg, f) for lg, f in zip(logs, fields)]
    summary = build_summary(base, seeds, grid, members, cols, counters, evals, eval_paths,
                            wall_s=wall_s, train_wall_s=train_wall, compile_s=compile_total, eval_s=eval_s,
                            groups=group_info, devices=devices)
    if preset is not None:
        summary = {"preset": preset, "base_differs_from_preset": config_mod.differs_from_preset(base, preset),
                   **summary}
    if out and writer:
        write_outputs(out, members, cols, actors, summary, grid)
        log(f"sweep written to {out}")
    return SweepResult(members=members, logs=logs, actors=actors, summary=summary,
                       states=states if keep_states else None, log_fields=fields)


def member_actor_apply(config: TrainConfig):
    """``actor_apply(params, obs) -> action`` for members of ``config``'s static shape (cached)."""
    key = static_key(config)
    if key not in _ACTOR_APPLY:
        learner = learner_mod.make(config)

        def actor_apply(params, obs):
            return learner.actor_apply(params, obs)[..., 0]

        _ACTOR_APPLY[key] = actor_apply
    return _ACTOR_APPLY[key]


_ACTOR_APPLY: dict[tuple, Any] = {}


def evaluate_members(members, actors, groups, eval_paths) -> list[list[dict]]:
    """Evaluation records (one per path) of every member, via :func:`tracking.run_policies`."""
    from maritime_jax.tasks import tracking

    if not eval_paths:
        return [[] for _ in members]
    cases = tracking.make_cases(list(eval_paths))
    out: list = [None] * len(members)
    for group in groups:
        apply = member_actor_apply(group[0].config)
        params = np.stack([actors[m.index] for m in group])
        vessel = get_vessel(group[0].config.vessel)  # static field: one vessel per group
        res = tracking.run_policies(controllers.rl_controller(apply, vessel.max_rudder), params, cases, vessel)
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


def build_summary(base, seeds, grid, members, cols, counters, evals, eval_paths, *, wall_s, train_wall_s,
                  compile_s, eval_s, groups, devices) -> dict:
    import jax

    rows = []
    for m, c, ev in zip(members, cols, evals):
        succ = c["success"]
        rows.append({
            "member": m.index, "seed": m.seed, "values": {k: _fmt(v) if isinstance(v, tuple) else v
                                                          for k, v in m.values.items()},
            "label": m.label,
            "success_rate_last_500": float(succ[-500:].mean()) if len(succ) else 0.0,
            "success_rate_all": float(succ.mean()) if len(succ) else 0.0,
            "episodes": int(len(c["episode"])),
            **{k: counters[m.index][k] for k in ("env_steps", "updates")},
            "eval": {r["path"]: {"d_rmse": r["d_rmse"], "reached_fraction": r["waypoints_reached_fraction"],
                                 "completed": r["completed"]} for r in ev},
            "config": m.config.to_dict(),
        })
    by_value = []
    labels = list(dict.fromkeys(m.label for m in members))
    for label in labels:
        rs = [r for r in rows if r["label"] == label]
        s500 = np.array([r["success_rate_last_500"] for r in rs])
        entry = {"label": label, "values": rs[0]["values"], "members": [r["member"] for r in rs],
                 "n": len(rs), "success_rate_last_500": _mean_std(s500),
                 "reach_95_last_500": int((s500 >= SUCCESS_TARGET).sum()),
                 "eval": {}}
        for p in eval_paths:
            entry["eval"][p] = {"d_rmse": _mean_std([r["eval"][p]["d_rmse"] for r in rs]),
                                "reached_fraction": _mean_std([r["eval"][p]["reached_fraction"] for r in rs])}
        by_value.append(entry)
    total_steps = sum(r["env_steps"] for r in rows)
    total_updates = sum(r["updates"] for r in rows)
    run_s = max(train_wall_s - compile_s, 1e-9)
    return {
        "members": len(members), "seeds": seeds, "grid": {k: [_fmt(v) for v in vs] for k, vs in grid.items()},
        "compiled_groups": len(groups),
        "grouping": ("members differing only in traced fields (and seed) share one compiled, sharded, "
                     "vmapped run_blocks; each distinct value of a static field "
                     f"({', '.join(STATIC_FIELDS)}) is a separate compiled group, run one after another"),
        "wall_s": round(wall_s, 3), "train_wall_s": round(train_wall_s, 3), "compile_s": round(compile_s, 3),
        "run_s": round(run_s, 3), "eval_s": round(eval_s, 3),
        "members_per_s": round(len(members) / max(wall_s, 1e-9), 5),
        "env_steps_per_s": round(total_steps / run_s, 1), "updates_per_s": round(total_updates / run_s, 1),
        "reach_95_last_500": int(sum(r["success_rate_last_500"] >= SUCCESS_TARGET for r in rows)),
        "eval_paths": list(eval_paths),
        "by_value": by_value,
        "groups": groups,
        "devices": [str(d) for d in devices], "device_count": len(devices),
        "process_count": jax.process_count(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "machine": platform.machine(), "jax": jax.__version__,
        "base_config": base.to_dict(),
        "member_results": rows,
    }


def summary_csv(summary: dict) -> str:
    rows = summary["member_results"]
    paths = summary["eval_paths"]
    swept = list(summary["grid"])
    cfg_fields = list(FIELDS)
    out = io.StringIO()
    w = csv.writer(out)
    w.writerow(["member", "seed", *swept, "success_rate_last_500", "success_rate_all", "episodes", "env_steps",
                "updates", *[f"d_rmse[{p}]" for p in paths], *[f"reached_fraction[{p}]" for p in paths],
                *[f"cfg.{f}" for f in cfg_fields]])
    for r in rows:
        w.writerow([r["member"], r["seed"], *(r["values"][s] for s in swept), f"{r['success_rate_last_500']:.6g}",
                    f"{r['success_rate_all']:.6g}", r["episodes"], r["env_steps"], r["updates"],
                    *[f"{r['eval'][p]['d_rmse']:.6g}" for p in paths],
                    *[f"{r['eval'][p]['reached_fraction']:.6g}" for p in paths],
                    *[_fmt(r["config"][f]) if not isinstance(r["config"][f], list) else
                      "x".join(map(str, r["config"][f])) for f in cfg_fields]])
    return out.getvalue()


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
    _write(os.path.join(out, METRICS_FILE), metrics_csv(members, cols, swept))
    _write(os.path.join(out, SUMMARY_FILE), json.dumps(summary, indent=2) + "\n")
    _write(os.path.join(out, SUMMARY_CSV), summary_csv(summary))
    np.savez(os.path.join(out, ACTORS_FILE), **{f"m{m.index}": np.asarray(a) for m, a in zip(members, actors)})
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
    _write(os.path.join(out, README_FILE), _readme(summary))


def load_member_policy(sweep_dir: str, member: int):
    """``(actor_apply, actor_params)`` of member ``member`` of a sweep directory (for re-evaluation)."""
    import jax

    summary = json.load(open(os.path.join(sweep_dir, SUMMARY_FILE)))
    rows = {r["member"]: r for r in summary["member_results"]}
    if member not in rows:
        raise SweepError(f"{sweep_dir} has no member {member} (members 0..{len(rows) - 1})")
    config = config_mod.from_dict(rows[member]["config"])
    with np.load(os.path.join(sweep_dir, ACTORS_FILE)) as z:
        params = z[f"m{member}"]
    return member_actor_apply(config), jax.device_put(params)


# ----------------------------------------------------------------------------- CLI


