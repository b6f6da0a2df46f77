"""Actor and critic networks of the paper's DDPG (TF-Agents layouts) as small flax factories.

Sized from the task (:class:`~maritime_jax.tasks.base.Task`: ``obs_dim``, ``action_dim``,
``obs_scale``). Actor: obs -> fc(64, 64) relu -> action_dim, tanh (the waypoint task: the rudder
command as a fraction of the rudder limit). Gaussian actor (SAC): the same trunk -> the mean and
log-std of the pre-tanh Gaussian. Critic (TF-Agents ``CriticNetwork``): obs -> fc(32, 32); action ->
fc(16, 16); concat -> fc(64, 64) -> Q. Hidden kernels use TF-Agents' VarianceScaling(1/3, fan_in,
uniform); the output layers are uniform in ±0.003, as in TF-Agents' DDPG examples.

Observations are multiplied by the task's fixed ``obs_scale`` before the first layer (a decision of
ours: the waypoint task's raw distance reaches 27 L while the yaw rate is ~0.4, and fixed scaling
keeps the function pure and the same in training and evaluation). It is a property of the task, not
of the vessel: the observation is already non-dimensional in the vessel's own units.
"""

from __future__ import annotations

import functools
from typing import Any, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from maritime_jax.agents.transitions import Layout

_hidden_init = nn.initializers.variance_scaling(1.0 / 3.0, "fan_in", "uniform")


def _final_init(key, shape, dtype=jnp.float32):
    return jnp.asarray(nn.initializers.uniform(0.006)(key, shape, dtype) - 0.003, dtype)


class _MLP(nn.Module):
    sizes: Sequence[int]

    @nn.compact
    def __call__(self, x):
        for size in self.sizes:
            x = nn.relu(nn.Dense(size, kernel_init=_hidden_init)(x))
        return x


def _scaled(obs, obs_scale):
    return obs * jnp.asarray(obs_scale, jnp.float32)


class Actor(nn.Module):
    """Deterministic policy ``obs (..., O) -> action (..., A)`` in [-1, 1]."""

    hidden: Sequence[int] = (64, 64)
    obs_scale: tuple = ()
    action_dim: int = 1

    @nn.compact
    def __call__(self, obs):
        x = _MLP(tuple(self.hidden))(_scaled(obs, self.obs_scale))
        return jnp.tanh(nn.Dense(self.action_dim, kernel_init=_final_init, bias_init=_final_init)(x))


class ResidualActor(nn.Module):
    """A residual policy on top of the expert: ``clip(a_E(obs) + scale·tanh(f(obs)), -1, 1)``.

    ``expert(obs) -> (..., A)`` is the task's expert command in action units (parameter-free, its gains
    fixed when the network is built); ``f`` is :class:`Actor`'s trunk and output layer. At
    initialisation ``f`` is ~0 (output weights within ±0.003), so the policy starts as the expert; the
    critic and the actor's loss see the full action, so every deterministic learner trains it unchanged.
    """

    hidden: Sequence[int] = (64, 64)
    obs_scale: tuple = ()
    action_dim: int = 1
    expert: Any = None
    scale: float = 0.3

    @nn.compact
    def __call__(self, obs):
        x = _MLP(tuple(self.hidden))(_scaled(obs, self.obs_scale))
        res = jnp.tanh(nn.Dense(self.action_dim, kernel_init=_final_init, bias_init=_final_init)(x))
        return jnp.clip(self.expert(obs) + self.scale * res, -1.0, 1.0)


class GaussianActor(nn.Module):
    """Stochastic policy ``obs (..., O) -> (mean, log_std)``, each ``(..., A)``, of the pre-tanh Gaussian.

    ``log_std`` is clipped to [-20, 2] (Haarnoja et al.'s softlearning and SB3); squashing and the
    log-probability live in :mod:`maritime_jax.agents.sac`.
    """

    hidden: Sequence[int] = (64, 64)
    obs_scale: tuple = ()
    action_dim: int = 1

    @nn.compact
    def __call__(self, obs):
        a = self.action_dim
        x = _MLP(tuple(self.hidden))(_scaled(obs, self.obs_scale))
        out = nn.Dense(2 * a, kernel_init=_final_init, bias_init=_final_init)(x)
        return out[..., :a], jnp.clip(out[..., a:], LOG_STD_MIN, LOG_STD_MAX)


LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


class Critic(nn.Module):
    """Action value ``(obs (..., O), action (..., A)) -> Q (...)``."""

    obs_hidden: Sequence[int] = (32, 32)
    action_hidden: Sequence[int] = (16, 16)
    joint_hidden: Sequence[int] = (64, 64)
    obs_scale: tuple = ()

    @nn.compact
    def __call__(self, obs, action):
        o = _MLP(tuple(self.obs_hidden))(_scaled(obs, self.obs_scale))
        a = _MLP(tuple(self.action_hidden))(action)
        x = _MLP(tuple(self.joint_hidden))(jnp.concatenate([o, a], axis=-1))
        return nn.Dense(1, kernel_init=_final_init, bias_init=_final_init)(x)[..., 0]


