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
- :data:`~maritime_jax.training.sweep.grid.HOST_FIELDS` (``select_paths``) are used on the host after
  training only: members that differ only in them share a group too.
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
the CLI requests them before JAX starts, see :func:`maritime_jax.host.configure`; measured 2 devices ~2x faster
than 1 for 16 members on a 2-core CPU), every GPU of a box, and every host of a cluster after
``jax.distributed.initialize()`` (``--distributed`` or ``JAX_COORDINATOR_ADDRESS``; outputs are
gathered with ``multihost_utils.process_allgather`` and written by process 0).

Outputs of a sweep directory (:data:`~.state.SWEEP_FILES`): ``config.json`` (base config, grid, seeds),
``metrics.csv`` (one row per member × finished episode), ``summary.json`` / ``summary.csv`` (every
member's config, final metrics and evaluation; per grid value aggregates; wall and compile time),
``actors.npz`` (final actor parameters of every member, see :func:`~.report.load_member_policy`),
``success.png`` / ``returns.png`` (median and interquartile band over seeds per grid value),
``README.md`` (what the directory holds and how the members were grouped), ``checkpoint.npz`` and
``tensorboard/member_NNN/`` (TensorBoard event files, one run per member: :mod:`maritime_jax.training.tensorboard`).

Resume: after every chunk the sweep writes ``checkpoint.npz`` atomically (the finished members' logs,
actors and counters, the running batch's whole training state with its replay buffers trimmed to the
filled rows, and where it stands: group, batch, compactions, timings). ``sweep --out DIR --resume``
continues from it; with the same devices, ``vmap_width`` and compaction decisions, the batch then
runs the same compiled program from the same state, so the result equals the uninterrupted
sweep's bit for bit. A checkpoint holds the batch's replay buffers (up to members × rows × 48
bytes), so a chunk costs one such write: raise ``chunk_episodes`` if that shows. With several
processes, every process reads the checkpoint, so the directory must be shared.

The package's modules: :mod:`.grid` (``--set`` grids, members, groups), :mod:`.runner` (the compiled,
sharded group), :mod:`.state` (``config.json`` and the checkpoint format), :mod:`.driver`
(:func:`run_sweep`: the groups through the host chunk loop of :mod:`maritime_jax.training.chunks`),
:mod:`.report` (metrics, evaluation, summary, files, :func:`load_member_policy`).
"""

from maritime_jax.agents.learner import policy_apply as member_actor_apply
from maritime_jax.training.sweep.driver import run_sweep
from maritime_jax.training.sweep.grid import (
    DEFAULT_EVAL_PATHS, MAX_MEMBERS, STATIC_FIELDS, SUCCESS_TARGET, SWEEPABLE, UNSWEEPABLE, Member, SweepError,
    format_value, grid_label, group_members, make_members, member_keys, parse_grid, stack_hyperparams, static_key,
)
from maritime_jax.training.sweep.report import (
    SweepResult, build_summary, evaluate_members, format_report, load_member_policy, member_cols, metrics_csv,
    summary_csv, write_outputs,
)
from maritime_jax.training.sweep.runner import MEMBER_AXIS, GroupRunner, get_runner, member_layout, padded_members
from maritime_jax.training.sweep.state import (
    ACTORS_FILE, CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, README_FILE, SUMMARY_CSV, SUMMARY_FILE, SWEEP_FILES,
    config_record, load_checkpoint, read_config, resume_args, save_checkpoint,
)

__all__ = [
    "ACTORS_FILE", "CHECKPOINT_FILE", "CONFIG_FILE", "DEFAULT_EVAL_PATHS", "GroupRunner", "MAX_MEMBERS",
    "MEMBER_AXIS", "METRICS_FILE", "Member", "README_FILE", "STATIC_FIELDS", "SUCCESS_TARGET", "SUMMARY_CSV",
    "SUMMARY_FILE", "SWEEPABLE", "SWEEP_FILES", "SweepError", "SweepResult", "UNSWEEPABLE", "build_summary",
    "config_record", "evaluate_members", "format_report", "format_value", "get_runner", "grid_label",
    "group_members", "load_checkpoint", "load_member_policy", "make_members", "member_actor_apply", "member_cols",
    "member_keys", "member_layout", "metrics_csv", "padded_members", "parse_grid", "read_config", "resume_args",
    "run_sweep", "save_checkpoint", "stack_hyperparams", "static_key", "summary_csv", "write_outputs",
]
