"""Replay-buffer micro-benchmark: ``brax.training.replay_buffers.UniformSamplingQueue`` vs ours.

Measures the time per operation inside one jitted ``lax.scan`` (the way a training loop uses a buffer):
insert 1 row, insert 16 rows, sample 128 rows; buffer half full vs full; plain ``jit`` vs the same loop
over ``vmap``-ed buffers (16 members, as in a seed sweep). Rows are 11 float32 (our transition width),
capacity 1e6 rows by default (the paper's). The buffer state is donated, so neither buffer pays a copy
on entry; each timing starts from a fresh state at the stated fill. The per-op time is the slope
between a short and a long loop, so per-call costs (dispatch, page traffic) cancel out.

The question it answers: brax's ``insert`` keeps the data as a queue. Once the queue is full,
``roll = min(0, capacity - position - n)`` is non-zero on *every* insert, and ``jnp.roll`` copies the whole
``(capacity, width)`` array; under ``vmap`` the ``lax.cond`` around the roll has a batched predicate and
becomes a ``select``, so the roll (and a select over the whole array) runs on every insert even while
the buffers are not full. Our ring buffer writes ``n`` rows in place whatever the fill.

Usage: ``python benchmarks/bench_buffer.py [--capacity N] [--members M] [--target-s S] [--quick]``.
Writes ``benchmarks/results/buffer.json`` and prints a table.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from maritime_jax import files, host  # noqa: E402
from maritime_jax.agents import buffer as ours  # noqa: E402

with contextlib.redirect_stdout(io.StringIO()):  # brax's import prints "Failed to import warp"
    from brax.training import replay_buffers  # noqa: E402

WIDTH = 11
SAMPLE = 128


def brax_buffer(capacity):
    return replay_buffers.UniformSamplingQueue(max_replay_size=capacity,
                                               dummy_data_sample=jnp.zeros(WIDTH, jnp.float32),
                                               sample_batch_size=SAMPLE)


def make_state(impl, capacity, fill, members):
    """A buffer state holding ``fill`` rows (data zeros: the timing does not depend on the values)."""
    def one(key):
        if impl == "brax":
            s = brax_buffer(capacity).init(key)
            return s.replace(insert_position=jnp.asarray(fill, jnp.int32))
        s = ours.init(capacity, WIDTH)
        return s.replace(position=jnp.asarray(fill % capacity, jnp.int32), size=jnp.asarray(fill, jnp.int32))

    keys = jax.random.split(jax.random.PRNGKey(0), members or 1)
    if members:
        return jax.jit(jax.vmap(one))(keys)
    return jax.jit(one)(keys[0])


def make_loop(impl, op, capacity, members, length):
    """A jitted scan of ``length`` operations; returns ``f(state, key) -> (state, checksum)``."""
    bb = brax_buffer(capacity) if impl == "brax" else None
    n_rows = {"insert1": 1, "insert16": 16}.get(op, 0)

    def insert(state, rows):
        return bb.insert_internal(state, rows) if impl == "brax" else ours.insert(state, rows)

    def sample(state, key):
        if impl == "brax":
            return bb.sample_internal(state)
        return state, ours.sample(state, key, SAMPLE)

    batch = (lambda f: jax.vmap(f)) if members else (lambda f: f)

    def body(carry, t):
        state, acc, key = carry
        key, k = jax.random.split(key)
        if n_rows:
            shape = ((members,) if members else ()) + (n_rows, WIDTH)
            rows = jnp.full(shape, 1.0, jnp.float32) * t.astype(jnp.float32)  # new rows every step
            state = batch(insert)(state, rows)
        else:
            ks = jax.random.split(k, members) if members else k
            state, b = batch(sample)(state, ks)
            acc = acc + jnp.sum(b)
        return (state, acc, key), None

    def run(state, key):
        (state, acc, _), _ = jax.lax.scan(body, (state, jnp.zeros(()), key), jnp.arange(length))
        return state, acc

    return jax.jit(run, donate_argnums=0)


def time_case(impl, op, fill_name, members, capacity, target_s, repeats, max_len):
    fill = capacity if fill_name == "full" else capacity // 2
    key = jax.random.PRNGKey(1)
    n_rows = {"insert1": 1, "insert16": 16}.get(op, 0)
    if n_rows and fill < capacity:  # a "half" buffer must stay not full for the whole loop
        max_len = min(max_len, (capacity - fill) // n_rows - 1)

    def measure(length, reps):
        f = make_loop(impl, op, capacity, members, length)
        compiled = f.lower(make_state(impl, capacity, fill, members), key).compile()
        best = float("inf")
        for _ in range(reps):
            state = jax.block_until_ready(make_state(impl, capacity, fill, members))
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(state, key))
            best = min(best, time.perf_counter() - t0)
            del state
        return best

    # A call costs ``fixed + length * per_op`` (the fixed part: dispatch, and for 700 MB vmapped states
    # ~0.1 s of memory traffic per call). Grow the loop until the per-op part dominates, then take the
    # slope between a short and a long loop (best of ``repeats`` each), so ``fixed`` cancels.
    t_short = measure(4, repeats)
    length = 4
    while length < max_len:
        length = int(min(max_len, length * 4))
        t_long = measure(length, 1)
        if t_long >= 2 * t_short + target_s:
            break
    short = max(4, length // 10)
    t_short = measure(short, repeats)
    t_long = measure(length, repeats if t_long < 5 else 1)
    per_op = max(t_long - t_short, 0.0) / (length - short)
    fixed = t_short - short * per_op
    return {"impl": impl, "op": op, "fill": fill_name, "mode": f"vmap{members}" if members else "jit",
            "capacity": capacity, "width": WIDTH, "iterations": [short, length],
            "best_total_s": [round(t_short, 6), round(t_long, 6)],
            "per_op_us": round(per_op * 1e6, 3), "fixed_per_call_ms": round(fixed * 1e3, 2)}


def brax_roll_check(capacity=8):
    """Semantics behind the numbers: a full brax queue shifts its whole array on insert; ours doesn't."""
    bb = replay_buffers.UniformSamplingQueue(max_replay_size=capacity, dummy_data_sample=jnp.zeros(1),
                                             sample_batch_size=2)
    s = bb.init(jax.random.PRNGKey(0))
    s = bb.insert_internal(s, jnp.arange(capacity, dtype=jnp.float32)[:, None])
    s2 = bb.insert_internal(s, jnp.array([[100.0]]))
    o = ours.insert(ours.init(capacity, 1), jnp.arange(capacity, dtype=jnp.float32)[:, None])
    o2 = ours.insert(o, jnp.array([[100.0]]))
    return {"brax_full_insert_moves_rows": int(np.sum(np.asarray(s2.data) != np.asarray(s.data))),
            "ours_full_insert_moves_rows": int(np.sum(np.asarray(o2.data) != np.asarray(o.data))),
            "capacity": capacity}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--capacity", type=int, default=1_000_000)
    p.add_argument("--members", type=int, default=16)
    p.add_argument("--target-s", type=float, default=0.4, help="approximate seconds per timed loop")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--max-len", type=int, default=200_000, help="most operations per timed loop")
    p.add_argument("--ops", default="insert1,insert16,sample128", help="comma-separated subset of the ops")
    p.add_argument("--quick", action="store_true", help="small smoke run (capacity 1e4, 1 repeat)")
    p.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "buffer.json"))
    args = p.parse_args(argv)
    if args.quick:
        args.capacity, args.target_s, args.repeats, args.max_len = 10_000, 0.05, 1, 5000

    load_before = host.load_average()
    t0 = time.perf_counter()
    records = []
    for mode in (None, args.members):
        for fill in ("half", "full"):
            for op in args.ops.split(","):
                for impl in ("brax", "ours"):
                    r = time_case(impl, op, fill, mode, args.capacity, args.target_s, args.repeats, args.max_len)
                    records.append(r)
                    print(f"  {r['mode']:>6} {fill:>4} {op:>9} {impl:>4}: {r['per_op_us']:12.2f} us/op "
                          f"(loops of {r['iterations']} ops; fixed {r['fixed_per_call_ms']} ms/call)", flush=True)

    def get(impl, op, fill, mode):
        return next((r["per_op_us"] for r in records if (r["impl"], r["op"], r["fill"], r["mode"]) == (impl, op, fill, mode)),
                    float("nan"))

    vm = f"vmap{args.members}"
    findings = {
        # > 1 by a lot: a full brax queue copies the whole array (roll) on every insert under plain jit.
        "brax_insert1_full_over_half_jit": get("brax", "insert1", "full", "jit") / get("brax", "insert1", "half", "jit"),
        # ~1 (both slow): under vmap the cond is a select, so the roll runs while not full as well.
        "brax_insert1_half_vmap_over_full_vmap": get("brax", "insert1", "half", vm) / get("brax", "insert1", "full", vm),
        "brax_insert1_half_vmap_over_half_jit_per_member":
            get("brax", "insert1", "half", vm) / args.members / get("brax", "insert1", "half", "jit"),
        "brax_over_ours_insert1_full_jit": get("brax", "insert1", "full", "jit") / get("ours", "insert1", "full", "jit"),
        "brax_over_ours_insert16_half_vmap": get("brax", "insert16", "half", vm) / get("ours", "insert16", "half", vm),
        "brax_over_ours_sample128_full_jit": get("brax", "sample128", "full", "jit") / get("ours", "sample128", "full", "jit"),
    }
    findings = {k: round(v, 2) for k, v in findings.items() if np.isfinite(v)}
    result = {
        "records": records, "findings": findings, "roll_check": brax_roll_check(),
        "wall_s": round(time.perf_counter() - t0, 1), "loadavg_before": load_before,
        "loadavg_after": host.load_average(), "host": host.machine_info(), "args": vars(args),
    }
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    files.write_json(args.out, result)

    print()
    print(f"per-operation time (us), capacity {args.capacity} x {WIDTH} float32, load avg "
          f"{load_before[0]:.2f} -> {host.load_average()[0]:.2f}")
    print(f"{'mode':>7} {'fill':>5} {'op':>10} {'brax':>12} {'ours':>12} {'brax/ours':>10}")
    for mode in ("jit", vm):
        for fill in ("half", "full"):
            for op in args.ops.split(","):
                b, o = get("brax", op, fill, mode), get("ours", op, fill, mode)
                print(f"{mode:>7} {fill:>5} {op:>10} {b:12.2f} {o:12.2f} {b / o:10.1f}")
    print("findings:", json.dumps(findings))
    print("roll check:", json.dumps(result["roll_check"]))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
