"""Actor and critic networks of the paper's DDPG (TF-Agents layouts) as small flax factories.

Actor: obs (4) -> fc(64, 64) relu -> 1, tanh: the rudder command as a fraction of the rudder limit (35°).
Critic (TF-Agents ``CriticNetwork``): obs -> fc(32, 32); action -> fc(16, 16); concat ->
fc(64, 64) -> Q. Hidden kernels use TF-Agents' VarianceScaling(1/3, fan_in, uniform); the output
layers are uniform in ±0.003, as in TF-Agents' DDPG examples.

Observations are scaled by the fixed :data:`OBS_SCALE` before the first layer (a decision of ours: the
raw distance reaches 27 L while the yaw rate is ~0.4, and fixed scaling keeps the function pure and
the same in training and evaluation). It is not a vessel property: the observation is already
non-dimensional in the vessel's own units (errors and distances in ship lengths, yaw rate in U/L),
so the scales are those of the task (paths of 8-27 L) and of a ship turning in a few lengths, which
is what both built-in hulls do (35° steady turn: r = 0.38 KCS, 0.35 KVLCC2).
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax.numpy as jnp
import numpy as np

OBS_SCALE = jnp.array([0.25, 1.0 / jnp.pi, 1.0 / 25.0, 2.5], jnp.float32)
"""Per-feature scale of ``[e (L), chi_e (rad), d (L), r (U/L)]`` (task scales, the same for every vessel)."""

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


class Actor(nn.Module):
    """Deterministic policy ``obs (..., 4) -> action (..., 1)`` in [-1, 1]."""

    hidden: Sequence[int] = (64, 64)

    @nn.compact
    def __call__(self, obs):
        x = _MLP(tuple(self.hidden))(obs * OBS_SCALE)
        return jnp.tanh(nn.Dense(1, kernel_init=_final_init, bias_init=_final_init)(x))


class Critic(nn.Module):
    """Action value ``(obs (..., 4), action (..., 1)) -> Q (...)``."""

    obs_hidden: Sequence[int] = (32, 32)
    action_hidden: Sequence[int] = (16, 16)
    joint_hidden: Sequence[int] = (64, 64)

    @nn.compact
    def __call__(self, obs, action):
        o = _MLP(tuple(self.obs_hidden))(obs * OBS_SCALE)
        a = _MLP(tuple(self.action_hidden))(action)
        x = _MLP(tuple(self.joint_hidden))(jnp.concatenate([o, a], axis=-1))
        return nn.Dense(1, kernel_init=_final_init, bias_init=_final_init)(x)[..., 0]


def make_actor(hidden: Sequence[int] = (64, 64)) -> Actor:
    return Actor(hidden=tuple(hidden))


def make_critic(obs_hidden=(32, 32), action_hidden=(16, 16), joint_hidden=(64, 64)) -> Critic:
    return Critic(obs_hidden=tuple(obs_hidden), action_hidden=tuple(action_hidden),
                  joint_hidden=tuple(joint_hidden))


def init_params(key, module, *example_inputs):
    """Parameters of ``module`` with the initialisers above, from ONE uniform draw.

    Same distributions as ``module.init`` (hidden kernels U(±sqrt(1/fan_in)), i.e. VarianceScaling(1/3,
    fan_in, uniform); zero hidden biases; output kernel and bias U(±0.003)) but a single threefry call
    for the whole tree instead of one per layer, which cuts XLA compile time of the training program.
    """
    import jax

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