def make_critic(obs_hidden=(32, 32), action_hidden=(16, 16), joint_hidden=(64, 64), obs_scale=()) -> Critic:
    return Critic(obs_hidden=tuple(obs_hidden), action_hidden=tuple(action_hidden),
                  joint_hidden=tuple(joint_hidden), obs_scale=tuple(obs_scale))


class Flat:
    """A flax module applied to ONE flat float32 parameter vector.

    Parameters live as one vector per network (``jax.flatten_util.ravel_pytree``): Adam and Polyak
    averaging become one fused elementwise op each instead of one per layer, which measured ~30 %
    faster per update and ~2x faster to compile on a 2-core CPU.
    """

    def __init__(self, module, *example_inputs):
        self.module = module
        self._example = example_inputs
        unravel = []

        def ravel(key):  # abstract: no eager op runs (each would compile a kernel of its own)
            flat, fn = ravel_pytree(module.init(key, *example_inputs))
            unravel.append(fn)  # static: sizes and shapes only, no tracer
            return flat

        self.size = jax.eval_shape(ravel, jax.random.PRNGKey(0)).shape[0]
        self.unravel = unravel[0]

    def init(self, key):
        """``(size,)`` float32 parameters drawn with :func:`init_params`."""
        return ravel_pytree(init_params(key, self.module, *self._example))[0]

    def __call__(self, params, *inputs):
        return self.module.apply(self.unravel(params), *inputs)


class MirrorActor(nn.Module):
    """An actor with the task's port-starboard mirror symmetry built in: ``pi(s) = (f(s) - M_a f(M s)) / 2``.

    ``inner`` is any actor module (:class:`Actor`, :class:`ResidualActor`, :class:`GaussianActor`);
    ``mirror`` and ``action_mirror`` are the task's signs of the observation and the action under the
    mirror ``M``. The policy is then exactly equivariant, ``pi(M s) = M_a pi(s)``: it steers a mirrored
    situation the mirrored way, and on the line (``e = chi_e = r = 0``, no turn ahead) it commands
    exactly zero, as LOS-PD does, instead of a learned bias. For the Gaussian actor the mean is
    equivariant and the log-std invariant. Symmetric networks of this kind: Abdolhosseini et al. 2019
    ("On learning symmetric locomotion", MIG '19) and van der Pol et al. 2020 ("MDP homomorphic
    networks", NeurIPS). Both halves go through ``inner`` in one batched call.
    """

    inner: Any = None
    mirror: tuple = ()
    action_mirror: tuple = ()

    @nn.compact
    def __call__(self, obs):
        m = jnp.asarray(self.mirror, jnp.float32)
        ma = jnp.asarray(self.action_mirror, jnp.float32)
        out = self.inner(jnp.stack([obs, obs * m]))
        if isinstance(out, tuple):  # (mean, log_std) of the Gaussian actor
            mean, log_std = out
            return 0.5 * (mean[0] + ma * mean[1]), 0.5 * (log_std[0] + log_std[1])
        return 0.5 * (out[0] + ma * out[1])


class MirrorCritic(nn.Module):
    """A critic invariant under the task's mirror: ``Q(s, a) = (g(s, a) + g(M s, M_a a)) / 2`` (see
    :class:`MirrorActor`); both halves in one batched call of ``inner``."""

    inner: Any = None
    mirror: tuple = ()
    action_mirror: tuple = ()

    @nn.compact
    def __call__(self, obs, action):
        m = jnp.asarray(self.mirror, jnp.float32)
        ma = jnp.asarray(self.action_mirror, jnp.float32)
        q = self.inner(jnp.stack([obs, obs * m]), jnp.stack([action, action * ma]))
        return 0.5 * (q[0] + q[1])


def mirrored(actor_module, critic_module, task):
    """``(actor, critic)`` wrapped in :class:`MirrorActor` / :class:`MirrorCritic` with ``task``'s mirror;
    ``ValueError`` if the task has none."""
    if task.obs_mirror is None or task.action_mirror is None:
        raise ValueError(f"mirror = true needs a task with a port-starboard mirror; task {task.name!r} has none")
    kw = dict(mirror=tuple(float(x) for x in task.obs_mirror),
              action_mirror=tuple(float(x) for x in task.action_mirror))
    return MirrorActor(inner=actor_module, **kw), MirrorCritic(inner=critic_module, **kw)


