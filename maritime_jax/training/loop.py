"""The whole training run as one pure, jittable, vmappable function (PureJaxRL style).

``make_train(config, learner=None) -> (init, run_blocks, train)``; ``learner`` (default
``agents.learner.make(config)``, i.e. ``config.algo``) is a :class:`~maritime_jax.agents.learner.Learner`:
the loop knows nothing of the algorithm beyond its ``init``/``act``/``update`` functions, its state's
``updates`` counter and its ``metric_names``.

- ``init(key, hp) -> TrainState``: the learner's state, empty replay buffer, ``num_envs`` ships.
- ``run_blocks(ts, hp, max_blocks) -> TrainState``: advance by at most ``max_blocks`` blocks (stops
  early when every episode is done). The Python driver calls this in chunks to show progress and
  write metrics / checkpoints; chunking never changes the result.
- ``train(key, hp) -> TrainState``: ``init`` then blocks until all ``config.episodes`` are done.

One *block* is ``BLOCK_STEPS`` vector steps of all ships (behaviour action, simulator step,
auto-reset, buffer insert, per-episode bookkeeping) followed by the gradient updates those steps
earned: one per ``update_every`` environment steps counted over all ships (so the update-to-data ratio
is the paper's for any ship count), plus one per finished episode (the authors' extra update). The
extra updates are banked and paid every ``EXTRA_UPDATE_BLOCKS`` blocks (and in the block that finishes
the run), on a schedule that is the same for every run: a vmapped sweep's update loop runs as long as
its busiest member, so if each member paid at the end of its own episode's block, nearly every block
would cost every member an extra update (measured 1.5x per member-block at 8 members). The deferral
is at most ``EXTRA_UPDATE_BLOCKS * BLOCK_STEPS - 1`` = 159 steps, one episode's length. Updates start
once the buffer holds a batch.

Behaviour: every episode gets an id in start order. Ids ``< 0`` are the ``random_episodes`` warm-up
(uniform random rudder, not counted in ``episodes``); ids ``< pd_episodes`` are flown by the expert
(its command plus ``expert_noise_std`` Gaussian noise; the stored label is the clean command);
later ids by the learner's ``act``, given a standard-normal draw and an exploration std that decays
linearly with the episode id (the learner decides how to use them); ids ``>= episodes`` are idle
(their steps are neither stored nor counted) until the run ends.

The per-episode log has the columns :func:`log_fields` of the learner's ``metric_names`` (each the
mean over the updates made during the episode, NaN if none); the names travel with the state
(``TrainState.log_fields``, static).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from maritime_jax.agents import buffer
from maritime_jax.agents import learner as learner_mod
from maritime_jax.agents.transitions import ROW_WIDTH, pack
from maritime_jax.tasks import env
from maritime_jax.tasks.disturbances import DisturbanceRanges
from maritime_jax.control import guidance
from maritime_jax.training.config import HyperParams, TrainConfig, has_current, randomises_disturbances
from maritime_jax.sim import get_vessel

BLOCK_STEPS = 10
EXTRA_UPDATE_BLOCKS = 16  # banked episode-end updates are paid every 16 blocks (160 steps)

EPISODE_FIELDS = ("return", "success", "length")
BOOK_FIELDS = ("expert", "env_steps", "done")


def log_fields(metric_names) -> tuple[str, ...]:
    """Columns of the per-episode log: episode outcome, the learner's metrics, bookkeeping."""
    return EPISODE_FIELDS + tuple(metric_names) + BOOK_FIELDS


@struct.dataclass
class Ships:
    """Per-ship episode bookkeeping, arrays of shape (num_envs,)."""

    env_state: env.EnvState
    obs: jax.Array  # (N, 4)
    episode: jax.Array  # int32 episode id
    ret: jax.Array
    length: jax.Array
    y_int: jax.Array  # ILOS integrator
    loss_sum0: jax.Array  # (N, K) metric sums at episode start
    updates0: jax.Array  # update count at episode start


