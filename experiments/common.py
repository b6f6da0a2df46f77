"""Shared machinery of the experiments: the paper's numbers, the run context, evaluation and tables.

:class:`Context` holds the output directory, the presets compared, the seeds per preset and the trained
populations: each preset's expert-seeded training and its no-expert ablation (``DIR/<preset>/...``)
are trained at most once per context (or taken from existing run directories) and reused by every
experiment; LOS-PD is evaluated once on every case, each preset's RL once per case (one seed) or in
one vmapped call over its seeds, all cached.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from maritime_jax import files
from maritime_jax.training import records

# ============================================================================= the paper's numbers

PAPER_CALM_RL: dict[str, float] = {
    # Figs. 3-4: DDPG trained with the PD expert, calm water, d_RMSE in L.
    "eight-bottom-first": 0.3549,
    "eight-top-first": 0.3817,
    "ellipse-port": 0.3975,
    "ellipse-starboard": 0.3602,
    "cardioid-port": 0.4287,
    "cardioid-starboard": 0.5053,
    "sine": 1.0294,  # the authors' sine is unpublished: ours is a stand-in, indicative only
    "astroid-starboard": 1.3002,  # the paper says "astroid"; Table 3 uses the starboard one
}
PAPER_CALM_NOTES = {
    "sine": "the authors' sine is unpublished; ours is a stand-in (indicative only)",
    "astroid-starboard": "paper's 'astroid' (direction not stated; taken as starboard, as in Table 3)",
    "straight": "no calm-water number in the paper",
    "astroid-port": "no calm-water number in the paper",
}
PAPER_WIND_RL: list[dict] = [
    # Table 3 (Fig. 5 values in brackets where they differ); V_w in U_des, beta_w rad (towards).
    {"case": 1, "path": "straight", "wind_speed": 3.0, "wind_dir": -math.pi / 2, "d_rmse": 0.1254, "fig5": 0.1154},
    {"case": 2, "path": "eight-bottom-first", "wind_speed": 6.0, "wind_dir": math.pi / 4, "d_rmse": 0.6196,
     "fig5": 0.7512},
    {"case": 3, "path": "ellipse-port", "wind_speed": 6.0, "wind_dir": 0.0, "d_rmse": 0.6123, "fig5": None},
    {"case": 4, "path": "cardioid-starboard", "wind_speed": 3.0, "wind_dir": 0.0, "d_rmse": 0.4906, "fig5": None},
    {"case": 5, "path": "sine", "wind_speed": 3.0, "wind_dir": -math.pi / 4, "d_rmse": 1.0542, "fig5": None},
    {"case": 6, "path": "astroid-starboard", "wind_speed": 3.0, "wind_dir": 0.0, "d_rmse": 1.2831, "fig5": None},
]
PAPER_FIG7: dict[str, dict[str, float]] = {
    "eight-bottom-first": {"rl": 0.3549, "pd": 0.4189},
    "ellipse-starboard": {"rl": 0.3602, "pd": 0.3723},
    "cardioid-starboard": {"rl": 0.4910, "pd": 0.4927},
}
PAPER_ABLATION = ("without PD-expert episodes the agent never reaches a destination in 5000 episodes "
                  "and its loss collapses to 0 (paper §5, Fig. 6)")
PAPER_FIG2 = ("the paper gives Fig. 2 as curves only (no numbers): returns rise once the learner takes over "
              "after the 2000 expert episodes and stay high")

QUICK_ABLATION_EPISODES = 1000
QUICK_NOTE = (f"--quick trains one seed per preset: the expert-seeded agent with the full paper protocol (5000 "
              f"episodes, 2000 expert, seed 65220; every evaluation depends on it) but each preset's no-expert "
              f"ablation stopped after about {QUICK_ABLATION_EPISODES} of its 5000 episodes (the run stays "
              f"resumable: `maritime-jax train --resume --out DIR/PRESET/train_ablation --preset PRESET "
              f"--pd-episodes 0` completes it); every evaluation (all calm paths, all six wind cases, Fig. 7, 200 "
              f"random destinations) is run in full")
# ============================================================================= presets and deviations

DEVIATIONS: dict[str, dict[str, str]] = {
    # One entry per field whose default (preset "default") differs from the paper (preset "paper").
    "bc_weight": {
        "why": "an expert-cloning term -mean Q + bc_weight * mean((pi(s) - a_expert)^2) in the actor loss, with the "
               "expert's command stored for every visited state (DAgger-style labels): it keeps the actor near "
               "the expert where the critic is still wrong",
        "effect": "the term that makes the expert-seeded agent robust over seeds: on the paper's DDPG (clean expert, "
                  "Huber) it takes the seeds at >= 95 % success from 4/6 to 6/6 and eight-bottom-first d_RMSE from "
                  "0.834 ± 0.769 to 0.377 ± 0.022 L; removed from ours: 5/6 seeds, 0.398 ± 0.144 L",
    },
    "expert_noise_std": {
        "why": "the expert flies its command plus Gaussian noise (DART), so its episodes visit and label the "
               "recoveries from off-line states that waypoint tracking meets; stored labels stay clean",
        "effect": "alone on the paper's DDPG it costs seeds (2/6 against 4/6 at >= 95 %; eight 0.640 ± 0.294 "
                  "against 0.834 ± 0.769 L); with cloning it tightens tracking: eight 0.309 ± 0.016 against "
                  "0.378 ± 0.028 L (6/6 seeds both)",
    },
    "critic_loss": {
        "why": "TF-Agents' DDPG default is the Huber loss (delta 1); the squared TD error is DDPG's own loss "
               "and was steadier on the +100 sparse reward",
        "effect": "matters only without cloning: on the paper's DDPG, MSE keeps 4/6 seeds but tracks better (eight "
                  "0.415 ± 0.063 against 0.834 ± 0.769 L); in ours, Huber instead of MSE: 6/6 seeds, eight "
                  "0.316 ± 0.018 against 0.309 ± 0.016 L",
    },
}
DEVIATIONS_COMBINED = ("preset paper: 4/6 seeds at >= 95 % success over the last 500 episodes (0.803 ± 0.399), eight "
                       "0.834 ± 0.769 L; preset default: 6/6 (1.000 ± 0.000), eight 0.309 ± 0.016 L. An earlier 16-seed "
                       "sweep: 10/16 against 16/16, eight 0.72 ± 0.78 against 0.311 ± 0.016 L")
DEVIATIONS_COMMAND = ("maritime-jax sweep --seeds 6 --set bc_weight=0,30 --set expert_noise_std=0,0.3 "
                      "--set critic_loss=huber,mse --out DIR")
"""The factorial sweep (48 members, benchmarks/results/deviations_factorial.json) that measured each deviation
alone and together."""
AMBIGUITIES: dict[str, str] = {
    # Same in both presets: where the paper's table, text and its authors' code disagree or are silent.
    "noise_episodes": "Table 1 says 11000 learner episodes of noise decay; the authors' code used 9000. Both presets "
                      "follow the table (not measured)",
    "random_episodes": "not in Table 1: the authors' loop stored one random-policy episode first; both presets do",
    "episode_end_update": "the authors' loop made one extra update at the end of every episode; ours makes the same "
                          "number but pays them every 16 blocks of 10 steps (one schedule for every member of a "
                          "sweep), so they land up to 159 steps later",
    "update_every": "one update per 10 env steps, counted over all ships; updates start once the buffer holds a batch",
    "lr_decay_steps": "decay per 40000 gradient updates, smooth (TF's ExponentialDecay default), not staircase",
    "bc_q_filter": "off in both presets; it only acts with bc_weight > 0",
    "substeps": "numerics, not the algorithm: RK4 with 2 sub-steps per 0.3 step and the exact rudder lag match the "
                "float64 reference within 0.005 % on the turning circles (the paper does not name its integrator)",
    "observations": "not stated in the paper: the networks see the fixed-scaled [e/4, chi_e/pi, d/25, 2.5 r]",
    "evaluation": "the authors' evaluation ended an episode at a missed waypoint (500-step cap); ours advances past "
                  "it and counts it, so every d_RMSE covers the whole path",
}


def preset_description(name: str) -> str:
    from maritime_jax.training.config import PRESETS

    return PRESETS[name].description


def deviation_rows() -> list[dict]:
    """One row per field where the default preset differs from the paper preset, values from the presets."""
    from maritime_jax.training.config import differs_from_preset, preset_config

    paper = preset_config("paper").to_dict()
    ours = differs_from_preset(preset_config("default"), "paper")
    rows = [{"field": f, "paper": paper[f], "ours": v, **DEVIATIONS.get(f, {"why": "(undocumented)", "effect": "-"})}
            for f, v in ours.items()]
    return rows + [{"field": "all three together", "paper": "preset paper", "ours": "preset default", "why": "-",
                    "effect": DEVIATIONS_COMBINED}]


def deviations_markdown(rows: list[dict]) -> str:
    """The deviations table and the fields that are the same in both presets but ambiguous in the paper."""
    table = md_table(["field", "paper (preset paper)", "ours (preset default)", "why", "measured effect"],
                     [[f"`{r['field']}`" if r["field"] in DEVIATIONS else r["field"], f"{r['paper']}", f"{r['ours']}",
                       r["why"], r["effect"]] for r in rows])
    from maritime_jax.training.config import FIELDS

    notes = "\n".join(f"- `{f}`: {t}." if f in FIELDS else f"- {f}: {t}." for f, t in AMBIGUITIES.items())
    return (table + f"\n\nMeasured with `{DEVIATIONS_COMMAND}` (all 8 combinations x 6 seeds, 65220-65225, full "
            "protocol; seeds at >= 95 % success over the last 500 episodes; d_RMSE on eight-bottom-first, mean ± std "
            "in L; table in docs/deviations.md). Every other field is the paper's in both presets; where the "
            "paper's table, its text and its authors' code disagree or are silent, both presets do this:\n\n" + notes)


RANDOM_GOAL_SEED = 20240626  # evaluation destinations: a key unrelated to the training seed

# ============================================================================= small helpers


def verdict(ours: float, paper: float | None) -> str:
    """Plain-words comparison of our d_RMSE with the paper's (lower is better)."""
    if paper is None or ours is None or not math.isfinite(ours):
        return "-"
    if ours <= paper:
        return "meets/beats paper"
    ratio = ours / paper
    if ratio <= 1.10:
        return f"misses by {100 * (ratio - 1):.0f}% (within 10%)"
    return f"**misses** ({ratio:.2f}x paper)"