class ActorCritic:
    """An actor and a critic of a config's Table 1 layouts over flat parameter vectors, sized for a task.

    ``config`` needs ``actor_hidden`` and the three ``critic_*_hidden`` fields (a ``TrainConfig``);
    ``task`` gives ``obs_dim``, ``action_dim`` and ``obs_scale``; ``actor`` is the actor module class
    (:class:`Actor` or :class:`GaussianActor`). ``layout`` is the task's buffer-row layout.
    """

    def __init__(self, config, task, actor=None):
        scale = tuple(float(x) for x in task.obs_scale)
        self.layout = Layout(task.obs_dim, task.action_dim)
        kw = dict(hidden=tuple(config.actor_hidden), obs_scale=scale, action_dim=task.action_dim)
        if getattr(config, "residual", 0.0) > 0.0 and actor is None:
            kw.update(expert=expert_action(config, task), scale=float(config.residual))
            actor = ResidualActor
        self.actor_module = (actor or Actor)(**kw)
        self.critic_module = make_critic(config.critic_obs_hidden, config.critic_action_hidden,
                                         config.critic_joint_hidden, scale)
        if getattr(config, "mirror", False):
            self.actor_module, self.critic_module = mirrored(self.actor_module, self.critic_module, task)
        obs = jnp.zeros((1, task.obs_dim), jnp.float32)
        act = jnp.zeros((1, task.action_dim), jnp.float32)
        self.flat_actor = Flat(self.actor_module, obs)
        self.flat_critic = Flat(self.critic_module, obs, act)
        self.actor_size, self._actor_unravel = self.flat_actor.size, self.flat_actor.unravel
        self.critic_size, self._critic_unravel = self.flat_critic.size, self.flat_critic.unravel

    def init(self, key):
        """Flat (actor, critic) parameter vectors from one key."""
        k_a, k_c = jax.random.split(key)
        return self.flat_actor.init(k_a), self.flat_critic.init(k_c)

    def actor(self, params, obs):
        """``(P_actor,), (..., O) ->`` the actor module's output (:class:`Actor`: ``(..., A)`` in [-1, 1])."""
        return self.flat_actor(params, obs)

    def critic(self, params, obs, action):
        """``(P_critic,), (..., O), (..., A) -> (...)`` action value."""
        return self.flat_critic(params, obs, action)

    def twin_critic(self, params, obs, action):
        """``(2, P_critic), (..., O), (..., A) -> (2, ...)``: both critics of a twin pair."""
        return jax.vmap(self.flat_critic, in_axes=(0, None, None))(params, obs, action)


@functools.lru_cache(maxsize=64)
def _expert_action(apply, gains: tuple, max_rudder: float):
    from maritime_jax.control.guidance import LOSParams

    params = LOSParams(kp=gains[0], kd=gains[1], lookahead=gains[2])

    def expert(obs):
        rudder, _ = apply(params, obs, jnp.zeros(obs.shape[:-1]))
        return (rudder / max_rudder)[..., None]

    return expert


def expert_action(config, task):
    """The config's expert as ``obs (..., O) -> action (..., 1)`` with the config's gains and its vessel's
    rudder limit (a residual actor's fixed part; cached, so equal configs share one function)."""
    from maritime_jax.sim.vessel_io import get_vessel

    max_rudder = float(get_vessel(config.vessel).max_rudder)
    return _expert_action(task.expert(config.expert, max_rudder), (config.kp, config.kd, config.lookahead),
                          max_rudder)


def init_params(key, module, *example_inputs):
    """Parameters of ``module`` with the initialisers above, from ONE uniform draw.

    Same distributions as ``module.init`` (hidden kernels U(±sqrt(1/fan_in)), i.e. VarianceScaling(1/3,
    fan_in, uniform); zero hidden biases; output kernel and bias U(±0.003)) but a single threefry call
    for the whole tree instead of one per layer, which cuts XLA compile time of the training program.
    """
    shapes = jax.eval_shape(module.init, jax.random.PRNGKey(0), *example_inputs)
    leaves, treedef = jax.tree_util.tree_flatten_with_path(shapes)
    sizes = [int(np.prod(s.shape)) for _, s in leaves]
    u = jax.random.uniform(key, (sum(sizes),), minval=-1.0, maxval=1.0)
    out, offset = [], 0
    last_dense = _last_dense_name(leaves)
    for (path, s), size in zip(leaves, sizes):
        names = [getattr(p, "key", str(p)) for p in path]
        layer, kind = names[-2], names[-1]
        if layer == last_dense and len(names) == 3:  # the output layer: params/<Dense_k>/{kernel,bias}
            limit = 0.003
        elif kind == "kernel":
            limit = float(np.sqrt(1.0 / s.shape[0]))  # sqrt(3 · (1/3) / fan_in)
        else:
            limit = 0.0
        out.append((limit * u[offset:offset + size]).reshape(s.shape).astype(s.dtype))
        offset += size
    return jax.tree_util.tree_unflatten(treedef, out)


def _last_dense_name(leaves):
    """Name of the top-level Dense layer (the output layer) in a flax param tree."""
    top = [[getattr(p, "key", str(p)) for p in path] for path, _ in leaves]
    dense = sorted({n[1] for n in top if len(n) == 3 and n[1].startswith("Dense_")})
    return dense[-1] if dense else None