@struct.dataclass
class TrainState:
    """Everything a run needs to continue bit-for-bit: the checkpoint is exactly this pytree."""

    agent: Any  # the learner's state (a pytree with an int32 ``updates`` leaf)
    buffer: buffer.BufferState
    ships: Ships
    key: jax.Array
    next_episode: jax.Array  # next id to hand out
    completed: jax.Array  # training episodes finished
    env_steps: jax.Array  # stored transitions of training episodes
    credit: jax.Array  # env steps not yet converted into updates
    pending_extra: jax.Array  # episode-end updates earned and not yet paid
    blocks: jax.Array  # blocks run
    loss_sum: jax.Array  # (K,) running sums of the learner's K metrics (named loss_sum: checkpoint keys kept)
    log: jax.Array  # (episodes, len(log_fields)) per-episode metrics, row = episode id
    log_fields: tuple[str, ...] = struct.field(pytree_node=False, default=())  # static: the log's columns


def env_params(config: TrainConfig, hp: HyperParams, vessel=None) -> env.EnvParams:
    """The task of ``config``; ``vessel`` defaults to ``get_vessel(config.vessel)`` (a built-in name or a
    vessel file), closed over so that its numbers are constants of the compiled program."""
    vessel = get_vessel(config.vessel) if vessel is None else vessel
    current = has_current(config)  # static: without a current (or ranges) the calm program is unchanged
    return env.EnvParams(wind_speed=hp.wind_speed, wind_dir=hp.wind_dir, vessel=vessel, max_steps=config.max_steps,
                         substeps=config.substeps, current_speed=hp.current_speed if current else 0.0,
                         current_dir=hp.current_dir if current else 0.0,
                         ranges=disturbance_ranges(hp, current) if randomises_disturbances(config) else None)


def disturbance_ranges(hp: HyperParams, current: bool = True) -> DisturbanceRanges:
    """Each episode's wind and current ranges (a fixed value is the range ``[v, v]``; no current: ``None``)."""
    return DisturbanceRanges(hp.wind_speed_range, hp.wind_dir_range, *((hp.current_speed_range, hp.current_dir_range)
                                                                         if current else (None, None)))


