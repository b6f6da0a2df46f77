"""maritime-jax: an end-to-end vectorised JAX trainer for deep-RL ship controllers.

Packages: ``sim`` (vessel data, MMG forces, integrator), ``control`` (LOS-PD / ILOS and the
controller interface), ``tasks`` (training env, paths, waypoint tracking), ``agents`` (networks,
replay buffer, DDPG), ``training`` (config, the one-jit loop, runs, checkpoints, sweeps),
``adapters`` (brax), ``viz`` (plots), ``bench`` (throughput benchmarks), ``cli``; modules ``host``
(devices, threads, XLA flags, compile cache, ``jax.distributed``, machine info) and ``files``
(atomic writes, validated reads).
"""

__version__ = "0.1.0"
