"""Uniform, irrotational ocean current (Fossen 2011, ch. 10): kinematics shared by the simulator.

The current has speed ``V_c`` (U_des) and direction ``beta_c`` (rad, the direction it flows towards,
from the earth x-axis). With a current the state's ``u, v`` are velocities relative to the water: the
hull, propeller and rudder forces use them unchanged, and for a constant irrotational current the
rigid-body equations hold in relative velocity (Fossen's Property 10.1; the MMG Coriolis terms use
the linear-velocity-independent parametrisation of C_RB). Only the kinematics see the current:

- earth-frame position rate ``x_dot = u cos psi - v sin psi + V_c cos beta_c`` (y likewise),
- ground velocity in the body frame ``(u + u_c, v + v_c)`` with ``u_c = V_c cos(beta_c - psi)``,
  ``v_c = V_c sin(beta_c - psi)``; the wind force and the course over ground use it.

A current is passed around as ``None`` (none: the calm-water code, not one extra operation) or the
triple ``(V_c, cos beta_c, sin beta_c)`` from :func:`terms`. See ``docs/physics.md, "Ocean current"``.
"""

from __future__ import annotations

import jax
import numpy as np

from maritime_jax.sim.fastmath import sincos

MAX_CURRENT = 0.5
"""Largest current speed (U_des) accepted at the Python boundary (no numerical limit: the current only
enters the kinematics; beyond half the design speed a ship barely makes way against it)."""


def is_static_zero(speed) -> bool:
    """True if ``speed`` is ``None`` or a concrete (not traced) value that is zero everywhere."""
    if speed is None:
        return True
    if isinstance(speed, jax.core.Tracer):
        return False
    try:
        return bool(np.all(np.asarray(speed) == 0))
    except (TypeError, ValueError):
        return False


def terms(current_speed, current_dir):
    """``None`` for a static zero current, else ``(V_c, cos beta_c, sin beta_c)``."""
    if is_static_zero(current_speed):
        return None
    s, c = sincos(current_dir)
    return current_speed, c, s


def body(current, cpsi, spsi):
    """Current velocity ``(u_c, v_c)`` in the body frame of a ship with heading cos/sin ``(cpsi, spsi)``."""
    vc, cc, sc = current
    return vc * (cc * cpsi + sc * spsi), vc * (sc * cpsi - cc * spsi)


def earth(current):
    """Current velocity ``(V_c cos beta_c, V_c sin beta_c)`` in the earth frame."""
    vc, cc, sc = current
    return vc * cc, vc * sc
