"""Minimal turning-circle and zig-zag metrics (definitions of ``kvlcc2_mmg.md``) for the accuracy tests.

A run steps the dynamics at a fixed ``dt`` from straight running ``[1, 0, 0, 0, 0, 0, 0]`` with the
rudder command held over each step. Turning circle: advance (x) and transfer (|y|) at 90° of heading
change, tactical diameter (|y|) at 180°, each linearly interpolated between the two steps around the
crossing (lengths in L). Zig-zag a/a starting to ``sign``: after every step, a command ``+a`` with
``psi >= a`` becomes ``-a`` and ``-a`` with ``psi <= -a`` becomes ``+a`` (from the next step); the 1st
and 2nd overshoots are the heading extremes beyond ±a between the 1st and 2nd, and the 2nd and 3rd
switch (degrees). ``trajectory(step_fn, command_fn, n)`` serves the float64 reference and the float32
JAX step alike.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

START = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def turning_metrics(traj) -> dict:
    """``{"advance", "transfer", "tactical"}`` (L) of a turning-circle trajectory ``(n, 7)``."""
    psi = np.abs(traj[:, 5])
    out = {}
    for name, angle in (("90", math.pi / 2), ("180", math.pi)):
        k = int(np.argmax(psi >= angle))
        assert psi[k] >= angle > psi[k - 1], f"run too short to reach {name} degrees"
        f = (angle - psi[k - 1]) / (psi[k] - psi[k - 1])
        out[name] = traj[k - 1, 3:5] + f * (traj[k, 3:5] - traj[k - 1, 3:5])
    return {"advance": out["90"][0], "transfer": abs(out["90"][1]), "tactical": abs(out["180"][1])}


def zigzag_overshoots(psi, commands, sign) -> tuple[float, float, list[int]]:
    """``(overshoot_1, overshoot_2, switch_steps)`` from the headings ``psi`` (n + 1,) and commands (n,)."""
    c = np.sign(np.asarray(commands))
    sw = [int(k) for k in np.nonzero(c[1:] != c[:-1])[0] + 1]  # step k's state decided the switch
    assert len(sw) >= 3, f"only {len(sw)} rudder switches"
    p = np.degrees(sign * np.asarray(psi))
    a = abs(math.degrees(float(commands[0])))
    return float(p[sw[0]:sw[1] + 1].max() - a), float(-p[sw[1]:sw[2] + 1].min() - a), sw[:3]


def zigzag_command(angle_rad, sign):
    """``next_command(command, psi)`` of the a/a zig-zag (works on floats and on JAX scalars)."""
    a = angle_rad

    def nxt(cmd, psi):
        up = (cmd > 0) & (psi >= a)
        down = (cmd < 0) & (psi <= -a)
        return jnp.where(up, -a, jnp.where(down, a, cmd)) if isinstance(psi, jax.Array) else (
            -a if up else (a if down else cmd))

    return sign * a, nxt


def reference_run(model, first, nxt, n, dt):
    """Float64 run of ``n`` steps of the reference: states (n + 1, 7) and commands (n,)."""
    s, cmd = START.copy(), first
    states, cmds = [s], []
    for _ in range(n):
        cmds.append(cmd)
        s = model.step(s, cmd, dt=dt)
        states.append(s)
        cmd = nxt(cmd, float(s[5]))
    return np.stack(states), np.array(cmds)


def jax_run(sim, vessel, first, nxt, n, dt, substeps):
    """The same run with the float32 JAX ``step_soa`` in one jitted scan."""
    def body(carry, _):
        s, cmd = carry
        s2 = sim.step_soa(*s, cmd, 0.0, 0.0, vessel, dt, substeps)
        return (s2, nxt(cmd, s2[5])), (jnp.stack(s2), cmd)

    s0 = tuple(jnp.float32(x) for x in START)
    _, (states, cmds) = jax.jit(lambda: jax.lax.scan(body, (s0, jnp.float32(first)), None, length=n))()
    return np.concatenate([START[None], np.asarray(states, np.float64)]), np.asarray(cmds, np.float64)
