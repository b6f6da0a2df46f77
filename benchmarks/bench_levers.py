"""The obvious levers on the per-update cost, each against the same baseline, on one core.

The update is 70-80 % of a paper-protocol run (``bench_loop.py``), so each lever is measured on a
jitted ``lax.scan`` of ``--updates`` DDPG updates (our default config, batch 128, sampled from a
100k-row buffer) in its own process pinned to the last core, best of 3:

- ``baseline``: ``maritime_jax.agents.ddpg.update`` as the training loop runs it;
- ``unroll2`` / ``unroll4``: the same scan with ``unroll=2`` / ``4``;
- ``precision_highest`` / ``precision_bf16``: ``jax.default_matmul_precision("highest")`` /
  ``("bfloat16")`` around the trace;
- ``fused``: critic and actor gradients in one ``value_and_grad`` over both parameter vectors (the
  actor's loss through a stop-gradient copy of the pre-update critic), one pass instead of two; a
  different algorithm (the actor ascends the old critic), so only its speed is measured here;
- ``soa``: the buffer as six separate arrays (one per transition field) gathered field by field,
  against the baseline's one row-major ``(N, width)`` array gathered once and sliced.

Writes ``benchmarks/results/levers.json``. Usage: ``python benchmarks/bench_levers.py [--updates 2000]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics

from bench_update import run_worker
from maritime_jax import files, host

HERE = os.path.dirname(os.path.abspath(__file__))
VARIANTS = ("baseline", "unroll2", "unroll4", "precision_highest", "precision_bf16", "fused", "soa")

_WORKER = r"""
import contextlib, json, os, sys, time
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
import jax, jax.numpy as jnp
from maritime_jax.agents import ddpg, shared
from maritime_jax.tasks.waypoint import TASK
from maritime_jax.training import config as C
variant, R = sys.argv[1], int(sys.argv[2])
cfg = C.TrainConfig(); nets = ddpg.make_networks(cfg, TASK); hp = C.hyperparams(cfg)
N, B, W = 100_000, cfg.batch_size, nets.layout.width
data = jax.random.normal(jax.random.PRNGKey(1), (N, W))

def fused(state, rows):
    obs, act, rew, term, next_obs, expert_act = nets.layout.unpack(rows)
    actor_tx, critic_tx = shared.optimisers(cfg, hp)
    next_q = nets.critic(state.target_critic, next_obs, nets.actor(state.target_actor, next_obs))
    target = jax.lax.stop_gradient(rew + hp.gamma * (1.0 - term) * next_q)
    def loss(p):
        a, c = p
        c_loss = shared.td_loss(nets.critic(c, obs, act) - target, cfg.critic_loss)
        pi = nets.actor(a, obs)
        a_loss = -jnp.mean(nets.critic(jax.lax.stop_gradient(c), obs, pi)) + shared.bc_weight(hp) * shared.cloning_error(pi, expert_act)
        return c_loss + a_loss, (c_loss, a_loss)
    ga, gc = jax.value_and_grad(loss, has_aux=True)((state.actor, state.critic))[1]
    critic, critic_opt = shared.adam_step(critic_tx, gc, state.critic_opt, state.critic)
    actor, actor_opt = shared.adam_step(actor_tx, ga, state.actor_opt, state.actor)
    return state.replace(actor=actor, critic=critic, target_actor=shared.polyak(state.target_actor, actor, hp.tau),
                         target_critic=shared.polyak(state.target_critic, critic, hp.tau), actor_opt=actor_opt,
                         critic_opt=critic_opt, updates=state.updates + 1), {}

step = fused if variant == "fused" else (lambda s, r: ddpg.update(s, r, cfg, hp, nets))
if variant == "soa":
    store = tuple(f.reshape(N, -1) for f in nets.layout.unpack(data))
    gather = lambda st, idx: jnp.concatenate([f[idx] for f in st], axis=-1)
else:
    store, gather = data, (lambda st, idx: st[idx])
unroll = {"unroll2": 2, "unroll4": 4}.get(variant, 1)

def run(state, store, key):
    def body(s, k):
        return step(s, gather(store, jax.random.randint(k, (B,), 0, N)))[0], None
    return jax.lax.scan(body, state, jax.random.split(key, R), unroll=unroll)[0]

prec = {"precision_highest": "highest", "precision_bf16": "bfloat16"}.get(variant)
ctx = jax.default_matmul_precision(prec) if prec else contextlib.nullcontext()
state = ddpg.init(jax.random.PRNGKey(0), cfg, hp, nets)
key = jax.random.PRNGKey(2)
with ctx:
    t0 = time.perf_counter(); f = jax.jit(run).lower(state, store, key).compile(); compile_s = time.perf_counter() - t0
jax.block_until_ready(f(state, store, key))
best = float("inf")
for _ in range(3):
    t0 = time.perf_counter(); jax.block_until_ready(f(state, store, key)); best = min(best, time.perf_counter() - t0)
print(json.dumps({"variant": variant, "ms_per_update": 1e3 * best / R, "compile_s": compile_s}))
"""


def run(variants, updates: int) -> list[dict]:
    return [run_worker(_WORKER, v, updates) for v in variants]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    ap.add_argument("--updates", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=2, help="passes over the variants (interleaved, for drift)")
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    args = ap.parse_args(argv)
    load0 = host.load_average()
    rows = [r for _ in range(args.rounds) for r in run(args.variants, args.updates)]
    ms = {v: [r["ms_per_update"] for r in rows if r["variant"] == v] for v in args.variants}
    base = statistics.fmean(ms["baseline"]) if "baseline" in ms else None
    summary = {v: {"ms_per_update": t, "relative_to_baseline_mean": statistics.fmean(t) / base if base else None}
               for v, t in ms.items()}
    result = {"rows": rows, "summary": summary, "updates": args.updates, "load_average": [load0, host.load_average()],
              "host": host.machine_info()}
    os.makedirs(args.out, exist_ok=True)
    files.write_json(os.path.join(args.out, "levers.json"), result)
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
