"""Named starting configurations (``--preset NAME``) and config files (``--config FILE.json``).

A preset is a set of field values over the :class:`~maritime_jax.training.config.TrainConfig`
defaults. ``paper`` is the paper's algorithm (Table 1 of Alam & Carlucho 2024 and the authors'
training loop); ``default`` is ours (the ``TrainConfig`` defaults); ``surpass`` is ours for tracking better than the
expert (docs/beyond.md); ``fast`` is ours for the least wall time to a competent controller
(docs/performance.md). Precedence on the CLI: preset <
``--config`` file < explicit ``--field`` flags. The preset's name is metadata of a run
(``config.json``'s ``"preset"``), not a field.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from maritime_jax.training.config import FIELDS, META_KEYS, TrainConfig, check_type


@dataclasses.dataclass(frozen=True)
class Preset:
    """A named starting configuration: ``values`` override the :class:`TrainConfig` defaults."""

    description: str
    values: dict


PAPER_TABLE1 = {
    # Table 1 of Alam & Carlucho (2024) and the authors' training loop (docs/spec/task.md).
    "episodes": 5000, "pd_episodes": 2000, "random_episodes": 1, "num_envs": 1, "seed": 65220,
    "actor_lr": 5e-4, "actor_lr_decay": 0.8, "critic_lr": 3e-3, "critic_lr_decay": 0.7, "lr_decay_steps": 40000,
    "actor_hidden": (64, 64), "critic_obs_hidden": (32, 32), "critic_action_hidden": (16, 16),
    "critic_joint_hidden": (64, 64), "gamma": 0.95, "tau": 0.01, "batch_size": 128, "buffer_size": 1_000_000,
    "max_steps": 160, "update_every": 10, "episode_end_update": True, "noise_std": 0.15, "noise_episodes": 11000,
    "expert": "los", "kp": 4.0, "kd": 2.0, "lookahead": 2.0, "wind_speed": 0.0, "wind_dir": 0.0,
    # Plain DDPG on a buffer seeded with clean expert episodes, with TF-Agents' Huber TD loss.
    "algo": "ddpg", "bc_weight": 0.0, "bc_q_filter": False, "expert_noise_std": 0.0, "critic_loss": "huber",
}

SURPASS = {
    # docs/beyond.md: the families tried and why this one; docs/deviations.md: each change's effect.
    "task": "path", "algo": "td3", "episodes": 3000, "pd_episodes": 800, "bc_anneal_episodes": 1000,
    "bc_final": 1.0, "mirror": True, "select_every": 200,
}

FAST = {
    # docs/performance.md: the time-to-target sweep this configuration was picked from.
    "num_envs": 8, "pd_episodes": 150, "update_every": 6, "actor_lr": 1.6e-2, "noise_episodes": 2000,
    "episodes": 3000, "target_success": 0.95, "target_window": 100,
}

PRESETS: dict[str, Preset] = {
    "paper": Preset("the paper's algorithm: plain DDPG (Table 1), Huber critic loss, clean expert episodes",
                    PAPER_TABLE1),
    "default": Preset("ours (the TrainConfig defaults): the paper's + expert cloning (bc_weight 30), expert "
                      "noise 0.3 rad, MSE critic loss", {}),
    "surpass": Preset("ours, to track better than the expert (docs/beyond.md): TD3 on the path-following task "
                      "(cross-track reward, turn preview), 800 expert episodes, cloning weight annealed 30 -> 1 "
                      "over 1000 episodes, port-starboard mirror symmetry in the networks, 3000 episodes, deploy "
                      "the policy (of one every 200 episodes from the end of the expert phase) that tracks best "
                      "on held-out validation paths", SURPASS),
    "fast": Preset("ours, for the least wall time to a competent controller (docs/performance.md): 8 ships in "
                   "parallel, 150 expert episodes, one update per 6 env steps at an actor learning rate of 0.016, "
                   "stop once the learner's last 100 episodes reach 95 % success", FAST),
}
"""Named presets; precedence on the CLI: preset < ``--config`` file < explicit ``--field`` flags."""
DEFAULT_PRESET = "default"


def check_preset_name(name, where: str = "") -> str:
    """``name`` if it is a preset, else ``ValueError`` naming the valid presets (``where`` prefixes it)."""
    if not isinstance(name, str) or name not in PRESETS:  # a JSON list or object is no preset either
        shown = repr(name) if len(repr(name)) <= 40 else repr(name)[:37] + "..."
        raise ValueError(f"{where}unknown preset {shown}; valid presets: {', '.join(PRESETS)}")
    return name


def preset_values(name: str) -> dict[str, Any]:
    """The field values of preset ``name`` (``ValueError`` naming the valid presets)."""
    check_preset_name(name)
    return {k: v for k, v in PRESETS[name].values.items() if k in FIELDS}


def preset_config(name: str = DEFAULT_PRESET, **overrides) -> TrainConfig:
    """The :class:`TrainConfig` of preset ``name`` with ``overrides`` on top."""
    return TrainConfig(**{**preset_values(name), **overrides})


def differs_from_preset(config: TrainConfig, name: str) -> dict[str, Any]:
    """``{field: value}`` of ``config`` where it differs from preset ``name`` (``chunk_episodes`` ignored)."""
    ref = preset_config(name).to_dict()
    return {k: v for k, v in config.to_dict().items() if v != ref[k] and k != "chunk_episodes"}


def with_preset(config: TrainConfig, preset: str | None) -> dict[str, Any]:
    """``config.to_dict()`` plus the preset's name (what ``config.json`` holds)."""
    d = config.to_dict()
    if preset is not None:
        d["preset"] = preset
    return d


def load_config_file(path: str) -> tuple[dict[str, Any], str | None]:
    """``(field values, preset name or None)`` of a JSON config file (``ValueError`` with one clear line).

    Accepts a run's ``config.json`` (fields, optionally ``"preset"``), a sweep's ``config.json`` (its
    ``"base"`` config) or any subset of the fields. Values are type-checked and the result validated.
    """
    from maritime_jax import files

    d = files.read_json(path, "--config")
    if isinstance(d, dict) and isinstance(d.get("base"), dict):  # a sweep's config.json
        d = {**d["base"], **({"preset": d["preset"]} if "preset" in d else {})}
    if not isinstance(d, dict):
        raise ValueError(f"--config {path}: expected a JSON object of config fields, got {type(d).__name__}")
    preset = d.get("preset")
    if preset is not None:
        check_preset_name(preset, f"--config {path}: ")
    values = {k: v for k, v in d.items() if k not in META_KEYS}
    unknown = sorted(set(values) - set(FIELDS))
    if unknown:
        raise ValueError(f"--config {path}: unknown config field(s) {', '.join(unknown)}; valid fields: "
                         f"{', '.join(FIELDS)}")
    try:
        values = {k: check_type(k, v) for k, v in values.items()}
        TrainConfig(**{**preset_values(preset or DEFAULT_PRESET), **values})
    except ValueError as e:
        raise ValueError(f"--config {path}: {e}") from None
    return values, preset
