"""Sweep grids: ``--set FIELD=v1,v2`` parsing, the members (grid points x seeds) and their compiled groups.

Members that differ only in :data:`~maritime_jax.training.config.TRACED_FIELDS` (and the seed) form one
group, trained by one compiled call; each distinct combination of :data:`STATIC_FIELDS` is its own group.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Sequence

import numpy as np

from maritime_jax.training import config as config_mod
from maritime_jax.training import records
from maritime_jax.training.config import FIELDS, TRACED_FIELDS, TrainConfig

DEFAULT_EVAL_PATHS = ("eight-bottom-first", "ellipse-starboard")
UNSWEEPABLE = ("seed", "chunk_episodes")
SWEEPABLE = tuple(f for f in FIELDS if f not in UNSWEEPABLE)
HOST_FIELDS = ("select_paths",)
"""Sweepable fields that the compiled program never sees (the policy selection's validation set, used on
the host after training): members that differ only in them share one compiled group."""
STATIC_FIELDS = tuple(f for f in FIELDS if f not in TRACED_FIELDS and f not in UNSWEEPABLE and f not in HOST_FIELDS)
"""Fields that change the compiled program: one compiled group per distinct combination."""
SUCCESS_TARGET = 0.95
MAX_MEMBERS = 100_000
"""Most members a sweep may have (every member is a Python config object and a row of every output)."""


class SweepError(records.RecordError):
    """A bad grid, member config, output directory or sweep file (reported by the CLI as one line)."""


def format_value(v) -> str:
    """A grid value as text: tuples (layer sizes) as ``64x64``, floats in ``%g``."""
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
    return ", ".join(f"{k}={format_value(v)}" for k, v in values.items()) or "all seeds"


def make_members(base: TrainConfig, seeds: int, grid: dict[str, tuple] | None = None) -> list[Member]:
    """Grid points (product of ``grid``, in order) × seeds ``base.seed + i``; seeds vary fastest."""
    if not isinstance(seeds, int) or seeds < 1:
        raise SweepError(f"--seeds must be a positive integer, got {seeds!r}")
    grid = dict(grid or {})
    names = list(grid)
    n = seeds * math.prod(len(grid[k]) for k in names)
    if n > MAX_MEMBERS:
        raise SweepError(f"{n} members (seeds x grid points) is more than the supported {MAX_MEMBERS}")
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
    """What selects the compiled program: the static fields, and the static properties of traced ones
    (a current, per-episode draws, a target-based stop, a policy average). Members with equal keys share
    one program."""
    return tuple((f, getattr(config, f)) for f in STATIC_FIELDS) + (
        ("has_current", config_mod.has_current(config)), ("randomises", config_mod.randomises_disturbances(config)),
        ("has_target", config_mod.has_target(config)), ("has_policy_average", config_mod.has_policy_average(config)))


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

