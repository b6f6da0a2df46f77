"""The paper's training task as a pure, vmappable environment in gymnax style.

One episode: the ship (``EnvParams.vessel``, the paper's KCS by default) starts at the origin with ``[1, 0, 0, 0, 0, 0, 0]`` and must reach a destination
drawn at an integer radius in ``{min_radius, ..., max_radius}`` L and a uniform angle. Action: one
float in [-1, 1], the commanded rudder as a fraction of the vessel's rudder limit (35° for KCS). Observation (4): ``[e, chi_e, d, r]``
(:func:`maritime_jax.control.guidance.observe` against the line origin -> destination). Reward: +100 on the
step that reaches the goal (distance <= ``goal_radius``), else 0. Terminated: goal reached, or goal
passed (the ship is beyond the goal along the line *and* moving away from it). Truncated (not
terminal: bootstrap through it): ``max_steps`` steps.

``reset(key, params) -> (obs, state)`` and ``step(key, state, action, params) -> (obs, state, reward,
terminated, truncated, info)`` act on one ship; ``jax.vmap`` them for many. :func:`step_autoreset`
draws a fresh random destination for every new episode and returns the true final observation in
``info["final_obs"]`` for the replay buffer.

Disturbances: with ``EnvParams.ranges`` every episode draws its wind and current uniformly from the
ranges at reset (:mod:`maritime_jax.tasks.disturbances`) into ``EnvState.disturbance``, and
:func:`step` uses them; a fixed current (``EnvParams.current_*``) is stored there the same way. With
neither, ``EnvState.disturbance`` is ``None`` and the fixed ``EnvParams.wind_*`` apply: the calm and
fixed-wind programs (and their checkpoints) are exactly those without this feature. The observation
stays the four values above, its course error from the course over ground.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
from flax import struct

from maritime_jax import sim
from maritime_jax.control import guidance
from maritime_jax.sim import KCS, Vessel
from maritime_jax.sim.current import is_static_zero
from maritime_jax.tasks import disturbances
from maritime_jax.tasks.disturbances import Disturbance, DisturbanceRanges


@struct.dataclass
class EnvParams:
    """Task parameters (a pytree: wind, vessel and thresholds vmap like data).

    ``wind_speed`` in U (the vessel's speed unit), ``wind_dir`` rad (direction blown towards), radii in L;
    ``current_speed`` U and ``current_dir`` rad (direction it flows towards). ``ranges``: ``None``
    (every episode gets the fixed wind and current above) or a :class:`DisturbanceRanges` each
    episode draws from (the fixed values are then unused). ``substeps`` (static) is the RK4 sub-step
    count of the simulator.
    """

    wind_speed: float = 0.0
    wind_dir: float = 0.0
    vessel: Vessel = KCS
    max_steps: int = 160
    min_radius: int = 8
    max_radius: int = 27
    goal_radius: float = 0.5
    reward_goal: float = 100.0
    current_speed: float = 0.0
    current_dir: float = 0.0
    ranges: DisturbanceRanges | None = None
    substeps: int = struct.field(pytree_node=False, default=sim.DEFAULT_SUBSTEPS)


@struct.dataclass
class EnvState:
    """One ship's episode: ``ship`` (7,), ``origin`` and ``goal`` (2,) in L, step count ``t``, and the
    episode's wind and current ``disturbance`` (scalars), or ``None``: ``EnvParams``' fixed wind, no current."""

    ship: jax.Array
    origin: jax.Array
    goal: jax.Array
    t: jax.Array
    disturbance: Disturbance | None = None


OBS_DIM = guidance.OBS_DIM
ACTION_DIM = 1


def goal_from_uniform(u_radius, u_angle, params: EnvParams):
    """Destination(s) (..., 2) from two U[0, 1) draws: integer radius in [min, max] L, angle in [0, 2pi)."""
    span = params.max_radius - params.min_radius + 1
    radius = params.min_radius + jnp.minimum(jnp.floor(u_radius * span), span - 1)
    angle = 2.0 * jnp.pi * u_angle
    return radius[..., None] * jnp.stack([jnp.cos(angle), jnp.sin(angle)], axis=-1)


def sample_goal(key, params: EnvParams):
    """Destination (2,) at an integer radius uniform in [min_radius, max_radius], uniform angle."""
    u = jax.random.uniform(key, (2,))
    return goal_from_uniform(u[0], u[1], params)


def draw_disturbances(key, params: EnvParams, shape=()) -> Disturbance | None:
    """Episode disturbances of ``shape``: drawn from ``params.ranges``; without ranges the fixed ones of
    ``params`` if it has a current, else ``None`` (the fixed wind is read from ``params`` by :func:`step`).

    The draw uses ``fold_in(key, 1)``, so a caller's other draws from ``key`` are those of a run
    without disturbances."""
    if params.ranges is not None:
        return disturbances.draw(jax.random.fold_in(key, 1), params.ranges, shape)
    if is_static_zero(params.current_speed):
        return None
    return disturbances.fixed(params.wind_speed, params.wind_dir, params.current_speed, params.current_dir, shape)


def reset(key, params: EnvParams = EnvParams()):
    """Start a new episode: returns ``(obs (4,), EnvState)``."""
    return reset_to(sample_goal(key, params), draw_disturbances(key, params))


def reset_to(goal, disturbance: Disturbance | None = None):
    """A new episode towards destination ``goal`` (2,) in ``disturbance`` (:func:`draw_disturbances`):
    ``(obs (4,), EnvState)``."""
    state = EnvState(ship=sim.initial_state(), origin=jnp.zeros(2, jnp.float32), goal=goal,
                     t=jnp.zeros((), jnp.int32), disturbance=disturbance)
    return observe(state), state


def observe(state: EnvState):
    """Observation (4,) of ``state`` (course error from the course over ground in its current)."""
    current = None if state.disturbance is None else state.disturbance.current
    return guidance.observe(state.ship, state.origin, state.goal, current)


def _conditions(state: EnvState, params: EnvParams):
    """``(V_w, beta_w, V_c, beta_c)`` of the episode (``V_c`` ``None``: no current)."""
    d = state.disturbance
    if d is None:
        return params.wind_speed, params.wind_dir, None, None
    return d.wind_speed, d.wind_dir, d.current_speed, d.current_dir


def step(key, state: EnvState, action, params: EnvParams = EnvParams()):
    """Advance one 0.3 step with rudder command ``action·max_rudder`` (``action`` shape () or (1,)) in the
    episode's wind and current (``state.disturbance``, else ``params``' fixed wind).

    Returns ``(obs, state, reward, terminated, truncated, info)``; ``key`` is unused (the dynamics are
    deterministic) but kept for the gymnax signature.
    """
    del key
    # One ship (trace time): a batched state must go through jax.vmap, not index ships as state columns.
    chex.assert_shape([state.ship, state.goal], [(sim.STATE_DIM,), (2,)])
    chex.assert_size(action, 1)
    delta_c = guidance.action_to_rudder(jnp.reshape(action, ()), params.vessel.max_rudder)
    u, v, r, x, y, psi, delta = (state.ship[i] for i in range(sim.STATE_DIM))
    ws, wd, cs, cd = _conditions(state, params)
    ship = jnp.stack(sim.step_soa(u, v, r, x, y, psi, delta, delta_c, ws, wd, params.vessel, sim.DT,
                                  params.substeps, *(() if cs is None else (cs, cd))))
    state = state.replace(ship=ship, t=state.t + 1)
    obs = observe(state)
    to_goal = state.goal - ship[3:5]
    reached = obs[2] <= params.goal_radius
    cpsi, spsi = jnp.cos(ship[5]), jnp.sin(ship[5])
    vel = jnp.stack([ship[0] * cpsi - ship[1] * spsi, ship[0] * spsi + ship[1] * cpsi])
    if cs is not None:  # ground velocity = water-relative + current
        vel = vel + cs * jnp.stack([jnp.cos(cd), jnp.sin(cd)])
    beyond = jnp.dot(state.goal - state.origin, to_goal) < 0.0  # angle(goal-origin, goal-pos) > 90°
    leaving = jnp.dot(to_goal, vel) < 0.0  # angle(goal-pos, ground velocity) > 90°
    passed = beyond & leaving & ~reached
    terminated = reached | passed
    truncated = (state.t >= params.max_steps) & ~terminated
    reward = jnp.where(reached, params.reward_goal, 0.0).astype(jnp.float32)
    info = {"reached": reached, "passed": passed}
    return obs, state, reward, terminated, truncated, info


def step_autoreset(key, state: EnvState, action, params: EnvParams = EnvParams()):
    """:func:`step`, then a fresh episode (new random destination) where the episode ended.

    ``info["final_obs"]`` holds the observation the step actually reached (before any reset).
    """
    k_step, k_reset = jax.random.split(key)
    obs, state, reward, terminated, truncated, info = step(k_step, state, action, params)
    done = terminated | truncated
    obs_reset, state_reset = reset(k_reset, params)
    new_state = jax.tree_util.tree_map(lambda a, b: jnp.where(done, a, b), state_reset, state)
    new_obs = jnp.where(done, obs_reset, obs)
    info = dict(info, final_obs=obs)
    return new_obs, new_state, reward, terminated, truncated, info
