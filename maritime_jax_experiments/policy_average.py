"""A preset's sweep with a moving average of its policy: the averaged and the last-iterate actors of the same
training, as two sweep directories for :mod:`maritime_jax_experiments.beyond`.

    python -m maritime_jax_experiments.policy_average --preset surpass --rate 3e-4 --seeds 16 --out DIR

trains ``maritime-jax sweep --preset P --policy-average RATE --select-every 0 --seeds N`` in this process
(one CPU device, final states kept; no policy selection, so the sweep deploys the average) into
``DIR`` (its ``actors.npz``: the averaged policies, what the sweep deploys) and
writes ``DIR_last`` beside it, the same sweep with ``actors.npz`` holding each member's last iterate.
The average never feeds back into training, so the two differ only in the deployed parameters;
``python -m maritime_jax_experiments.beyond --sweep DIR --sweep DIR_last --out E`` compares them.
"""

from __future__ import annotations

import argparse
import os
import shutil

import numpy as np

from maritime_jax import host


def run(preset: str, rate: float, seeds: int, out: str) -> str:
    """Train the sweep into ``out`` and write ``out + "_last"``; returns the latter's path."""
    host.setup_compile_cache()
    from maritime_jax.agents import learner as learner_mod
    from maritime_jax.training import presets
    from maritime_jax.training.sweep import ACTORS_FILE, run_sweep

    cfg = presets.preset_config(preset, policy_average=rate, select_every=0)
    res = run_sweep(cfg, seeds=seeds, out=out, eval_paths=("eight-bottom-first",), keep_states=True,
                    preset=preset, tensorboard=False, progress=True)
    last = out.rstrip(os.sep) + "_last"
    shutil.copytree(out, last)
    policy = learner_mod.make(cfg).policy
    np.savez(os.path.join(last, ACTORS_FILE), **{f"m{i}": np.asarray(policy(s.agent)) for i, s in enumerate(res.states)})
    return last


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m maritime_jax_experiments.policy_average",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", default="surpass")
    p.add_argument("--rate", type=float, default=3e-4)
    p.add_argument("--seeds", type=int, default=16)
    p.add_argument("--out", required=True, metavar="DIR")
    a = p.parse_args(argv)
    print("wrote", a.out, "and", run(a.preset, a.rate, a.seeds, a.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
