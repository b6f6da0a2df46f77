"""Can one run's updates use both cores? The DDPG update split over two CPU devices, against one device.

A run's updates are sequential, so the only way to put a second core on them is data parallelism:
each of two devices takes half the batch, computes its gradients, and the two average them
(``lax.pmean``, an all-reduce) before the identical optimiser steps. Measured on a jitted
``lax.scan`` of ``--updates`` DDPG updates (our default config, batches gathered from a 100k-row
buffer), in a process with two CPU devices (one per core), best of 3 calls:

- ``one_device_b128``: ``maritime_jax.agents.ddpg.update``, batch 128, on one device (the training loop);
- ``one_device_b64``: the same with batch 64 (what each device computes below, without the all-reduce);
- ``two_devices_b64x2``: ``shard_map`` over the two devices, 64 rows each, the gradients of the critic
  and of the actor averaged over the devices before each optimiser step (the worker replaces
  ``shared.adam_step`` with one that averages first; the training code has no such step).

Writes ``benchmarks/results/data_parallel.json``. Usage: ``python benchmarks/bench_data_parallel.py
[--updates 2000] [--rounds 3]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics

from bench_update import run_worker
from maritime_jax import files, host

HERE = os.path.dirname(os.path.abspath(__file__))
VARIANTS = ("one_device_b128", "one_device_b64", "two_devices_b64x2")

_WORKER = r"""
import json, os, sys, time
os.environ["XLA_FLAGS"] = ("--xla_force_host_platform_device_count=2 "
                           "--xla_disable_hlo_passes=cpu-parallel-task-assigner")
import jax, jax.numpy as jnp
from jax.sharding import Mesh, PartitionSpec as P
from maritime_jax.agents import ddpg, shared
from maritime_jax.tasks.waypoint import TASK
from maritime_jax.training import config as C
variant, R = sys.argv[1], int(sys.argv[2])
cfg = C.TrainConfig(); nets = ddpg.make_networks(cfg, TASK); hp = C.hyperparams(cfg)
N, W = 100_000, nets.layout.width
B = 128 if variant == "one_device_b128" else 64
parallel = variant == "two_devices_b64x2"
if parallel:
    _adam = shared.adam_step
    shared.adam_step = lambda tx, g, o, p: _adam(tx, jax.lax.pmean(g, "dp"), o, p)

def run(state, store, key):
    if parallel:
        key = jax.random.fold_in(key, jax.lax.axis_index("dp"))
    def body(s, k):
        return ddpg.update(s, store[jax.random.randint(k, (B,), 0, N)], cfg, hp, nets)[0], None
    return jax.lax.scan(body, state, jax.random.split(key, R))[0]

if parallel:
    mesh = Mesh(jax.devices()[:2], ("dp",))
    fn = jax.jit(jax.shard_map(run, mesh=mesh, in_specs=(P(), P(), P()), out_specs=P(), check_vma=False))
else:
    fn = jax.jit(run)
state = ddpg.init(jax.random.PRNGKey(0), cfg, hp, nets)
data, key = jax.random.normal(jax.random.PRNGKey(1), (N, W)), jax.random.PRNGKey(2)
t0 = time.perf_counter(); f = fn.lower(state, data, key).compile(); compile_s = time.perf_counter() - t0
jax.block_until_ready(f(state, data, key))
best = float("inf")
for _ in range(3):
    t0 = time.perf_counter(); jax.block_until_ready(f(state, data, key)); best = min(best, time.perf_counter() - t0)
print(json.dumps({"variant": variant, "ms_per_update": 1e3 * best / R, "compile_s": compile_s}))
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=3, help="passes over the variants (interleaved, for drift)")
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    args = ap.parse_args(argv)
    load0 = host.load_average()
    rows = [run_worker(_WORKER, v, args.updates) for _ in range(args.rounds) for v in VARIANTS]
    ms = {v: [r["ms_per_update"] for r in rows if r["variant"] == v] for v in VARIANTS}
    base = statistics.fmean(ms["one_device_b128"])
    summary = {v: {"ms_per_update": t, "relative_to_one_device_b128": statistics.fmean(t) / base}
               for v, t in ms.items()}
    result = {"rows": rows, "summary": summary, "updates": args.updates,
              "load_average": [load0, host.load_average()], "host": host.machine_info()}
    os.makedirs(args.out, exist_ok=True)
    files.write_json(os.path.join(args.out, "data_parallel.json"), result)
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
