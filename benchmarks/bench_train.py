"""Single-run training throughput: ``maritime-jax bench train`` on 1 and 2 cores.

Each configuration runs in its own process (the core count is fixed when JAX starts), by default the
paper protocol (5000 episodes, 2000 expert). Writes ``benchmarks/results/train.json`` (one object per
thread count, as printed by ``maritime-jax bench train --json``) and ``benchmarks/results/train.png``.

Usage: ``python benchmarks/bench_train.py [--episodes N] [--threads 1 2] [--out-dir DIR]``
(``--episodes`` without ``--pd-episodes`` keeps the paper's 40 % expert share). Timings on a shared
machine are only comparable at low load: the load average is recorded with each result.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def run_cli(args: list[str], cores: int | None = None) -> dict:
    """``python -m maritime_jax.cli ARGS`` in a fresh process; its last stdout line parsed as JSON.

    ``cores``: pin the process to that many cores before it starts (like ``taskset``), so the limit
    holds whatever the CLI does with ``--threads``.
    """
    def pin():
        if cores is not None and hasattr(os, "sched_setaffinity"):
            os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[:cores]))

    out = subprocess.run([sys.executable, "-m", "maritime_jax.cli", *args], cwd=ROOT, capture_output=True,
                         text=True, check=False, preexec_fn=pin)
    if out.returncode != 0:
        raise SystemExit(f"maritime-jax {' '.join(args)} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=None, help="default: the paper's 5000")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out-dir", default=os.path.join(HERE, "results"))
    a = ap.parse_args(argv)
    os.makedirs(a.out_dir, exist_ok=True)
    results = []
    for t in a.threads:
        extra = ["--episodes", str(a.episodes)] if a.episodes else []
        r = run_cli(["bench", "train", "--json", "--threads", str(t), *extra], cores=t)
        print(f"threads={t}: wall {r['wall_s']:.1f} s (compile {r['compile_s']:.1f} s), "
              f"{r['env_steps_per_s']:.0f} env steps/s, {r['updates_per_s']:.0f} updates/s, load {r['load_average']}",
              flush=True)
        results.append(r)
    path = os.path.join(a.out_dir, "train.json")
    from maritime_jax import files

    files.write_json(path, {"runs": results})

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.6))
    labels = [f"{r['threads']} core(s)" for r in results]
    for ax, key, title in zip(axes, ("wall_s", "env_steps_per_s", "updates_per_s"),
                              ("wall time (s)", "env steps / s", "gradient updates / s")):
        ax.bar(labels, [r[key] for r in results], color="tab:blue")
        ax.set_title(title)
    fig.suptitle(f"one training run, {results[0]['episodes']} episodes (load {results[-1]['load_average']})",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(a.out_dir, "train.png"), dpi=120)
    print(f"wrote {path} and train.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