def fmt(x, digits: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, float) and not math.isfinite(x):
        return "nan"
    return f"{float(x):.{digits}f}"


def md_table(header: list[str], rows: list[list[Any]]) -> str:
    """A GitHub-markdown table (cells already strings or formatted with :func:`fmt`)."""
    cell = lambda v: v if isinstance(v, str) else fmt(v)  # noqa: E731
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def source_revision() -> dict:
    """The git commit of the source tree and whether it had uncommitted changes (read-only git calls)."""
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                                capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "git_dirty": None}
    if head.returncode != 0:
        return {"git_commit": None, "git_dirty": None}
    return {"git_commit": head.stdout.strip(), "git_dirty": bool(status.stdout.strip())}


def machine_info() -> dict:
    """:func:`maritime_jax.host.machine_info` and the source revision, for results.json."""
    from maritime_jax import host

    return {**source_revision(), **host.machine_info()}


def say(msg: str) -> None:
    print(msg, flush=True)


# ============================================================================= output directory


OutDirError = records.RecordError
"""``--out`` cannot be used (not empty without --overwrite, or not a directory)."""


def _preset_names() -> tuple[str, ...]:
    from maritime_jax.training.config import PRESETS

    return tuple(PRESETS)


OWN_ENTRIES = (*_preset_names(), "train_expert", "train_ablation", "fig2_training", "fig3_4_calm_paths",
               "table3_wind", "fig6_ablation", "fig7_rl_vs_pd", "random_goals", "results.json", "report.md")
"""What the experiments write under ``--out`` (``--overwrite`` removes exactly these first): one folder per
preset with its trainings, one per experiment, results.json and report.md (``train_*``: the older layout)."""


