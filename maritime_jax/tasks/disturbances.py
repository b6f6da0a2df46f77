"""Per-episode wind and current: the episode's draw, the ranges it is drawn from, and their checks.

Each quantity (wind speed ``V_w`` and direction ``beta_w``, current speed ``V_c`` and direction
``beta_c``; speeds in U_des, directions in rad, towards, from the earth x-axis) is drawn independently
and uniformly from ``[lo, hi]`` at every reset: ``lo + (hi - lo)·U`` with ``U ~ U[0, 1)``, which is
exactly ``lo`` for a degenerate range ``lo = hi`` (a fixed disturbance).
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from maritime_jax.sim.current import MAX_CURRENT

NAMES = ("wind_speed", "wind_dir", "current_speed", "current_dir")
SPEED_LIMITS = {"current_speed": (0.0, MAX_CURRENT)}
"""Envelope (U_des) of the current speed; the wind speed's is the vessel's (``wind_max``), the directions
only need to be finite."""


@struct.dataclass
class Disturbance:
    """One episode's wind and current (scalars, or arrays of one batch shape); ``current_speed`` and
    ``current_dir`` ``None`` means no current (the calm-water code, not a traced zero)."""

    wind_speed: Any = 0.0
    wind_dir: Any = 0.0
    current_speed: Any = 0.0
    current_dir: Any = 0.0

    @property
    def current(self):
        """``(V_c, beta_c)``, the form :func:`maritime_jax.control.guidance.observe` takes (``None``: none)."""
        return None if self.current_speed is None else (self.current_speed, self.current_dir)


@struct.dataclass
class DisturbanceRanges:
    """``[lo, hi]`` (shape (2,)) of each quantity of :class:`Disturbance`; the current's may be ``None`` (none)."""

    wind_speed: Any
    wind_dir: Any
    current_speed: Any = None
    current_dir: Any = None


def draw(key, ranges: DisturbanceRanges, shape=()) -> Disturbance:
    """Independent uniform draws, one :class:`Disturbance` of ``shape`` (exactly ``lo`` when ``lo = hi``)."""
    u = jax.random.uniform(key, shape + (len(NAMES),))
    vals = {}
    for i, name in enumerate(NAMES):
        if getattr(ranges, name) is None:
            vals[name] = None
            continue
        r = jnp.asarray(getattr(ranges, name), jnp.float32)
        lo, hi = r[..., 0], r[..., 1]
        vals[name] = lo + (hi - lo) * u[..., i]
    return Disturbance(**vals)


def fixed(wind_speed=0.0, wind_dir=0.0, current_speed=0.0, current_dir=0.0, shape=()) -> Disturbance:
    """A fixed disturbance as float32 arrays of ``shape``."""
    vals = (wind_speed, wind_dir, current_speed, current_dir)
    return Disturbance(*(jnp.broadcast_to(jnp.asarray(v, jnp.float32), shape) for v in vals))


def check_range(name: str, rng, wind_max: float | None = None) -> tuple[float, float]:
    """Validated ``(lo, hi)`` floats of the range of ``name`` (one of :data:`NAMES`); else ``ValueError``.

    ``lo <= hi``, both finite, and for the speeds inside the simulator's envelope (the wind's upper
    bound is the vessel's ``wind_max``; unchecked if None).
    """
    try:
        lo, hi = (float(a) for a in rng)
    except (TypeError, ValueError):
        raise ValueError(f"{name}_range must be two numbers lo,hi, got {rng!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"{name}_range must be finite, got {lo:g},{hi:g}")
    if lo > hi:
        raise ValueError(f"{name}_range has lo > hi ({lo:g} > {hi:g}); give lo,hi with lo <= hi")
    limits = {**SPEED_LIMITS, "wind_speed": (0.0, math.inf if wind_max is None else float(wind_max))}
    if name in limits:
        a, b = limits[name]
        if lo < a or hi > b:
            raise ValueError(f"{name}_range {lo:g},{hi:g} is outside the envelope [{a:g}, {b:g}] U_des")
    return lo, hi


def parse_range(text: str) -> tuple[float, float]:
    """``"lo,hi"`` (or ``"lo:hi"``, for ``sweep --set``) -> ``(lo, hi)``; ``ValueError`` if not two numbers."""
    parts = text.replace(":", ",").split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"expected a range lo,hi (two numbers), got {text!r}") from None
