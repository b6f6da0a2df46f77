"""The whole training run as one pure, jittable, vmappable function (PureJaxRL style).

``make_train(config, learner=None, task=None) -> (init, run_blocks, train)``. ``learner`` (default
``agents.learner.make(config, task)``, i.e. ``config.algo``) is a
:class:`~maritime_jax.agents.learner.Learner` and ``task`` (default ``config.task``) a
:class:`~maritime_jax.tasks.base.Task`: the loop knows nothing of the algorithm beyond its
``init``/``act``/``update`` functions, its state's ``updates`` counter and its ``metric_names``, and
nothing of the task beyond its interface (reset, step, params, expert, observation and action sizes).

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

The deployed policy (:func:`deployed_policy`) is the learner's last iterate, or with ``policy_average``
> 0 an exponential moving average of its policy parameters over the gradient updates, kept beside the
learner's state; the average never feeds back into training. With ``select_every`` > 0 each block also
keeps that policy whenever the finished episodes cross a multiple of ``select_every``
(:mod:`.selection`); after training the run deploys the snapshot that scored best on held-out paths.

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
from maritime_jax.agents.transitions import layout_of
from maritime_jax.control import controllers, guidance
from maritime_jax.sim import get_vessel
from maritime_jax.tasks import get_task
from maritime_jax.tasks.base import Task
from maritime_jax.training import selection
from maritime_jax.training import target as target_mod
from maritime_jax.training.config import HyperParams, TrainConfig
from maritime_jax.training.config import has_policy_average, has_selection
from maritime_jax.training.config import has_target as config_has_target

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

    env_state: Any  # the task's episode state
    obs: jax.Array  # (N, O)
    episode: jax.Array  # int32 episode id
    ret: jax.Array
    length: jax.Array
    expert_carry: jax.Array  # the expert controller's own state (the ILOS integral)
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
    target: target_mod.TargetState | None = None  # the target-based stop (None: no target)
    policy_avg: Any = None  # moving average of the learner's policy parameters (None: policy_average 0)
    snapshots: selection.Snapshots | None = None  # policies kept for the selection (None: select_every 0)
    log_fields: tuple[str, ...] = struct.field(pytree_node=False, default=())  # static: the log's columns


def make_train(config: TrainConfig, learner: learner_mod.Learner | None = None, task: Task | None = None, *,
               member_axis: bool = False):
    """Build ``(init, run_blocks, train)`` for ``config``'s static shape (see module docstring).

    ``task`` (default ``get_task(config.task)``) is the :class:`~maritime_jax.tasks.base.Task`; the loop
    only calls its ``reset``/``reset_draws``/``reset_from``/``step``, its ``params`` and its ``expert``.
    ``member_axis=True`` (sweeps, :mod:`maritime_jax.training.sweep`): the returned ``run_blocks`` takes a
    state and hyperparameters with a leading member axis and equals ``vmap(run_blocks, (0, 0, None))``
    member by member, but loops while *any* member is unfinished (an unbatched predicate) around a
    vmapped block. ``vmap`` of the per-member while-loop would select every carry leaf, the whole
    replay buffer included, after every block (measured ~25x slower for one member, 1M-row buffer).
    A finished member's block is idle (nothing stored, counted, logged or updated); its key, ships and
    next id are kept, so its state is exactly the unbatched run's. ``init``/``train`` stay unbatched.
    """
    task = get_task(config.task) if task is None else task
    learner = learner_mod.make(config, task) if learner is None else learner
    metric_names = tuple(learner.metric_names)
    fields = log_fields(metric_names)
    K = len(metric_names)
    vessel = get_vessel(config.vessel)
    max_rudder = vessel.max_rudder
    expert = task.expert(config.expert, max_rudder)
    layout = layout_of(task)
    A = task.action_dim
    n = config.num_envs
    E = config.episodes
    has_target = config_has_target(config)  # static: the target-based stop (training/target.py)
    averages = has_policy_average(config)  # static: the deployed policy is a moving average
    snapshots = has_selection(config)  # static: policies are kept for the selection (training/selection.py)

    def init(key, hp: HyperParams) -> TrainState:
        k_agent, k_env, k_run = jax.random.split(key, 3)
        params = task.params(config, hp, vessel)
        obs, env_state = jax.vmap(task.reset, in_axes=(0, None))(jax.random.split(k_env, n), params)
        first_id = -config.random_episodes
        ships = Ships(env_state=env_state, obs=obs,
                      episode=first_id + jnp.arange(n, dtype=jnp.int32),
                      ret=jnp.zeros(n), length=jnp.zeros(n, jnp.int32), expert_carry=jnp.zeros(n),
                      loss_sum0=jnp.zeros((n, K)), updates0=jnp.zeros(n, jnp.int32))
        log = jnp.zeros((E, len(fields)), jnp.float32)
        agent = learner.init(k_agent, hp)
        policy = learner.policy(agent) if averages or snapshots else None
        return TrainState(
            agent=agent,
            buffer=buffer.init(config.buffer_size, layout.width),
            ships=ships, key=k_run,
            next_episode=jnp.asarray(first_id + n, jnp.int32), completed=jnp.zeros((), jnp.int32),
            env_steps=jnp.zeros((), jnp.int32), credit=jnp.zeros((), jnp.int32),
            pending_extra=jnp.zeros((), jnp.int32), blocks=jnp.zeros((), jnp.int32), loss_sum=jnp.zeros(K),
            log=log, target=target_mod.init(config.target_window) if has_target else None,
            policy_avg=policy if averages else None,
            snapshots=selection.init(config, policy) if snapshots else None, log_fields=fields)

    def behaviour(ts: TrainState, hp: HyperParams, noise, rand):
        """Actions (N, A) in [-1, 1] of every ship, the expert's new carries and its (clean) actions."""
        s = ts.ships
        ep = s.episode
        expert_rudder, carry = expert(controllers.gains(hp), s.obs, s.expert_carry)
        a_expert = guidance.rudder_to_action(expert_rudder, max_rudder).reshape(n, A)
        frac = 1.0 - (ep - hp.pd_episodes).astype(jnp.float32) / hp.noise_episodes.astype(jnp.float32)
        std = (hp.noise_std / max_rudder) * jnp.clip(frac, 0.0, 1.0)
        a_rl = learner.act(ts.agent, s.obs, noise, std)
        # Expert episodes may fly a noisy command (DART, Laskey et al. 2017) so that the relabelled
        # states cover the expert's own recoveries; the stored label a_expert stays the clean command.
        a_pd = jnp.clip(a_expert + (hp.expert_noise_std / max_rudder) * noise, -1.0, 1.0)
        action = jnp.where((ep < 0)[:, None], rand, jnp.where((ep < hp.pd_episodes)[:, None], a_pd, a_rl))
        return action, carry, a_expert

    def vector_step(ts: TrainState, hp: HyperParams, draws) -> TrainState:
        """All ships one step; ``draws`` are this step's pre-drawn random numbers (one batch a block)."""
        params = task.params(config, hp, vessel)
        s = ts.ships
        action, carry, a_expert = behaviour(ts, hp, draws["noise"], draws["rand"])
        obs2, env_state, reward, term, trunc, info = jax.vmap(task.step, in_axes=(None, 0, 0, None))(
            None, s.env_state, action, params)
        done = term | trunc
        obs_reset, state_reset = jax.vmap(task.reset_from, in_axes=(0, None))(draws["resets"], params)
        env_state = jax.tree_util.tree_map(
            lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b), state_reset, env_state)
        active = s.episode < E  # warm-up (< 0) and training episodes are stored; idle ids are not
        rows = layout.pack(s.obs, action, reward, term, obs2, a_expert)
        buf = buffer.insert(ts.buffer, rows, active)
        ships, n_steps, n_fin, log = _bookkeeping(ts, hp, s, done, active, reward, info, env_state,
                                                  jnp.where(done[:, None], obs_reset, obs2), carry)
        extra = n_fin if config.episode_end_update else jnp.zeros((), jnp.int32)
        target = ts.target
        if has_target:  # static: the learner's finished episodes of this step
            learner_done = done & active & (s.episode >= hp.pd_episodes)
            target = target_mod.record(target, learner_done, info["reached"], ts.completed + n_fin,
                                       ts.env_steps + n_steps, hp.target_success)
        return ts.replace(buffer=buf, ships=ships,
                          next_episode=ts.next_episode + jnp.sum(done.astype(jnp.int32)),
                          completed=ts.completed + n_fin, env_steps=ts.env_steps + n_steps,
                          credit=ts.credit + n_steps, pending_extra=ts.pending_extra + extra, log=log,
                          target=target)

    def _bookkeeping(ts, hp, s, done, active, reward, info, env_state, obs, carry):
        """Episode returns and lengths, the log rows of finished training episodes, new episode ids."""
        training = active & (s.episode >= 0)
        ret = s.ret + reward
        length = s.length + 1
        n_steps = jnp.sum(training.astype(jnp.int32))
        env_steps = ts.env_steps + n_steps
        fin = done & training
        upd = ts.agent.updates
        dn = jnp.maximum(upd - s.updates0, 1).astype(jnp.float32)[:, None]
        mean_loss = jnp.where((upd > s.updates0)[:, None], (ts.loss_sum[None, :] - s.loss_sum0) / dn, jnp.nan)
        values = jnp.stack([
            ret, info["reached"].astype(jnp.float32), length.astype(jnp.float32),
            *(mean_loss[:, k] for k in range(K)), (s.episode < hp.pd_episodes).astype(jnp.float32),
            jnp.broadcast_to(env_steps, (n,)).astype(jnp.float32), jnp.ones(n)], axis=-1)
        log = ts.log.at[jnp.where(fin, s.episode, E)].set(values, mode="drop")
        new_ids = ts.next_episode + jnp.cumsum(done.astype(jnp.int32)) - 1  # in ship order
        ships = Ships(
            env_state=env_state, obs=obs, episode=jnp.where(done, new_ids, s.episode),
            ret=jnp.where(done, 0.0, ret), length=jnp.where(done, 0, length),
            expert_carry=jnp.where(done, 0.0, carry),
            loss_sum0=jnp.where(done[:, None], ts.loss_sum[None, :], s.loss_sum0),
            updates0=jnp.where(done, upd, s.updates0))
        return ships, n_steps, jnp.sum(fin.astype(jnp.int32)), log

    def draw_block(key, params):
        """Random numbers for BLOCK_STEPS vector steps: noise, random actions and the resets' draws.

        Two bulk draws per block instead of several small ones per step: fewer, larger kernels (the
        task's other draws fold their key off ``key``: see ``Task.reset_draws``).
        """
        k_n, k_u = jax.random.split(key)
        u = jax.random.uniform(k_u, (BLOCK_STEPS, n, A + task.reset_uniforms))
        return {"noise": jax.random.normal(k_n, (BLOCK_STEPS, n, A)),
                "rand": 2.0 * u[..., :A] - 1.0,
                "resets": task.reset_draws(u[..., A:], key, params)}

    def gradient_update(ts: TrainState, hp: HyperParams) -> TrainState:
        if config.bc_anneal_episodes > 0:  # static: without annealing the program is the constant-weight one
            frac = 1.0 - (ts.completed - hp.pd_episodes).astype(jnp.float32) / config.bc_anneal_episodes
            hp = hp.replace(bc_weight=hp.bc_final + (hp.bc_weight - hp.bc_final) * jnp.clip(frac, 0.0, 1.0))
        key, k_s = jax.random.split(ts.key)
        rows = buffer.sample(ts.buffer, k_s, config.batch_size)
        agent, metrics = learner.update(ts.agent, rows, hp)
        avg = ts.policy_avg
        if averages:  # static: Polyak-Ruppert averaging of the iterates, exponential (Polyak & Juditsky 1992)
            avg = jax.tree_util.tree_map(lambda m, p: m + hp.policy_average * (p - m), avg, learner.policy(agent))
        return ts.replace(agent=agent, key=key, policy_avg=avg,
                          loss_sum=ts.loss_sum + jnp.stack([metrics[k] for k in metric_names]))

    def block(ts: TrainState, hp: HyperParams) -> TrainState:
        before = ts.completed
        key, k_draw = jax.random.split(ts.key)
        draws = draw_block(k_draw, task.params(config, hp, vessel))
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
        if snapshots:  # static: the policy at each multiple of select_every finished episodes
            ts = ts.replace(snapshots=selection.record(ts.snapshots, before, ts.completed, _last_policy(learner, ts),
                                                       config.select_every))
        return ts

    def finished(ts: TrainState):
        done = ts.completed >= E
        return (done | ts.target.met) if has_target else done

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


def _last_policy(learner: learner_mod.Learner, ts: TrainState):
    """The moving average of the policy where the run keeps one, else the learner's ``policy``."""
    return learner.policy(ts.agent) if ts.policy_avg is None else ts.policy_avg


def deployed_policy(learner: learner_mod.Learner, ts: TrainState):
    """The parameters a run deploys: the snapshot the policy selection chose (``select_every`` > 0, once
    it has run), else the moving average of its policy where it keeps one (``policy_average`` > 0), else
    the learner's ``policy`` of its last state. Works on states with a leading member axis too."""
    last = _last_policy(learner, ts)
    return last if ts.snapshots is None else selection.deployed(ts.snapshots, last)
