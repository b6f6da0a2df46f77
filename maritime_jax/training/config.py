"""Training configuration: every field declared once, with its meaning, unit, traced/static, choices and
valid range (:mod:`maritime_jax.training.fields`), and the tables derived from it.

:class:`TrainConfig` is a frozen dataclass of plain Python values (JSON round-trips). Its defaults are
**this project's** algorithm (preset ``default``), which differs from the paper's in three fields; the
paper's algorithm is the preset ``paper`` (:mod:`maritime_jax.training.presets`;
``docs/deviations.md`` lists every difference with its measured effect).

Derived from the field specs: :data:`FIELDS`, :data:`SPECS`, :data:`FIELD_DOCS` (meaning, unit; the
CLI's ``--help``), :data:`CHOICES`, :data:`TRACED_FIELDS` and :class:`HyperParams`. *Static* fields
fix array shapes or loop structure and are baked into the compiled program (network sizes, buffer
capacity, batch, ship count, episode count, ...); *traced* fields become leaves of
:class:`HyperParams`, an argument of the compiled training function, so a sweep vmaps over them in
one compiled call.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import jax.numpy as jnp
from flax import struct

from maritime_jax.agents.learner import ALGOS
from maritime_jax.control.controllers import EXPERTS
from maritime_jax.sim import DEFAULT_SUBSTEPS, MAX_CURRENT
from maritime_jax.tasks import TASK_NAMES
from maritime_jax.tasks import disturbances
from maritime_jax.tasks.waypoint import MAX_STEPS
from maritime_jax.training import fields as F
from maritime_jax.training.fields import Spec, field

_I32 = F.INT32_MAX
_ANGLE = dict(lo=-2 * math.pi, hi=2 * math.pi)
_LAYERS = dict(lo=1, hi=4096, max_items=8)


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """An off-policy learner (DDPG by default) on an expert-seeded replay buffer; the defaults are this
    project's algorithm (preset ``default``).

    The defaults are the paper's Table 1 and its authors' training loop (5000 episodes of which 2000
    are flown by the LOS-PD expert, seed 65220, one ship, actor/critic learning rates 5e-4/3e-3
    decaying by 0.8/0.7 per 40000 updates, gamma 0.95, tau 0.01, batch 128, buffer 1e6, one update
    per 10 env steps plus one per finished episode, exploration noise 0.15 rad decaying over 11000
    learner episodes, one random warm-up episode) **except** three additions of ours: an
    expert-cloning term in the actor loss (``bc_weight`` 30), Gaussian noise on the expert's flown
    command (``expert_noise_std`` 0.3 rad) and a squared-error critic loss (``critic_loss`` "mse";
    the paper's TF-Agents DDPG used the Huber loss). Each field's meaning, unit and valid range are in
    its :class:`~maritime_jax.training.fields.Spec` (:data:`SPECS`).
    """

    episodes: int = field(5000, Spec("total training episodes, expert and learner together", "episodes",
                                     lo=1, hi=10_000_000))
    pd_episodes: int = field(2000, Spec(
        "episodes flown by the expert first; their transitions seed the shared replay buffer (0 = the no-expert "
        "ablation, which also switches the cloning term off)", "episodes", traced=True, lo=0, hi="episodes"))
    random_episodes: int = field(1, Spec("random-policy episodes stored before training (the authors' loop)",
                                         "episodes", lo=0, hi=100_000))
    num_envs: int = field(1, Spec("ships stepped in parallel", "ships", lo=1, hi=1 << 20))
    seed: int = field(65220, Spec("PRNG seed of the run: PRNGKey(seed) draws the initial weights, destinations "
                                  "and noise", lo=-_I32, hi=_I32))
    actor_lr: float = field(5e-4, Spec("initial Adam learning rate of the actor", "per update", traced=True,
                                       lo=0.0, hi=1.0, lo_open=True))
    actor_lr_decay: float = field(0.8, Spec("factor the actor learning rate is multiplied by per lr_decay_steps "
                                            "(smooth exponential decay, as TF's ExponentialDecay)", "factor",
                                            traced=True, lo=0.0, hi=1.0, lo_open=True))
    critic_lr: float = field(3e-3, Spec("initial Adam learning rate of the critic", "per update", traced=True,
                                        lo=0.0, hi=1.0, lo_open=True))
    critic_lr_decay: float = field(0.7, Spec("factor the critic learning rate is multiplied by per "
                                             "lr_decay_steps (smooth exponential decay)", "factor", traced=True,
                                             lo=0.0, hi=1.0, lo_open=True))
    lr_decay_steps: int = field(40000, Spec("gradient updates over which a learning rate falls by its decay "
                                            "factor", "updates", lo=1, hi=_I32))
    actor_hidden: tuple[int, ...] = field((64, 64), Spec("actor hidden layer sizes (comma-separated)",
                                                         "units per layer", **_LAYERS))
    critic_obs_hidden: tuple[int, ...] = field((32, 32), Spec(
        "critic observation-branch layer sizes (TF-Agents CriticNetwork)", "units per layer", **_LAYERS))
    critic_action_hidden: tuple[int, ...] = field((16, 16), Spec("critic action-branch layer sizes",
                                                                 "units per layer", **_LAYERS))
    critic_joint_hidden: tuple[int, ...] = field((64, 64), Spec(
        "critic joint layer sizes after the two branches are concatenated", "units per layer", **_LAYERS))
    gamma: float = field(0.95, Spec("discount factor", "per env step", traced=True, lo=0.0, hi=1.0, hi_open=True))
    tau: float = field(0.01, Spec("Polyak rate of the target networks, applied at every update", "fraction",
                                  traced=True, lo=0.0, hi=1.0, lo_open=True))
    batch_size: int = field(128, Spec("transitions per gradient update", "transitions", lo=1, hi="buffer_size"))
    buffer_size: int = field(1_000_000, Spec("replay buffer capacity, shared by the expert and the learner",
                                             "transitions", lo=1, hi=_I32))
    max_steps: int = field(MAX_STEPS, Spec("episode time limit (truncation, bootstrapped through)",
                                           "env steps of 0.3", lo=1, hi=100_000))
    update_every: int = field(10, Spec("env steps (counted over all ships) per gradient update", "env steps",
                                       traced=True, lo=1, hi=1_000_000))
    episode_end_update: bool = field(True, Spec("one extra gradient update per finished episode (the authors' "
                                                "loop; banked and paid every 16 blocks of 10 steps)"))
    noise_std: float = field(0.15, Spec("std of the learner's Gaussian exploration noise on the rudder command at "
                                        "the first learner episode; decays linearly to 0 over noise_episodes",
                                        "rad", traced=True, lo=0.0, hi=math.pi))
    noise_episodes: int = field(11000, Spec("learner episodes over which the exploration noise decays to 0",
                                            "episodes", traced=True, lo=1, hi=_I32))
    bc_weight: float = field(30.0, Spec("weight of the expert-cloning term mean((pi(s) - a_expert)^2) in the actor "
                                        "loss; 0 = plain DDPG (the paper's)", "per (action unit)^2", traced=True,
                                        lo=0.0, hi=1e6))
    bc_anneal_episodes: int = field(0, Spec("learner episodes over which the cloning weight falls linearly from "
                                            "bc_weight to bc_final after the expert episodes; 0 = constant "
                                            "bc_weight; static", "episodes", lo=0, hi=_I32))
    bc_final: float = field(0.0, Spec("cloning weight at the end of the annealing (bc_anneal_episodes > 0)",
                                      "per (action unit)^2", traced=True, lo=0.0, hi=1e6))
    residual: float = field(0.0, Spec("a residual policy on top of the expert: action = clip(a_expert + residual "
                                      "* pi(s)); 0 = the actor alone (the paper's); deterministic learners and "
                                      "expert los only; static", "action units", lo=0.0, hi=2.0))
    mirror: bool = field(False, Spec("port-starboard mirror symmetry built into the networks: the actor odd, "
                                     "pi(M s) = -pi(s), the critic even, Q(M s, -a) = Q(s, a), under the task's "
                                     "mirror M (networks.MirrorActor); static"))
    bc_q_filter: bool = field(False, Spec("clone only where Q(s, a_expert) > Q(s, pi(s)) (Nair et al. 2018's Q "
                                          "filter; static)"))
    expert_noise_std: float = field(0.3, Spec("std of Gaussian noise on the command the expert flies (DART); the "
                                              "stored label stays the clean command; 0 = the paper's clean expert",
                                              "rad", traced=True, lo=0.0, hi=math.pi))
    critic_loss: str = field("mse", Spec("critic TD-error loss: mse (squared error) or huber (delta 1, TF-Agents' "
                                         "DDPG default, the paper's)", choices=("huber", "mse")))
    expert: str = field("los", Spec("the expert: los (the authors' LOS guidance + PD) or ilos (integral LOS)",
                                    choices=tuple(EXPERTS)))
    kp: float = field(4.0, Spec("expert's proportional gain K_p on the heading error", "rad of rudder per rad",
                                traced=True, lo=0.0, hi=100.0, lo_open=True))
    kd: float = field(2.0, Spec("expert's derivative gain K_d on the yaw rate r",
                                "rad of rudder per unit of r, i.e. L/U", traced=True, lo=0.0, hi=100.0))
    lookahead: float = field(2.0, Spec("LOS lookahead distance Delta", "L (ship lengths)", traced=True,
                                       lo=0.5, hi=10.0))
    ilos_sigma: float = field(0.05, Spec("ILOS integral gain sigma (expert ilos only)", "1/L", traced=True,
                                         lo=0.0, hi=10.0))
    wind_speed: float = field(0.0, Spec("constant wind speed during training",
                                        "U, the vessel's speed unit (U_des for KCS)", traced=True, lo=0.0,
                                        hi="vessel.wind_max"))
    wind_dir: float = field(0.0, Spec("direction the training wind blows towards, from the x-axis", "rad",
                                      traced=True, **_ANGLE))
    substeps: int = field(DEFAULT_SUBSTEPS, Spec("RK4 sub-steps per 0.3 env step (more where the state is stiff); "
                                                 "numerics, not the algorithm", "sub-steps", lo=1, hi=64))
    vessel: str = field("kcs", Spec("the ship: a built-in vessel (maritime-jax vessels) or the path of a vessel "
                                    ".json file; static"))
    task: str = field("waypoint", Spec("the training task (waypoint: the paper's random destinations); static",
                                       choices=TASK_NAMES))
    target_success: float = field(0.0, Spec("stop once the learner's success over its last target_window episodes "
                                            "reaches this; 0 = train all episodes", "fraction", traced=True,
                                            lo=0.0, hi=1.0, lo_open=True, off=0.0))
    policy_average: float = field(0.0, Spec(
        "deploy an exponential moving average of the learner's policy parameters, updated after every gradient "
        "update with this rate (Polyak & Juditsky 1992), instead of its last iterate; training is unchanged; "
        "0 = the last iterate", "per update", traced=True, lo=0.0, hi=1.0, lo_open=True, off=0.0))
    select_every: int = field(0, Spec(
        "keep the deployed policy every select_every finished episodes and, after training, deploy the one from "
        "the end of the expert phase on (or the last iterate) that tracks best on held-out validation paths "
        "(training/selection.py); training is unchanged; 0, or no multiple below episodes, = the last iterate; "
        "static", "episodes", lo=1, hi=10_000_000, off=0))
    select_paths: int = field(100, Spec("validation random paths of the policy selection (select_every > 0), each "
                                        "flown in calm water and in a random wind, from 2 jittered starts",
                                        "paths", lo=1, hi=100_000))
    target_window: int = field(100, Spec("learner episodes over which target_success is measured; static",
                                         "episodes", lo=1, hi=1_000_000))
    chunk_episodes: int = field(250, Spec("progress, metrics and checkpoint granularity (never changes results)",
                                          "episodes", lo=1, hi=10_000_000))
    algo: str = field("ddpg", Spec("the learner: ddpg (the paper's), td3 (Fujimoto et al. 2018) or sac (Haarnoja "
                                   "et al. 2018); static", choices=ALGOS))
    td3_policy_noise: float = field(0.2, Spec("TD3: std of the target-policy smoothing noise",
                                              "action units ([-1, 1])", traced=True, lo=0.0, hi=10.0))
    td3_noise_clip: float = field(0.5, Spec("TD3: the smoothing noise is clipped to +-td3_noise_clip", "action units",
                                            traced=True, lo=0.0, hi=10.0))
    td3_policy_delay: int = field(2, Spec("TD3: actor and target updates once every td3_policy_delay critic updates",
                                          "updates", traced=True, lo=1, hi=10_000))
    td3_bc_alpha: float = field(0.0, Spec("TD3: > 0 uses TD3+BC's Q normalisation lambda = alpha / mean|Q| "
                                          "(Fujimoto & Gu 2021 use 2.5)", traced=True, lo=0.0, hi=1e6))
    sac_alpha_init: float = field(1.0, Spec("SAC: initial temperature (softlearning / SB3 default)",
                                            "reward units per nat", traced=True, lo=0.0, hi=1e6, lo_open=True))
    sac_alpha_lr: float = field(3e-4, Spec("SAC: Adam learning rate of log(alpha) (Haarnoja et al. 2018b, Table 1)",
                                           "per update", traced=True, lo=0.0, hi=1.0, lo_open=True))
    sac_target_entropy: float = field(-1.0, Spec("SAC: target entropy of the policy (-|A|, the heuristic of "
                                                 "Haarnoja et al. 2018b)", "nats", traced=True, lo=-1e3, hi=1e3))
    current_speed: float = field(0.0, Spec("constant ocean current speed during training", "U", traced=True,
                                           lo=0.0, hi=MAX_CURRENT))
    current_dir: float = field(0.0, Spec("direction the training current flows towards, from the x-axis", "rad",
                                         traced=True, **_ANGLE))
    water_depth: float = field(0.0, Spec("water depth over draught h/d (shallow-water correction of the hull, "
                                         "Taimuri et al. 2020); 0 = deep water", "d", traced=True, lo=1.2,
                                         hi=1000.0, off=0.0))
    wind_speed_range: tuple[float, float] | None = field(None, Spec(
        "per-episode wind speed drawn uniformly from lo,hi; replaces wind_speed", "U", traced=True, of="wind_speed"))
    wind_dir_range: tuple[float, float] | None = field(None, Spec(
        "per-episode wind direction drawn uniformly from lo,hi; replaces wind_dir", "rad", traced=True,
        of="wind_dir"))
    current_speed_range: tuple[float, float] | None = field(None, Spec(
        "per-episode current speed drawn uniformly from lo,hi; replaces current_speed", "U", traced=True,
        of="current_speed"))
    current_dir_range: tuple[float, float] | None = field(None, Spec(
        "per-episode current direction drawn uniformly from lo,hi; replaces current_dir", "rad", traced=True,
        of="current_dir"))
    water_depth_range: tuple[float, float] | None = field(None, Spec(
        "per-episode water depth h/d drawn uniformly from lo,hi; replaces water_depth", "d", traced=True,
        of="water_depth"))

    def __post_init__(self):
        validate(self)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def replace(self, **changes) -> "TrainConfig":
        return dataclasses.replace(self, **changes)


FIELDS = {f.name: f for f in dataclasses.fields(TrainConfig)}
SPECS: dict[str, Spec] = {name: F.spec_of(f) for name, f in FIELDS.items()}
"""Every field's :class:`~maritime_jax.training.fields.Spec`."""
FIELD_DOCS: dict[str, tuple[str, str]] = {name: (s.doc, s.unit) for name, s in SPECS.items()}
"""``{field: (meaning, unit)}``: what ``--help`` shows."""
CHOICES = {name: s.choices for name, s in SPECS.items() if s.choices is not None}
"""The string fields with a fixed set of values."""
TRACED_FIELDS = tuple(name for name, s in SPECS.items() if s.traced)
"""Fields that are traced arguments of the training function (sweepable in one compiled call)."""
RANGE_FIELDS = {name: s.of for name, s in SPECS.items() if s.of is not None}
"""Range field -> the fixed field it replaces."""
_INT_TRACED = tuple(n for n in TRACED_FIELDS if F.kind_of(FIELDS[n].default) == "int")


def validate(c: TrainConfig) -> None:
    """Raise ``ValueError`` naming the first invalid field (type, then valid range, in field order)."""
    for name, f in FIELDS.items():
        F.check_type(name, f.default, getattr(c, name))
    _vessel(c)
    for name, f in FIELDS.items():
        F.check_value(name, SPECS[name], f.default, getattr(c, name), c, SPECS.__getitem__)
    for name, fixed in RANGE_FIELDS.items():
        if getattr(c, name) is not None and getattr(c, fixed) != FIELDS[fixed].default:
            raise ValueError(f"give either {fixed} or {name}, not both (the range replaces the fixed value)")
    if c.residual > 0.0 and (c.algo == "sac" or c.expert != "los"):
        raise ValueError(f"residual > 0 needs a deterministic learner (ddpg, td3) and expert los, got algo "
                         f"{c.algo} and expert {c.expert}")


def _vessel(c: TrainConfig):
    """The config's vessel (``ValueError`` naming the problem with a bad name or file)."""
    from maritime_jax.sim.vessel_io import get_vessel

    if not c.vessel:
        raise ValueError(f"vessel must be a built-in name or a .json path, got {c.vessel!r}")
    try:
        return get_vessel(c.vessel)
    except ValueError as e:
        raise ValueError(f"vessel: {e}") from None


def has_current(c: TrainConfig) -> bool:
    """Whether the run has a current (fixed or drawn): static, it selects the compiled program."""
    return disturbances.has_current(c)


def has_target(c: TrainConfig) -> bool:
    """Whether the run has a target-based stop (``target_success`` > 0): static, it selects the compiled
    program (:mod:`maritime_jax.training.target`)."""
    return c.target_success > 0.0


def has_policy_average(c: TrainConfig) -> bool:
    """Whether the run deploys a moving average of its policy (``policy_average`` > 0): static, it adds the
    average to the training state (:mod:`maritime_jax.training.loop`)."""
    return c.policy_average > 0.0


def has_selection(c: TrainConfig) -> bool:
    """Whether the run keeps policy snapshots for the selection (``select_every`` > 0 with a multiple of it
    below ``episodes``): static, it adds the slots to the training state (:mod:`.selection`)."""
    return 0 < c.select_every < c.episodes


def randomises_disturbances(c: TrainConfig) -> bool:
    """Whether episodes draw their wind/current from ranges: static, it selects the compiled program."""
    return disturbances.randomises(c)


def traced_value(c: TrainConfig, name: str):
    """The value of traced field ``name`` as the training function sees it (a range: ``(v, v)`` if unset)."""
    v = getattr(c, name)
    if name in RANGE_FIELDS and v is None:
        fixed = getattr(c, RANGE_FIELDS[name])
        return (fixed, fixed)
    return v


def parse_value(name: str, text: str):
    """Parse a CLI string for field ``name`` into its type (``ValueError`` with the valid fields)."""
    if name not in FIELDS:
        raise ValueError(f"unknown config field {name!r}; valid fields: {', '.join(FIELDS)}")
    return F.parse_text(name, FIELDS[name].default, text)


def check_type(name: str, v):
    """A (JSON) value for field ``name`` in the field's type (:func:`maritime_jax.training.fields.check_type`)."""
    return F.check_type(name, FIELDS[name].default, v)


META_KEYS = ("preset",)
"""Keys a saved ``config.json`` may hold beside the fields (the preset's name); :func:`from_dict` skips them."""


def from_dict(d: dict[str, Any]) -> TrainConfig:
    """A config from a (JSON) dict (a run's ``config.json``); ``ValueError`` for anything but an object
    of known fields with values of the fields' types.

    Fields missing from ``d`` keep the :class:`TrainConfig` defaults; :data:`META_KEYS` are ignored.
    """
    if not isinstance(d, dict):
        raise ValueError(f"a config must be a JSON object of fields, got {type(d).__name__}")
    d = {k: v for k, v in d.items() if k not in META_KEYS}
    unknown = sorted(map(str, set(d) - set(FIELDS)))
    if unknown:
        shown = ", ".join(u if len(u) <= 40 else u[:37] + "..." for u in unknown[:5])
        raise ValueError(f"unknown config field(s) {shown}; valid fields: {', '.join(FIELDS)}")
    return TrainConfig(**{k: check_type(k, v) for k, v in d.items()})


HyperParams = struct.dataclass(type("HyperParams", (), {
    "__annotations__": {name: Any for name in TRACED_FIELDS},
    "__module__": __name__,
    "__doc__": "The traced hyperparameters (:data:`TRACED_FIELDS`) as a pytree of scalars (a range: (2,)).",
}))


def hyperparams(c: TrainConfig, **overrides) -> HyperParams:
    """:class:`HyperParams` from ``c`` (ints as int32, the rest float32), with optional overrides."""
    vals = {}
    for name in TRACED_FIELDS:
        v = overrides.get(name, traced_value(c, name))
        vals[name] = jnp.asarray(v, jnp.int32 if name in _INT_TRACED else jnp.float32)
    return HyperParams(**vals)
