"""Guards of a training run: the memory it needs must fit the machine, and its numbers must stay finite.

- :func:`check_fits`: the training state of a config (replay buffer, networks, optimiser states, the
  ships) is sized with ``jax.eval_shape`` (nothing is allocated or compiled) and a run whose estimate
  exceeds the machine's physical memory is refused with one line, instead of swapping or hanging.
- :func:`divergence_guard`: a ``progress_fn`` callback (:mod:`maritime_jax.training.chunks`) that
  raises :class:`Diverged` at the end of the first chunk whose parameters (or optimiser states) or
  losses are not finite. Put before the callback that writes the checkpoint, the run directory
  keeps the last finite checkpoint.
"""

from __future__ import annotations

import os

import numpy as np

from maritime_jax.training.records import RecordError

STATE_COPIES = 2
"""Copies of the training state the estimate counts: the state and the chunk program's working copy
and temporaries (the state is donated, so a third full copy is never live)."""
COMPACTION_COPIES = 1
"""Further copies a sweep of several members counts: compacting its unfinished members builds the
smaller batch while the larger one is still live."""


class Diverged(RecordError):
    """A training run whose parameters or losses became non-finite."""


def physical_memory() -> int | None:
    """Bytes of physical memory of this machine (None where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return None


def state_bytes(config) -> int:
    """Bytes of one member's training state for ``config`` (abstract evaluation: nothing allocated)."""
    import jax

    from maritime_jax.training import config as config_mod
    from maritime_jax.training.loop import make_train

    shapes = jax.eval_shape(make_train(config)[0], jax.random.PRNGKey(0), config_mod.hyperparams(config))
    return int(sum(int(np.prod(x.shape, dtype=np.int64)) * x.dtype.itemsize for x in jax.tree_util.tree_leaves(shapes)))


def check_fits(config, members: int = 1, memory: int | None = None) -> int:
    """The estimated bytes ``members`` runs of ``config`` need (:data:`STATE_COPIES` copies of the
    state, and :data:`COMPACTION_COPIES` more for several members); :class:`RecordError` (one line,
    naming the sizes that drive it) if more than ``memory`` (default :func:`physical_memory`)."""
    need = (STATE_COPIES + (COMPACTION_COPIES if members > 1 else 0)) * members * state_bytes(config)
    memory = physical_memory() if memory is None else memory
    if memory is not None and need > memory:
        raise RecordError(
            f"this run needs about {need / 2**30:.1f} GiB (buffer_size {config.buffer_size} transitions, num_envs "
            f"{config.num_envs} ships{f', {members} members' if members > 1 else ''}) but the machine has "
            f"{memory / 2**30:.1f} GiB; lower --buffer-size or --num-envs")
    return need


def nonfinite_leaves(tree) -> list[str]:
    """Paths of the floating-point leaves of ``tree`` holding a NaN or an infinity."""
    import jax

    bad = []
    for path, leaf in jax.tree_util.tree_leaves_with_path(tree):
        x = np.asarray(leaf)
        if np.issubdtype(x.dtype, np.floating) and not np.isfinite(x).all():
            bad.append(jax.tree_util.keystr(path))
    return bad


def divergence_guard(kept, resume_hint: str):
    """A callback raising :class:`Diverged` after a chunk whose learner state (``chunk.state.agent``:
    parameters, target networks, optimiser states) or running loss sums (``chunk.state.loss_sum``: any
    non-finite loss of an update makes them non-finite) are not finite; ``kept()``: what the run
    directory holds then (text), ``resume_hint``: what to do next; both go in the message."""
    def on_chunk(chunk) -> None:
        bad = nonfinite_leaves(chunk.state.agent)
        if bad or not np.isfinite(np.asarray(chunk.state.loss_sum)).all():
            what = f"parameters ({bad[0]}{', ...' if len(bad) > 1 else ''})" if bad else "losses"
            raise Diverged(f"training diverged in episodes {int(chunk.previous[0])}-{int(chunk.completed[0])}: "
                           f"non-finite {what}; {kept()}; {resume_hint}")

    return on_chunk
