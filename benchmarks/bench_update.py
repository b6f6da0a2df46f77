"""Why a vmapped sweep cannot be much cheaper per member than one run on a CPU: the update roofline.

Measures, on one core (``taskset``-style affinity to the last core, one process per case):

- the DDPG gradient update (batch 128, Table 1 networks) in a jitted ``lax.scan`` of ``--updates``
  updates: ms per update and per member, unbatched and vmapped over M members, and the FLOPs of one
  update from XLA's cost analysis, hence GFLOP/s;
- the roofline of the update's matmul shapes on that core: a ``(M, 128, 64) x (M, 64, 64)`` forward
  dot, its weight gradient (contraction over the batch) and its input gradient, in GFLOP/s.

A sweep of K members on C cores cannot take less than ``K * FLOPs_per_run / (C * roofline)``; the
JSON states that bound for 16 members on this machine beside the single-run time it is judged against.
Writes ``benchmarks/results/update.json`` and ``update.png``.

Usage: ``python benchmarks/bench_update.py [--members 1 4 8 16] [--updates 200]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

from maritime_jax import files, host

HERE = os.path.dirname(os.path.abspath(__file__))

_WORKER = r"""
import json, os, sys, time
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
import jax, jax.numpy as jnp
from maritime_jax.agents import ddpg
from maritime_jax.tasks.waypoint import TASK as WAYPOINT
from maritime_jax.training import config as C
M, R, kind = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]

def timed(c, *args, repeats=3):
    jax.block_until_ready(c(*args))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter(); jax.block_until_ready(c(*args)); best = min(best, time.perf_counter() - t0)
    return best

if kind == "update":
    cfg = C.TrainConfig(); nets = ddpg.make_networks(cfg, WAYPOINT); hp = C.hyperparams(cfg)
    def loop(st, rows):
        return jax.lax.scan(lambda s, r: (ddpg.update(s, r, cfg, hp, nets)[0], None), st, rows)[0]
    n = max(M, 1)
    st = jax.vmap(lambda k: ddpg.init(k, cfg, hp, nets))(jax.random.split(jax.random.PRNGKey(0), n))
    rows = jax.random.normal(jax.random.PRNGKey(1), (R, n, cfg.batch_size, nets.layout.width))
    if M == 0:
        st, rows, f = jax.tree_util.tree_map(lambda a: a[0], st), rows[:, 0], jax.jit(loop)
    else:
        f = jax.jit(jax.vmap(loop, in_axes=(0, 1)))
    one = jax.jit(lambda s, r: ddpg.update(s, r, cfg, hp, nets)[0])
    s1, r1 = jax.tree_util.tree_map(lambda a: a[0], st) if M else st, rows[0, 0] if M else rows[0]
    ca = one.lower(s1, r1).compile().cost_analysis()
    flops = float((ca[0] if isinstance(ca, list) else ca)["flops"])
    t = timed(f.lower(st, rows).compile(), st, rows)
    print(json.dumps({"kind": "update", "members": M, "vmapped": M > 0, "ms_per_member_update": 1e3 * t / R / n,
                      "flops_per_update": flops, "gflops": flops * R * n / t / 1e9}))
else:
    n = max(M, 1)
    a = jnp.ones((n, 128, 64)); w = jnp.ones((n, 64, 64)) * 1e-3; g = jnp.ones((n, 128, 64))
    ops = {"forward": (lambda a, w: jnp.einsum("mbi,mij->mbj", a, w), (a, w)),
           "weight_grad": (lambda a, g: jnp.einsum("mbi,mbj->mij", a, g), (a, g)),
           "input_grad": (lambda g, w: jnp.einsum("mbj,mij->mbi", g, w), (g, w))}
    fl = 2 * n * 128 * 64 * 64
    reps = max(1, int(2e9 / fl))
    out = {}
    for name, (op, args) in ops.items():
        def body(*xs, op=op):
            return jax.lax.fori_loop(0, reps, lambda i, c: c + op(xs[0] + c * 0, *xs[1:]).reshape(-1)[:1],
                                     jnp.zeros((1,)))
        out[name] = fl * reps / timed(jax.jit(body).lower(*args).compile(), *args) / 1e9
    print(json.dumps({"kind": "dot", "members": M, "gflops": out}))
"""


def run_worker(source: str, *args) -> dict:
    """Run ``python -c source args...`` from the repository root; its last stdout line, parsed (and printed)."""
    p = subprocess.run([sys.executable, "-c", source, *map(str, args)], capture_output=True, text=True,
                       cwd=os.path.dirname(HERE))
    if p.returncode != 0:
        raise SystemExit(p.stderr[-2000:])
    row = json.loads(p.stdout.strip().splitlines()[-1])
    print(json.dumps(row), flush=True)
    return row


def run(members, updates):
    return [run_worker(_WORKER, m, updates, kind) for kind in ("update", "dot") for m in members]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, nargs="+", default=[0, 1, 4, 8, 16],
                    help="0 = the unbatched update; M >= 1 = vmapped over M members")
    ap.add_argument("--updates", type=int, default=200)
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    args = ap.parse_args(argv)
    rows = run(args.members, args.updates)
    upd = [r for r in rows if r["kind"] == "update"]
    dots = [r for r in rows if r["kind"] == "dot"]
    flops = upd[0]["flops_per_update"]
    best_dot = max(max(r["gflops"].values()) for r in dots)
    mean_dot = max(sum(r["gflops"].values()) / 3 for r in dots)
    result = {"rows": rows, "load_average": host.load_average(), "host": host.machine_info(),
              "flops_per_update": flops,
              "note": "a 16-member sweep of the paper protocol (~48.9k updates per member) on C cores needs at "
                      "least 16 * 48.9e3 * flops_per_update / (C * roofline) seconds of updates",
              "sweep16_update_floor_s_2cores_at_mean_dot_roofline": 16 * 48.9e3 * flops / (2 * mean_dot * 1e9),
              "sweep16_update_floor_s_2cores_at_best_dot_roofline": 16 * 48.9e3 * flops / (2 * best_dot * 1e9)}
    os.makedirs(args.out, exist_ok=True)
    files.write_json(os.path.join(args.out, "update.json"), result)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    xs = [max(r["members"], 1) for r in upd]
    ax.plot(xs, [r["gflops"] for r in upd], "o-", label="DDPG update (per core)")
    for name in ("forward", "weight_grad", "input_grad"):
        ax.plot([max(r["members"], 1) for r in dots], [r["gflops"][name] for r in dots], "--", label=f"dot {name}")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("members vmapped (1 = unbatched point included)")
    ax.set_ylabel("GFLOP/s on one core")
    ax.set_title("Update throughput vs the matmul roofline")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "update.png"), dpi=120)
    print(json.dumps({k: v for k, v in result.items() if k != "rows"}, indent=2))


if __name__ == "__main__":
    main()