def check_out_dir(out: str, overwrite: bool, keep: tuple[str, ...] = ()) -> None:
    """Refuse a non-empty ``out`` unless ``overwrite`` (then clear our own entries, except ``keep``).

    Raises :class:`OutDirError` before touching anything (:func:`maritime_jax.training.records.prepare_dir`).
    """
    records.prepare_dir(out, OWN_ENTRIES, overwrite=overwrite, keep=keep, hint="pass --overwrite to replace its results")


# ============================================================================= trained populations


WHICH = ("expert", "ablation")
"""The two trainings of every preset: expert-seeded (the paper protocol) and the no-expert ablation."""


@dataclass
class Population:
    """The K trained members (seeds ``seed + i``) of one preset and training (``"expert"`` / ``"ablation"``).

    ``cols``: per-member per-episode columns (``runs.read_metrics``); ``params``: the actors' flat
    parameters stacked on a leading member axis; ``record``: where it was trained and how long it took.
    """

    preset: str
    which: str
    configs: list
    cols: list
    actor_apply: Callable
    params: Any
    record: dict

    @property
    def k(self) -> int:
        return len(self.configs)

    def member(self, i: int):
        return self.params[i]


def actor_apply_for(config):
    """``actor_apply(params, obs) -> action`` shared by every config with the same network shapes.

    One function object per shape, so the evaluations of both presets reuse one compilation.
    """
    from maritime_jax.training.config import TrainConfig
    from maritime_jax.training.sweep import member_actor_apply

    shape = {k: getattr(config, k) for k in ("algo", "actor_hidden", "critic_obs_hidden", "critic_action_hidden",
                                             "critic_joint_hidden") if hasattr(config, k)}
    return member_actor_apply(TrainConfig(**shape))


def stat(values) -> dict:
    """Mean, std (ddof 1), median, quartiles, min, max and n of a list of numbers (NaN-safe)."""
    x = np.asarray([np.nan if v is None else v for v in values], float)
    ok = x[np.isfinite(x)]
    if not len(ok):
        return {"n": int(len(x)), "mean": None, "std": None, "median": None, "q1": None, "q3": None, "min": None,
                "max": None, "values": x.tolist()}
    return {"n": int(len(x)), "mean": float(ok.mean()), "std": float(ok.std(ddof=1)) if len(ok) > 1 else 0.0,
            "median": float(np.median(ok)), "q1": float(np.percentile(ok, 25)), "q3": float(np.percentile(ok, 75)),
            "min": float(ok.min()), "max": float(ok.max()), "values": x.tolist()}


def stat_cell(st: dict | None, digits: int = 4) -> str:
    """One seed: the number; several: ``mean ± std``."""
    if not st or st["mean"] is None:
        return "-"
    if st["n"] == 1:
        return fmt(st["mean"], digits)
    d = max(digits - 1, 2) if digits else 0
    missing = sum(v is None or not math.isfinite(v) for v in st["values"])
    return f"{st['mean']:.{d}f} ± {st['std']:.{d}f}" + (f" ({st['n'] - missing} of {st['n']})" if missing else "")


def seed_range(seeds) -> str:
    """``1 (65220)`` or ``16 (65220..65235)``."""
    return f"{len(seeds)} ({seeds[0]})" if len(seeds) == 1 else f"{len(seeds)} ({seeds[0]}..{seeds[-1]})"


def seeds_at(st: dict, target: float = 0.95) -> int:
    """Members whose value is at least ``target`` (the success count of the seed tables)."""
    return int(sum(v is not None and v >= target for v in st["values"]))