def make_train(config: TrainConfig, learner: learner_mod.Learner | None = None, *, member_axis: bool = False):
    """Build ``(init, run_blocks, train)`` for ``config``'s static shape (see module docstring).

    ``member_axis=True`` (sweeps, :mod:`maritime_jax.training.sweep`): the returned ``run_blocks`` takes a
    state and hyperparameters with a leading member axis and equals ``vmap(run_blocks, (0, 0, None))``
    member by member, but loops while *any* member is unfinished (an unbatched predicate) around a
    vmapped block. ``vmap`` of the per-member while-loop would select every carry leaf, the whole
    replay buffer included, after every block (measured ~25x slower for one member, 1M-row buffer).
    A finished member's block is idle (nothing stored, counted, logged or updated); its key, ships and
    next id are kept, so its state is exactly the unbatched run's. ``init``/``train`` stay unbatched.
    """
    learner = learner_mod.make(config) if learner is None else learner
    metric_names = tuple(learner.metric_names)
    fields = log_fields(metric_names)
    K = len(metric_names)
    vessel = get_vessel(config.vessel)
    max_rudder = vessel.max_rudder
    n = config.num_envs
    E = config.episodes
    los_params = lambda hp: guidance.LOSParams(kp=hp.kp, kd=hp.kd, lookahead=hp.lookahead,  # noqa: E731
                                               sigma=hp.ilos_sigma)

    def init(key, hp: HyperParams) -> TrainState:
        k_agent, k_env, k_run = jax.random.split(key, 3)
        params = env_params(config, hp, vessel)
        obs, env_state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_env, n), params)
        first_id = -config.random_episodes
        ships = Ships(env_state=env_state, obs=obs,
                      episode=first_id + jnp.arange(n, dtype=jnp.int32),
                      ret=jnp.zeros(n), length=jnp.zeros(n, jnp.int32), y_int=jnp.zeros(n),
                      loss_sum0=jnp.zeros((n, K)), updates0=jnp.zeros(n, jnp.int32))
        log = jnp.zeros((E, len(fields)), jnp.float32)
        return TrainState(
            agent=learner.init(k_agent, hp),
            buffer=buffer.init(config.buffer_size, ROW_WIDTH),
            ships=ships, key=k_run,
            next_episode=jnp.asarray(first_id + n, jnp.int32), completed=jnp.zeros((), jnp.int32),
            env_steps=jnp.zeros((), jnp.int32), credit=jnp.zeros((), jnp.int32),
            pending_extra=jnp.zeros((), jnp.int32), blocks=jnp.zeros((), jnp.int32), loss_sum=jnp.zeros(K),
            log=log, log_fields=fields)

    def behaviour(ts: TrainState, hp: HyperParams, noise, rand):
        """Actions (N, 1) in [-1, 1] of every ship, and the new ILOS integrator states."""
        s = ts.ships
        ep = s.episode
        if config.expert == "los":
            expert_rudder, y_int = guidance.los_pd(s.obs, los_params(hp), max_rudder), s.y_int
        else:
            expert_rudder, y_int = guidance.ilos_pd(s.obs, s.y_int, los_params(hp), max_rudder)
        a_expert = guidance.rudder_to_action(expert_rudder, max_rudder)[:, None]
        frac = 1.0 - (ep - hp.pd_episodes).astype(jnp.float32) / hp.noise_episodes.astype(jnp.float32)
        std = (hp.noise_std / max_rudder) * jnp.clip(frac, 0.0, 1.0)
        a_rl = learner.act(ts.agent, s.obs, noise, std)
        # Expert episodes may fly a noisy command (DART, Laskey et al. 2017) so that the relabelled
        # states cover the expert's own recoveries; the stored label a_expert stays the clean command.
        a_pd = jnp.clip(a_expert + (hp.expert_noise_std / max_rudder) * noise, -1.0, 1.0)
        action = jnp.where((ep < 0)[:, None], rand, jnp.where((ep < hp.pd_episodes)[:, None], a_pd, a_rl))
        return action, y_int, a_expert

    def vector_step(ts: TrainState, hp: HyperParams, draws) -> TrainState:
        """All ships one step; ``draws`` are this step's pre-drawn random numbers (one batch a block)."""
        params = env_params(config, hp, vessel)
        s = ts.ships
        action, y_int, a_expert = behaviour(ts, hp, draws["noise"], draws["rand"])
        obs2, env_state, reward, term, trunc, info = jax.vmap(env.step, in_axes=(None, 0, 0, None))(
            None, s.env_state, action, params)
        done = term | trunc
        obs_reset, state_reset = jax.vmap(env.reset_to)(draws["goal"], draws["disturbance"])
        env_state = jax.tree_util.tree_map(
            lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b), state_reset, env_state)
        active = s.episode < E  # warm-up (< 0) and training episodes are stored; idle ids are not
        rows = pack(s.obs, action, reward, term, obs2, a_expert)
        buf = buffer.insert(ts.buffer, rows, active)

        training = active & (s.episode >= 0)
        ret = s.ret + reward
        length = s.length + 1
        n_steps = jnp.sum(training.astype(jnp.int32))
        env_steps = ts.env_steps + n_steps

        # Log finished training episodes at their id: one row of log_fields per episode.
        fin = done & training
        upd = ts.agent.updates
        dn = jnp.maximum(upd - s.updates0, 1).astype(jnp.float32)[:, None]
        mean_loss = jnp.where((upd > s.updates0)[:, None], (ts.loss_sum[None, :] - s.loss_sum0) / dn, jnp.nan)
        values = jnp.stack([
            ret, info["reached"].astype(jnp.float32), length.astype(jnp.float32),
            *(mean_loss[:, k] for k in range(K)), (s.episode < hp.pd_episodes).astype(jnp.float32),
            jnp.broadcast_to(env_steps, (n,)).astype(jnp.float32), jnp.ones(n)], axis=-1)
        log = ts.log.at[jnp.where(fin, s.episode, E)].set(values, mode="drop")
        n_fin = jnp.sum(fin.astype(jnp.int32))

        # New episode ids, in ship order, for every ship whose episode ended.
        new_ids = ts.next_episode + jnp.cumsum(done.astype(jnp.int32)) - 1
        ships = Ships(
            env_state=env_state, obs=jnp.where(done[:, None], obs_reset, obs2),
            episode=jnp.where(done, new_ids, s.episode),
            ret=jnp.where(done, 0.0, ret), length=jnp.where(done, 0, length),
            y_int=jnp.where(done, 0.0, y_int),
            loss_sum0=jnp.where(done[:, None], ts.loss_sum[None, :], s.loss_sum0),
            updates0=jnp.where(done, upd, s.updates0))
        extra = n_fin if config.episode_end_update else jnp.zeros((), jnp.int32)
        return ts.replace(buffer=buf, ships=ships,
                          next_episode=ts.next_episode + jnp.sum(done.astype(jnp.int32)),
                          completed=ts.completed + n_fin, env_steps=env_steps,
                          credit=ts.credit + n_steps, pending_extra=ts.pending_extra + extra, log=log)

    def draw_block(key, params: env.EnvParams):
        """Random numbers for BLOCK_STEPS vector steps: noise, random actions, reset destinations and
        disturbances.

        Two bulk draws per block instead of several small ones per step: fewer, larger kernels (the
        disturbances fold their key off ``key``: the other draws are those of a run without them).
        """
        k_n, k_u = jax.random.split(key)
        u = jax.random.uniform(k_u, (BLOCK_STEPS, n, 3))
        return {"noise": jax.random.normal(k_n, (BLOCK_STEPS, n, 1)),
                "rand": 2.0 * u[..., 0:1] - 1.0,
                "goal": env.goal_from_uniform(u[..., 1], u[..., 2], params),
                "disturbance": env.draw_disturbances(key, params, (BLOCK_STEPS, n))}

    def gradient_update(ts: TrainState, hp: HyperParams) -> TrainState:
        key, k_s = jax.random.split(ts.key)
        rows = buffer.sample(ts.buffer, k_s, config.batch_size)
        agent, metrics = learner.update(ts.agent, rows, hp)
        return ts.replace(agent=agent, key=key, loss_sum=ts.loss_sum + jnp.stack([metrics[k] for k in metric_names]))

    def block(ts: TrainState, hp: HyperParams) -> TrainState:
        key, k_draw = jax.random.split(ts.key)
        draws = draw_block(k_draw, env_params(config, hp, vessel))
        ts, _ = jax.lax.scan(lambda t, d: (vector_step(t, hp, d), None), ts.replace(key=key), draws)
        n_reg = ts.credit // hp.update_every
        pay = ((ts.blocks + 1) % EXTRA_UPDATE_BLOCKS == 0) | finished(ts)
        n_extra = jnp.where(pay, ts.pending_extra, 0)
        n_upd = n_reg + n_extra
        ts = ts.replace(credit=ts.credit - n_reg * hp.update_every, pending_extra=ts.pending_extra - n_extra,
                        blocks=ts.blocks + 1)
        can = ts.buffer.size >= config.batch_size

        def body(carry):
            i, t = carry
            return i + 1, gradient_update(t, hp)

        _, ts = jax.lax.while_loop(lambda c: (c[0] < n_upd) & can, body, (jnp.zeros((), jnp.int32), ts))
        return ts

    def finished(ts: TrainState):
        return ts.completed >= E

    def run_blocks(ts: TrainState, hp: HyperParams, max_blocks) -> TrainState:
        def cond(c):
            return (c[0] < max_blocks) & ~finished(c[1])

        def body(c):
            return c[0] + 1, block(c[1], hp)

        return jax.lax.while_loop(cond, body, (jnp.zeros((), jnp.int32), ts))[1]

    def train(key, hp: HyperParams) -> TrainState:
        ts = init(key, hp)
        return jax.lax.while_loop(lambda t: ~finished(t), lambda t: block(t, hp), ts)

    def run_blocks_members(ts: TrainState, hp: HyperParams, max_blocks) -> TrainState:
        vblock, vfinished = jax.vmap(block), jax.vmap(finished)

        def body(c):
            i, t = c
            new, fin = vblock(t, hp), vfinished(t)
            keep = lambda a, b: jnp.where(fin.reshape(fin.shape + (1,) * (a.ndim - 1)), a, b)  # noqa: E731
            return i + 1, new.replace(key=keep(t.key, new.key), next_episode=keep(t.next_episode, new.next_episode),
                                      blocks=keep(t.blocks, new.blocks),
                                      ships=jax.tree_util.tree_map(keep, t.ships, new.ships))

        cond = lambda c: (c[0] < max_blocks) & jnp.any(~vfinished(c[1]))  # noqa: E731
        return jax.lax.while_loop(cond, body, (jnp.zeros((), jnp.int32), ts))[1]

    return init, (run_blocks_members if member_axis else run_blocks), train
