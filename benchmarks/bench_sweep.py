"""Sweep scaling: wall time and members per second vs members, against the single-run baseline.

Runs ``maritime-jax bench sweep --members K ... --json`` for each device count (one process each: the
CPU device count is fixed when JAX starts) and ``maritime-jax bench train --json`` with the same
episodes on 1 and 2 cores as the single-seed baseline. Writes ``benchmarks/results/sweep.json`` and
``benchmarks/results/sweep.png`` (run and wall time vs members; the lines ``K x best single run`` and
``4 x best single run``, the issue's target for 16 seeds).

Usage: ``python benchmarks/bench_sweep.py [--episodes N] [--members 1 2 4 8 16] [--devices 1 2] [--quick]``
Default 500 episodes (200 expert): the scaling, not the full protocol, which ``maritime-jax sweep``
itself measures (see the README). ``--quick``: 200 episodes, members 1 4 16.

``--profile`` instead answers "what dominates under vmap": on one core (each case in its own
process), CPU milliseconds per member and block, from the state after 300 blocks (``--profile-from``),
for the single run
and for M members vmapped on one device, with the default config, with ``episode_end_update=false``
(a fixed one update per block, so no member waits for another's extra update) and with no updates at
all (environment only). Writes ``benchmarks/results/sweep_profile.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bench_train import run_cli  # noqa: E402
from maritime_jax import files  # noqa: E402


_PROFILE = r"""
import json, os, sys, time
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
import numpy as np, jax, jax.numpy as jnp
from maritime_jax.training.config import TrainConfig
sys.path.insert(0, "benchmarks")
from warm_state import warm_state
M, blocks, over, warm = int(sys.argv[1]), int(sys.argv[2]), json.loads(sys.argv[3]), int(sys.argv[4])
cfg = TrainConfig(**over)
f, ts, hp, n = warm_state(cfg, M, warm)
u0 = int(np.sum(ts.agent.updates))
c0, t0 = time.process_time(), time.perf_counter()
ts = jax.block_until_ready(f(ts, hp, jnp.int32(blocks)))
c, t = time.process_time() - c0, time.perf_counter() - t0
print(json.dumps({"members": n, "vmapped": M > 0, "overrides": over, "blocks": blocks, "from_block": warm,
                  "episodes_done_mean": float(np.mean(ts.completed)),
                  "cpu_ms_per_member_block": round(1e3 * c / blocks / n, 4),
                  "wall_ms_per_block": round(1e3 * t / blocks, 4),
                  "updates_per_member_block": round((int(np.sum(ts.agent.updates)) - u0) / blocks / n, 4),
                  "load_average": os.getloadavg()}))
"""


def profile(members=(8,), blocks=1000, warm=300, out_dir=os.path.join(HERE, "results")) -> dict:
    import subprocess

    cases = {"default": {}, "episode_end_update=false": {"episode_end_update": False},
             "environment only": {"episode_end_update": False, "update_every": 10**6}}
    rows = []
    for label, over in cases.items():
        for m in (0, *members):
            p = subprocess.run([sys.executable, "-c", _PROFILE, str(m), str(blocks), json.dumps(over), str(warm)],
                               capture_output=True, text=True, cwd=os.path.dirname(HERE))
            if p.returncode != 0:
                raise SystemExit(p.stderr[-2000:])
            r = json.loads(p.stdout.strip().splitlines()[-1]) | {"case": label}
            rows.append(r)
            print(f"{label:>26}: {'single run' if m == 0 else f'{m} vmapped':>10}: "
                  f"{r['cpu_ms_per_member_block']:.3f} CPU ms per member-block, "
                  f"{r['updates_per_member_block']:.3f} updates per member-block, load {r['load_average'][0]:.2f}",
                  flush=True)
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "sweep_profile.json" if warm == 300 else f"sweep_profile_from{warm}.json")
    files.write_json(path, {"rows": rows})
    print(f"wrote {path}")
    return {"rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--members", type=int, nargs="+", default=None, help="default 1 2 4 8 16 (--profile: 8)")
    ap.add_argument("--devices", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out-dir", default=os.path.join(HERE, "results"))
    ap.add_argument("--profile", action="store_true", help="CPU cost per member-block breakdown (see above)")
    ap.add_argument("--profile-from", type=int, default=300, metavar="BLOCKS",
                    help="--profile: measure from the state after this many blocks (default 300: expert phase; "
                         "25000 is in the learner phase)")
    a = ap.parse_args(argv)
    if a.profile:
        profile(members=tuple(m for m in (a.members or [8]) if m > 1), warm=a.profile_from, out_dir=a.out_dir)
        return 0
    a.members = a.members or [1, 2, 4, 8, 16]
    if a.quick:
        a.episodes, a.members = 200, [1, 4, 16]
    os.makedirs(a.out_dir, exist_ok=True)
    ep = ["--episodes", str(a.episodes)]
    single = {}
    for t in (1, 2):
        r = run_cli(["bench", "train", "--json", "--threads", str(t), *ep], cores=t)
        single[t] = r
        print(f"single run, {t} core(s): wall {r['wall_s']:.1f} s, run {r['run_s']:.1f} s, load {r['load_average']}",
              flush=True)
    sweeps = {}
    for d in a.devices:
        args = ["bench", "sweep", "--json", "--devices", str(d), *ep]
        for k in a.members:
            args += ["--members", str(k)]
        r = run_cli(args)
        sweeps[d] = r
        for row in r["runs"]:
            print(f"{d} device(s), {row['members']:>2} members: wall {row['wall_s']:.1f} s, run {row['run_s']:.1f} s,"
                  f" {row['members_per_s']:.4f} members/s, load {row['load_average_end']}", flush=True)
    best = min(single.values(), key=lambda r: r["wall_s"])
    best_run = min(single.values(), key=lambda r: r["run_s"])
    summary = {"episodes": a.episodes, "single": {str(k): v for k, v in single.items()},
               "sweeps": {str(k): v for k, v in sweeps.items()},
               "best_single_wall_s": best["wall_s"], "best_single_run_s": best_run["run_s"]}
    for d, r in sweeps.items():
        for row in r["runs"]:
            row["wall_over_best_single"] = round(row["wall_s"] / best["wall_s"], 3)
            row["run_over_best_single"] = round(row["run_s"] / best_run["run_s"], 3)
    path = os.path.join(a.out_dir, "sweep.json")
    files.write_json(path, summary)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ks = sorted({row["members"] for r in sweeps.values() for row in r["runs"]})
    for ax, key, base in ((axes[0], "wall_s", best["wall_s"]), (axes[1], "run_s", best_run["run_s"])):
        for d, r in sweeps.items():
            ax.plot([row["members"] for row in r["runs"]], [row[key] for row in r["runs"]], "o-",
                    label=f"sweep, {d} device(s)")
        ax.plot(ks, [k * base for k in ks], "k--", lw=1, label="K x best single run")
        ax.axhline(4 * base, color="tab:red", lw=1, ls=":", label="4 x best single run")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("members (seeds)")
        ax.set_ylabel(f"{key.replace('_s', '')} time (s)")
        ax.legend(fontsize=8)
    axes[0].set_title("wall time incl. compile")
    axes[1].set_title("run time (excl. compile)")
    fig.suptitle(f"sweep scaling, {a.episodes} episodes per member", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(a.out_dir, "sweep.png"), dpi=120)
    print(f"wrote {path} and sweep.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
