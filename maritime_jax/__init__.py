"""maritime-jax: an end-to-end vectorised JAX trainer for deep-RL ship controllers.

Modules: ``dynamics`` (KCS MMG model), ``guidance`` (observation, LOS-PD / ILOS experts), ``paths``,
``evaluate`` (waypoint tracking), ``env`` (training task), ``buffer``, ``networks``, ``ddpg``,
``train``, ``plots``, ``cli``.
"""

__version__ = "0.1.0"