def median_member(values) -> int:
    """Index of the member at the median of ``values`` (lower median; the member plotted for a population)."""
    x = np.asarray(values, float)
    x = np.where(np.isfinite(x), x, np.inf)
    return int(np.argsort(x, kind="stable")[(len(x) - 1) // 2])


# ============================================================================= the context


@dataclass
class Context:
    """What every experiment's ``run(ctx)`` gets.

    ``out_dir``: where everything goes. ``presets``: the named presets to train and compare (default
    all, ``paper`` first). ``seeds``: members per preset and training; 1 trains with ``run_training``
    into ``out_dir/<preset>/train_{expert,ablation}`` (resumable run directories), K > 1 trains each
    preset's K expert-seeded and K no-expert members in one sweep (``training.sweep.run_sweep``, one
    compiled call per preset) into ``out_dir/<preset>/sweep``. ``quick``: see :data:`QUICK_NOTE`.
    ``runs``: ``{(preset, which): run_dir}`` existing one-seed runs to reuse. ``overrides``: config
    changes for every training (a test hook: tiny runs); ``ablation_episodes``: stop the one-seed
    ablation after about this many episodes (whole chunks; its config keeps the full count).
    ``rl_jitter_copies``: size of the rounding-sensitivity check (one seed only; 0: off).
    ``calm_paths`` / ``wind_cases`` / ``random_goal_episodes``: evaluation set (defaults: all).
    Identical programs compile once through the persistent compile cache the CLI and the module
    mains turn on (:func:`maritime_jax.host.setup_compile_cache`): the no-expert ablation's training
    program is the expert run's (``pd_episodes`` is a traced hyperparameter), so its compilation is
    a cache hit.
    ``vessel``: the ship of every training and evaluation (a built-in name or a vessel .json file; the
    paper's KCS by default; reused runs must have trained it).
    ``algo``: the learner of every training (the paper's DDPG by default; ``td3``/``sac`` keep each
    preset's other fields, so ``paper`` with them is the paper-style protocol without cloning).
    ``with_disturbances``: also run :mod:`experiments.disturbance_training` (not in the paper), on
    ``disturbance_grid`` (a :class:`~maritime_jax.tasks.disturbance_grid.Grid`; default the default grid).
    """

    out_dir: str
    quick: bool = False
    progress: bool = True
    presets: tuple[str, ...] = field(default_factory=_preset_names)
    seeds: int = 1
    runs: dict = field(default_factory=dict)
    overrides: dict = field(default_factory=dict)
    ablation_episodes: int | None = None
    calm_paths: tuple[str, ...] | None = None
    wind_cases: tuple | None = None
    random_goal_episodes: int = 200
    rl_jitter_copies: int = 8
    devices: Any = None
    vessel: str = "kcs"
    algo: str = "ddpg"
    with_disturbances: bool = False
    disturbance_grid: Any = None
    timings: dict = field(default_factory=dict)
    _pops: dict = field(default_factory=dict, repr=False)
    _evals: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        from maritime_jax.tasks.tracking import TABLE3_WIND_CASES
        from maritime_jax.tasks.paths import PATH_NAMES

        if self.calm_paths is None:
            self.calm_paths = tuple(PATH_NAMES)
        if self.wind_cases is None:
            self.wind_cases = tuple(TABLE3_WIND_CASES)
        if self.ablation_episodes is None and self.quick:
            self.ablation_episodes = QUICK_ABLATION_EPISODES

    # ----------------------------------------------------------------------- paths

    def path(self, *parts: str, mkdir_parent: bool = True) -> str:
        p = os.path.join(self.out_dir, *parts)
        if mkdir_parent:
            os.makedirs(os.path.dirname(p) or ".", exist_ok=True)
        return p

    def rel(self, p: str) -> str:
        return os.path.relpath(p, self.out_dir)

    # ----------------------------------------------------------------------- trainings

    def config(self, preset: str, which: str):
        """The TrainConfig of preset ``preset``'s ``"expert"`` (paper protocol) or ``"ablation"`` run.

        A shortened ablation (``ablation_episodes``) keeps this config (so its compiled program is the
        expert run's, and the run can be resumed to the full protocol) and stops early instead.
        """
        from maritime_jax.training.config import preset_config

        cfg = preset_config(preset, **{"vessel": self.vessel, "algo": self.algo, **self.overrides})
        if which == "expert":
            return cfg
        if which == "ablation":
            return cfg.replace(pd_episodes=0)
        raise ValueError(f"unknown training {which!r}")

    @property
    def learner(self) -> str:
        """The learner's name for titles (``DDPG``, ``TD3``, ``SAC``)."""
        return self.algo.upper()

    def stop_after_chunks(self, preset: str, which: str) -> int | None:
        """Chunks after which a one-seed ``which`` run stops early (None: the whole protocol)."""
        cfg = self.config(preset, which)
        if which != "ablation" or self.ablation_episodes is None or self.ablation_episodes >= cfg.episodes:
            return None
        return max(1, math.ceil(self.ablation_episodes / cfg.chunk_episodes))

    def population(self, preset: str, which: str = "expert") -> Population:
        """The trained members of ``preset``'s ``which`` training (trained once, or loaded from ``runs``)."""
        key = (preset, which)
        if key not in self._pops:
            if self.seeds == 1:
                self._pops[key] = self._train_one(preset, which)
            else:
                self._pops.update(self._train_sweep(preset))
        return self._pops[key]

    def _train_one(self, preset: str, which: str) -> Population:
        from maritime_jax.training.runs import (METRICS_FILE, SUMMARY_FILE, RunDirError, load_run, read_metrics,
                                                run_training)

        given = self.runs.get((preset, which))
        d = given or self.path(preset, f"train_{which}")
        if given:
            cfg, ts = load_run(given)  # validates (RunDirError) before anything else runs
            if self.ship(cfg.vessel) != self.ship():
                raise RunDirError(f"{given} trained vessel {cfg.vessel!r}, not {self.vessel!r}")
            if cfg.algo != self.algo:
                raise RunDirError(f"{given} trained learner {cfg.algo!r}, not {self.algo!r} (give --algo {cfg.algo})")
            try:
                summary = files.read_json(os.path.join(given, SUMMARY_FILE), "run summary")
            except ValueError as e:
                raise RunDirError(str(e)) from None
            say(f"[{preset}/{which}] reusing the trained run {given}")
        else:
            cfg = self.config(preset, which)
            stop = self.stop_after_chunks(preset, which)
            short = (f", stopped after {stop} chunk(s) of {cfg.chunk_episodes} (about {stop * cfg.chunk_episodes} "
                     f"episodes)" if stop else "")
            say(f"[{preset}/{which}] training preset {preset}: {cfg.episodes} episodes, {cfg.pd_episodes} expert "
                f"(LOS-PD) episodes, seed {cfg.seed}, {cfg.num_envs} ship(s){short} -> {d}")
            t0 = time.perf_counter()
            ts, summary = run_training(cfg, d, overwrite=True, progress=self.progress, stop_after_chunks=stop,
                                       preset=preset)
            self.timings[f"train_{preset}_{which}_s"] = round(time.perf_counter() - t0, 2)
            say(f"[{preset}/{which}] done in {summary['wall_s']:.1f} s (compile {summary['compile_s']:.1f} s); "
                f"success all {summary['success_rate_all']:.3f}, last 500 {summary['success_rate_last_500']:.3f}")
        from maritime_jax.agents import learner as learner_mod

        params = np.asarray(learner_mod.make(cfg).policy(ts.agent))[None]
        record = {"run_dir": d, "trained_here": not given, "summary": summary, "config": cfg.to_dict(),
                  "members": 1, "wall_s": summary["wall_s"], "compile_s": summary["compile_s"]}
        return Population(preset, which, [cfg], [read_metrics(os.path.join(d, METRICS_FILE))],
                          actor_apply_for(cfg), params, record)

    def _train_sweep(self, preset: str) -> dict:
        """Both trainings of ``preset`` over ``seeds`` seeds: one sweep, one compiled call (pd_episodes is traced)."""
        from maritime_jax.host import select_devices
        from maritime_jax.training.sweep import member_cols, run_sweep

        cfg = self.config(preset, "expert")
        grid = {"pd_episodes": (cfg.pd_episodes, 0)} if cfg.pd_episodes else {}
        d = os.path.join(self.out_dir, preset, "sweep")
        say(f"[{preset}] sweep: preset {preset}, {self.seeds} seeds ({cfg.seed}..{cfg.seed + self.seeds - 1}) x "
            f"pd_episodes {', '.join(map(str, grid.get('pd_episodes', (0,))))}, {cfg.episodes} episodes each -> {d}")
        t0 = time.perf_counter()
        res = run_sweep(cfg, self.seeds, grid, d, eval_paths=(), devices=self.devices or select_devices(),
                        progress=self.progress, overwrite=True, preset=preset, log=say)
        self.timings[f"train_{preset}_sweep_s"] = round(time.perf_counter() - t0, 2)
        s = res.summary
        out = {}
        for which in WHICH:
            pd = cfg.pd_episodes if which == "expert" else 0
            ms = [m for m in res.members if m.config.pd_episodes == pd]
            rows = [s["member_results"][m.index] for m in ms]
            record = {"run_dir": d, "trained_here": True, "members": len(ms), "wall_s": s["wall_s"],
                      "compile_s": s["compile_s"], "config": ms[0].config.to_dict(), "sweep_members": s["members"],
                      "member_summaries": [{k: r[k] for k in ("member", "seed", "success_rate_last_500",
                                                              "success_rate_all", "episodes", "env_steps",
                                                              "updates")} for r in rows]}
            out[(preset, which)] = Population(
                preset, which, [m.config for m in ms], [member_cols(res.logs[m.index], res.log_fields[m.index]) for m in ms],
                actor_apply_for(cfg), np.stack([np.asarray(res.actors[m.index]) for m in ms]), record)
        return out

    def training_record(self, preset: str, which: str) -> dict:
        """Run (or sweep) dir, config, members, wall/compile times and per-member training statistics."""
        from experiments.fig2_training import phase_stats

        pop = self.population(preset, which)
        phases = [phase_stats(c) for c in pop.cols]
        keys = ("success_all", "success_learner", "success_last_500", "first_learner_success_episode",
                "critic_loss_last100", "episodes")
        return {**pop.record, "preset": preset, "which": which, "seeds": [c.seed for c in pop.configs],
                "stats": {k: stat([ph[k] for ph in phases]) for k in keys}}

    def ship(self, spec: str | None = None):
        """The :class:`~maritime_jax.sim.Vessel` of ``spec`` (default: this context's vessel)."""
        from maritime_jax.sim import get_vessel

        return get_vessel(self.vessel if spec is None else spec)

    # ----------------------------------------------------------------------- waypoint evaluation

    def case_list(self) -> list[tuple[str, tuple[float, float]]]:
        """Every evaluation case: the calm paths (plus Fig. 7's), then the wind cases."""
        calm = list(self.calm_paths) + [p for p in PAPER_FIG7 if p not in self.calm_paths]
        return [(p, (0.0, 0.0)) for p in calm] + [(p, (float(w[0]), float(w[1]))) for p, w in self.wind_cases]

    def _cases(self):
        if "cases" not in self._evals:
            from maritime_jax.tasks import tracking as ev

            pairs = self.case_list()
            allc = ev.make_cases([p for p, _ in pairs], [w for _, w in pairs], product=False)
            K, T = int(allc.waypoints.shape[1]), allc.t_max
            singles = [ev.make_cases([p], [w], product=False, pad_waypoints=K, pad_steps=T) for p, w in pairs]
            self._evals["cases"] = (pairs, allc, singles)
        return self._evals["cases"]

    def pd_evaluation(self) -> list[tuple]:
        """LOS-PD on every case of :meth:`case_list`, each on its own: ``[(results, record)]``."""
        if "pd" not in self._evals:
            import jax

            from maritime_jax.control import controllers
            from maritime_jax.tasks import tracking as ev

            pairs, _, singles = self._cases()
            vessel = self.ship()
            fn, prm = tuple(controllers.pd_controller(vessel.max_rudder))
            say(f"[evaluate] {len(pairs)} waypoint cases, one at a time: LOS-PD")
            t0 = time.perf_counter()
            per = [jax.block_until_ready(ev.run_cases(fn, prm, c, vessel)) for c in singles]
            self.timings["evaluate_waypoints_pd_s"] = round(time.perf_counter() - t0, 2)
            self._evals["pd"] = [(r, ev.results_to_records(c, r)[0]) for c, r in zip(singles, per)]
        return self._evals["pd"]

    def rl_evaluation(self, preset: str) -> dict:
        """The RL members of ``preset`` (expert-seeded) on every case of :meth:`case_list`.

        One seed: each case on its own (a batch of one, padded to the common waypoint count and step
        limit: one compilation, and every number equals what ``maritime-jax evaluate`` gives for that
        path alone), because the trained actor's closed loop is sensitive to float rounding and XLA
        rounds the actor's matmuls differently for different batch sizes. That sensitivity is measured
        instead: the policy is also run with ``rl_jitter_copies`` copies of its parameters perturbed by
        a relative ``JITTER_REL`` (a few float32 ulps), giving a d_RMSE range per case. K seeds: all
        members on all cases in one vmapped call (the spread over seeds replaces the jitter check).

        Returns ``{"records": [[record per member] per case], "results": [per case: Results with a
        leading member axis], "rl_jitter": [dict or None per case]}``.
        """
        if preset in self._evals:
            return self._evals[preset]
        import jax

        from maritime_jax.control import controllers
        from maritime_jax.tasks import tracking as ev

        pop = self.population(preset, "expert")
        pairs, allc, singles = self._cases()
        vessel = self.ship()
        rl_fn = controllers.rl_controller(pop.actor_apply, vessel.max_rudder)
        t0 = time.perf_counter()
        if pop.k == 1:  # results[c]: Results of case c with a leading member axis
            say(f"[evaluate] {len(pairs)} waypoint cases, one at a time: RL policy of preset {preset}")
            results = [jax.block_until_ready(ev.run_cases(rl_fn, pop.member(0), c, vessel)) for c in singles]
        else:
            say(f"[evaluate] {len(pairs)} waypoint cases x {pop.k} seeds in one vmapped call: RL of preset {preset}")
            res = jax.device_get(jax.block_until_ready(ev.run_policies(rl_fn, pop.params, allc, vessel)))
            results = [jax.tree_util.tree_map(lambda a, c=c: np.asarray(a)[:, c], res) for c in range(len(pairs))]
        records = [[ev.results_to_records(single, jax.tree_util.tree_map(lambda a, m=m: a[m:m + 1], r))[0]
                    for m in range(pop.k)] for single, r in zip(singles, results)]
        self.timings[f"evaluate_waypoints_rl_{preset}_s"] = round(time.perf_counter() - t0, 2)
        out = {"records": records, "results": results, "rl_jitter": [None] * len(pairs)}
        if pop.k == 1 and self.rl_jitter_copies > 0:
            out["rl_jitter"] = self._jitter(preset, rl_fn, pop.member(0), allc, records)
        self._evals[preset] = out
        return out

    def _jitter(self, preset, rl_fn, params, allc, records) -> list[dict]:
        import jax

        from maritime_jax.tasks import tracking as ev

        say(f"[evaluate] rounding sensitivity of preset {preset}: RL with {self.rl_jitter_copies} copies of its "
            f"parameters perturbed by a relative {JITTER_REL:g}")
        t0 = time.perf_counter()
        res = jax.block_until_ready(ev.run_policies(rl_fn, jitter_params(params, self.rl_jitter_copies, JITTER_REL),
                                                    allc, self.ship()))
        self.timings[f"evaluate_rl_jitter_{preset}_s"] = round(time.perf_counter() - t0, 2)
        d, missed = np.asarray(res.d_rmse, float), np.asarray(res.waypoints_missed)
        out = []
        for c, recs in enumerate(records):
            base = recs[0]["d_rmse"]
            vals = np.append(d[:, c], base)
            out.append({"copies": int(d.shape[0]), "relative_perturbation": JITTER_REL,
                        "d_rmse_min": float(vals.min()), "d_rmse_max": float(vals.max()),
                        "d_rmse_mean": float(vals.mean()), "d_rmse_std": float(vals.std()),
                        "spread_rel": float((vals.max() - vals.min()) / max(base, 1e-9)),
                        "waypoints_missed_max": int(max(missed[:, c].max(), recs[0]["waypoints_missed"]))})
        return out

    def lookup(self, path: str, wind: tuple[float, float] = (0.0, 0.0)) -> dict:
        """One case: ``{"pd", "pd_track", "waypoints", "beam", "rl": {preset: {"records", "member", "track",
        "rl_jitter", "seeds"}}}``; ``member`` is the median-d_RMSE member, whose ``track`` is plotted;
        ``beam`` is the vessel's B/L (hull outlines)."""
        import jax

        from maritime_jax.tasks import tracking as ev

        pairs, _, singles = self._cases()
        c = next(i for i, k in enumerate(pairs) if k[0] == path and np.allclose(k[1], wind))
        pd_res, pd_rec = self.pd_evaluation()[c]
        pd_tr = ev.case_track(singles[c], pd_res, 0)
        vessel = self.ship()
        out = {"pd": pd_rec, "pd_track": pd_tr, "waypoints": pd_tr["waypoints"], "beam": vessel.B / vessel.L, "rl": {}}
        for p in self.presets:
            e = self.rl_evaluation(p)
            recs = e["records"][c]
            m = median_member([r["d_rmse"] for r in recs])
            one = jax.tree_util.tree_map(lambda a, m=m: a[m:m + 1], e["results"][c])
            out["rl"][p] = {"records": recs, "member": m, "track": ev.case_track(singles[c], one, 0),
                            "rl_jitter": e["rl_jitter"][c], "seeds": [cf.seed for cf in self.population(p).configs]}
        return out


JITTER_REL = 1e-6
"""Relative size of the parameter perturbations of the rounding-sensitivity check (float32 ulp ~ 1.2e-7)."""


def jitter_params(params, copies: int, rel: float, seed: int = 0):
    """``copies`` perturbed copies of a parameter pytree (leading axis): ``x * (1 + rel * N(0, 1))``."""
    import jax
    import jax.numpy as jnp

    leaves, treedef = jax.tree_util.tree_flatten(params)
    keys = jax.random.split(jax.random.PRNGKey(seed), max(len(leaves), 1))
    out = []
    for k, x in zip(keys, leaves):
        x = jnp.asarray(x)
        if jnp.issubdtype(x.dtype, jnp.floating):
            noise = jax.random.normal(k, (copies,) + x.shape, x.dtype)
            out.append(x[None] * (1 + rel * noise))
        else:
            out.append(jnp.broadcast_to(x, (copies,) + x.shape))
    return jax.tree_util.tree_unflatten(treedef, out)


JITTER_NOTE = ("'Jittered' is the rounding-sensitivity check: the same RL policy with its parameters perturbed by a "
               "relative 1e-6 (a few float32 ulps; 8 copies plus the unperturbed one). Where that range is wide, "
               "the closed loop is chaotic at the float-rounding level and the RL d_RMSE's last digits (often "
               "its first) are not meaningful. LOS-PD, checked the same way, moves by less than 1e-4 of its value.")


CELL_NOTE = ("RL cells: with one seed per preset, the d_RMSE (and, in brackets, its jittered min-max range); with "
             "K seeds, the mean ± std over the seeds, and the figures show each preset's median-d_RMSE seed. 'wp': "
             "waypoints reached (one seed) or the seeds that reached every waypoint. 'vs paper' compares the "
             "(mean) d_RMSE with the paper's number.")


def jitter_cell(j: dict | None) -> str:
    """``min-max`` of the RL d_RMSE under parameter jitter, for a table cell."""
    if not j:
        return "-"
    return f"{j['d_rmse_min']:.3f}-{j['d_rmse_max']:.3f}"


def short_record(rec: dict) -> dict:
    """The metrics of an evaluation record worth keeping in results.json."""
    keys = ("d_rmse", "waypoints_reached", "waypoints_missed", "waypoints_total", "waypoints_reached_fraction",
            "completed", "steps", "time_limit", "max_abs_e")
    return {k: rec[k] for k in keys}


PRESET_COLORS = {"paper": "tab:blue", "default": "tab:red"}
"""Plot colour of each preset's RL (others: matplotlib's cycle)."""


def preset_color(preset: str, i: int = 0) -> str:
    return PRESET_COLORS.get(preset, f"C{(i + 2) % 10}")


def seeds_note(k: int) -> str:
    return "one seed" if k == 1 else f"median member of {k} seeds"


def rl_pd_panel(case: dict, title: str, wind_speed: float = 0.0, wind_dir: float = 0.0):
    """A :class:`~maritime_jax.viz.plots.Panel`: each preset's RL track (its median member) and LOS-PD."""
    from maritime_jax.viz.plots import Panel, TrackLine

    tracks = []
    for i, (p, rl) in enumerate(case["rl"].items()):
        k = len(rl["records"])
        tracks.append(TrackLine(rl["track"]["position"], rl["track"]["psi"],
                                label=f"RL, preset {p}" + ("" if k == 1 else f" (median of {k} seeds)"),
                                d_rmse=rl["records"][rl["member"]]["d_rmse"], color=preset_color(p, i),
                                linestyle="-" if i == 0 else "--", beam=case["beam"]))
    tracks.append(TrackLine(case["pd_track"]["position"], case["pd_track"]["psi"], label="LOS-PD",
                            d_rmse=case["pd"]["d_rmse"], color="tab:green", linestyle="-.", beam=case["beam"]))
    return Panel(case["waypoints"], tracks, title=title, wind_speed=wind_speed, wind_dir=wind_dir)


def rl_stats(records: list[dict], pd: dict, paper_rl: float | None, jitter: dict | None = None) -> dict:
    """One preset's RL on one case over its members: d_RMSE statistics, completeness, verdicts."""
    d = stat([r["d_rmse"] for r in records])
    complete = sum(r["waypoints_missed"] == 0 and r["completed"] for r in records)
    return {"d_rmse": d, "reached_fraction": stat([r["waypoints_reached_fraction"] for r in records]),
            "complete_seeds": int(complete), "seeds": len(records),
            "record": short_record(records[0]) if len(records) == 1 else None, "rl_jitter": jitter,
            "rl_vs_paper": verdict(d["mean"], paper_rl), "rl_minus_pd": d["mean"] - pd["d_rmse"],
            "beats_pd_seeds": int(sum(r["d_rmse"] < pd["d_rmse"] for r in records))}


def rl_pd_row(case: dict, paper_rl: float | None) -> dict:
    """The RL (per preset) and PD columns shared by the calm and wind tables for one :meth:`Context.lookup`."""
    pd = case["pd"]
    return {"pd": short_record(pd), "paper_rl": paper_rl,
            "presets": {p: rl_stats(rl["records"], pd, paper_rl, rl["rl_jitter"]) for p, rl in case["rl"].items()}}


def rl_cell(x: dict) -> str:
    """A preset's RL d_RMSE: one seed with its jittered range, or mean ± std over seeds."""
    if x["seeds"] == 1:
        j = jitter_cell(x["rl_jitter"])
        return fmt(x["d_rmse"]["mean"]) + ("" if j == "-" else f" ({j})")
    return stat_cell(x["d_rmse"])


def wp_cell(x: dict) -> str:
    """Waypoints reached (one seed) or the seeds that completed the path."""
    if x["record"] is not None:
        return f"{x['record']['waypoints_reached']}/{x['record']['waypoints_total']}"
    return f"{x['complete_seeds']}/{x['seeds']} seeds complete"


def rl_pd_header(presets) -> list[str]:
    """Column names of :func:`rl_pd_cells` for ``presets``."""
    return ([f"RL {p}" for p in presets] + ["our PD"] + [f"RL {p} wp" for p in presets] + ["PD wp"]
            + [f"RL {p} vs paper" for p in presets] + ["best here"])


def rl_pd_cells(row: dict) -> list[str]:
    """Report cells of a :func:`rl_pd_row` row: RL per preset, PD, waypoints, verdicts, the best controller."""
    xs, pd = row["presets"], row["pd"]
    best = min([(x["d_rmse"]["mean"], f"RL {p}") for p, x in xs.items()] + [(pd["d_rmse"], "PD")])[1]
    return ([rl_cell(x) for x in xs.values()] + [fmt(pd["d_rmse"])] + [wp_cell(x) for x in xs.values()]
            + [f"{pd['waypoints_reached']}/{pd['waypoints_total']}"] + [x["rl_vs_paper"] for x in xs.values()]
            + [best])


def rl_pd_summary(rows: list[dict], unit: str, label: str) -> dict:
    """Per preset: counts and means over rows of :func:`rl_pd_row`, keyed for results.json.

    ``unit`` names the rows (``paths`` / ``cases``); ``rl_incomplete`` lists the rows' ``label`` where a
    seed missed a waypoint; the means are over the rows with a paper number.
    """
    with_paper = [r for r in rows if r["paper_rl"] is not None]
    mean = (lambda xs: float(np.mean(xs)) if with_paper else None)  # noqa: E731
    out = {f"{unit}_with_paper_number": len(with_paper), "mean_paper_rl": mean([r["paper_rl"] for r in with_paper]),
           "mean_pd": mean([r["pd"]["d_rmse"] for r in with_paper]),
           "pd_incomplete": [r[label] for r in rows if r["pd"]["waypoints_missed"] > 0 or not r["pd"]["completed"]],
           "presets": {}}
    for p in (rows[0]["presets"] if rows else {}):
        xs = [(r, r["presets"][p]) for r in rows]
        out["presets"][p] = {
            "rl_meets_paper": sum(x["d_rmse"]["mean"] <= r["paper_rl"] for r, x in xs if r["paper_rl"] is not None),
            "rl_beats_pd": sum(x["d_rmse"]["mean"] < r["pd"]["d_rmse"] for r, x in xs),
            "mean_rl": mean([x["d_rmse"]["mean"] for r, x in xs if r["paper_rl"] is not None]),
            "rl_max_jitter_spread_rel": max((x["rl_jitter"]["spread_rel"] for _, x in xs if x["rl_jitter"]),
                                            default=None),
            "rl_incomplete": [r[label] for r, x in xs if x["complete_seeds"] < x["seeds"]],
        }
    return out


def summary_sentence(s: dict, unit: str, what: str = "on", n_rows: int | None = None) -> str:
    """Plain words for :func:`rl_pd_summary`: per preset, meets-paper count, mean d_RMSE, beats-PD count."""
    parts = []
    for p, x in s["presets"].items():
        parts.append(f"preset {p}: RL meets or beats the paper {what} {x['rl_meets_paper']} of "
                     f"{s[f'{unit}_with_paper_number']} {unit} with a paper number (mean d_RMSE "
                     f"{fmt(x['mean_rl'])}), beats our PD {what} {x['rl_beats_pd']} of {n_rows}"
                     + (f"; incomplete (a waypoint missed) {what} {', '.join(map(str, x['rl_incomplete']))}"
                        if x["rl_incomplete"] else ""))
    return ("; ".join(parts) + f". Paper mean {fmt(s['mean_paper_rl'])}, our PD {fmt(s['mean_pd'])}"
            + (f"; PD missed waypoints {what} {', '.join(map(str, s['pd_incomplete']))}" if s["pd_incomplete"] else "")
            + ".")


def save_panels(ctx, name: str, panels: list, per_case_files: list[str], overview_file: str, ncols: int,
                suptitle: str) -> list[str]:
    """One PNG per panel and an overview of all of them under ``ctx.path(name)``; relative paths, overview first."""
    from maritime_jax.viz.plots import save_track_panels

    plots = []
    for panel, fname in zip(panels, per_case_files):
        f = ctx.path(name, fname)
        save_track_panels(f, [panel], ncols=1, panel_size=(6.0, 5.5))
        plots.append(ctx.rel(f))
    overview = ctx.path(name, overview_file)
    save_track_panels(overview, panels, ncols=min(ncols, len(panels)), suptitle=suptitle)
    return [ctx.rel(overview)] + plots


def slug(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in text)


# ============================================================================= standalone main


def assign_runs(ctx: Context, which: str, dirs) -> None:
    """Put existing one-seed run directories into ``ctx.runs`` under the preset each was trained with.

    A run's preset is the ``"preset"`` its ``config.json`` records (else the preset whose config it
    equals); its config must be the one ``ctx`` would train (``chunk_episodes`` aside). ``OutDirError``
    (one line) otherwise.
    """
    from maritime_jax.training import config as config_mod

    flag = "--expert-run" if which == "expert" else "--ablation-run"
    for d in dirs or ():
        try:
            saved = files.read_json(os.path.join(d, "config.json"), "run config")
            cfg = config_mod.from_dict(saved)
        except ValueError as e:
            raise OutDirError(f"{flag} {d}: not a training run with a valid config.json ({e})") from None
        want = lambda p: ctx.config(p, which).replace(chunk_episodes=cfg.chunk_episodes)  # noqa: E731
        preset = saved.get("preset") if isinstance(saved, dict) else None
        if preset is None:
            preset = next((p for p in ctx.presets if want(p) == cfg), None)
        if preset not in ctx.presets:
            raise OutDirError(f"{flag} {d}: its preset {preset!r} is not one of those reproduced "
                              f"({', '.join(ctx.presets)})")
        diff = [k for k, v in cfg.to_dict().items() if v != want(preset).to_dict()[k]]
        if diff:
            raise OutDirError(f"{flag} {d}: its config differs from preset {preset}'s {which} run in "
                              f"{', '.join(diff)}; reproduce compares the presets as they are")
        if (preset, which) in ctx.runs:
            raise OutDirError(f"{flag}: two runs of preset {preset} given")
        ctx.runs[(preset, which)] = d


def standalone_main(name: str, run: Callable, report: Callable, doc: str, argv=None,
                    needs_ablation: bool = False) -> int:
    """``python -m experiments.<name> --out DIR [--quick] [--preset P]... [--run DIR]... [--overwrite]``."""
    from maritime_jax.training.config import PRESETS

    p = argparse.ArgumentParser(prog=f"python -m experiments.{name}", description=doc.strip().splitlines()[0])
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (must be empty)")
    p.add_argument("--quick", action="store_true", help=QUICK_NOTE)
    p.add_argument("--preset", action="append", choices=list(PRESETS), default=None,
                   help="preset to train and compare (repeatable; default all)")
    p.add_argument("--run", metavar="DIR", action="append", default=[],
                   help="existing expert-seeded training run to evaluate, under the preset its config.json "
                        "records (repeatable; default: train one into DIR/PRESET/train_expert)")
    if needs_ablation:
        p.add_argument("--ablation-run", metavar="DIR", action="append", default=[],
                       help="existing pd_episodes=0 run (repeatable; default: train one into "
                            "DIR/PRESET/train_ablation)")
    p.add_argument("--overwrite", action="store_true", help="replace earlier results in a non-empty DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    from maritime_jax import host
    from maritime_jax.training.runs import RunDirError

    ablation_runs = getattr(args, "ablation_run", [])
    try:
        for flag, rs in (("--run", args.run), ("--ablation-run", ablation_runs)):
            for r in rs:
                if not os.path.isdir(r):
                    raise OutDirError(f"{flag} {r} is not a directory")
        ctx = Context(out_dir=args.out, quick=args.quick, progress=not args.quiet,
                      **({"presets": tuple(dict.fromkeys(args.preset))} if args.preset else {}))
        assign_runs(ctx, "expert", args.run)
        assign_runs(ctx, "ablation", ablation_runs)
        check_out_dir(args.out, args.overwrite, keep=tuple(args.run) + tuple(ablation_runs))
        say(f"== {name} ==")
        t0 = time.perf_counter()
        host.setup_compile_cache()
        result = run(ctx)
        result["wall_s"] = round(time.perf_counter() - t0, 2)
    except (OutDirError, RunDirError) as e:
        print(f"{p.prog}: error: {e}", file=sys.stderr)
        return 2
    files.write_json(ctx.path(f"{name}.json"), {"meta": machine_info(), "timings": ctx.timings, name: result})
    files.write_atomic(ctx.path(f"{name}.md"), report(result) + "\n")
    say(report(result))
    say(f"wrote {ctx.path(name + '.json')} and {ctx.path(name + '.md')}")
    return 0
