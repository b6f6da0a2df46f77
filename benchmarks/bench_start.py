"""The start of a warm run: what loading `--preset P`'s two programs costs, traced or serialised.

    python benchmarks/bench_start.py [--preset fast] [--repeats 2]

Each measurement is a fresh process with the persistent compile cache warm (a first process fills it):

- ``traced``: the usual path, ``make_train`` then ``jax.jit(...).lower(...).compile()`` of ``init`` and
  ``run_blocks`` (what ``maritime-jax train`` does: trace, lower, then read the executable from the
  cache, the cache key being computed from the lowered program);
- ``serialised``: the same two programs saved once with ``jax.export`` (on their flattened leaves),
  then deserialised and called (read from the cache too), with no tracing of the training code.

Both report the seconds from the first import of the project to the end of one call of each program
(one block). Prints a JSON line per process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def _programs(preset: str):
    import jax
    import jax.numpy as jnp

    from maritime_jax.training import config as C
    from maritime_jax.training import presets
    from maritime_jax.training.loop import make_train

    cfg = presets.preset_config(preset)
    hp = C.hyperparams(cfg)
    init, run_blocks, _ = make_train(cfg)
    leaves, tdef = jax.tree_util.tree_flatten(jax.eval_shape(init, jax.random.PRNGKey(cfg.seed), hp))
    hleaves, htdef = jax.tree_util.tree_flatten(hp)

    def init_flat(key, *h):
        return jax.tree_util.tree_leaves(init(key, jax.tree_util.tree_unflatten(htdef, h)))

    def blocks_flat(*args):
        ts = jax.tree_util.tree_unflatten(tdef, args[:len(leaves)])
        h = jax.tree_util.tree_unflatten(htdef, args[len(leaves):-1])
        return jax.tree_util.tree_leaves(run_blocks(ts, h, args[-1]))

    key = jax.random.PRNGKey(cfg.seed)
    return init_flat, blocks_flat, key, hleaves, leaves, jax.ShapeDtypeStruct((), jnp.int32)


def child(mode: str, preset: str, folder: str) -> dict:
    """One fresh process's start (``mode``: traced, serialised or save)."""
    t0 = time.perf_counter()
    from maritime_jax import host

    host.setup_compile_cache()
    import jax
    import jax.numpy as jnp
    from jax import export

    init_flat, blocks_flat, key, hleaves, leaves, nblocks = _programs(preset)
    files = [os.path.join(folder, f) for f in ("init.bin", "blocks.bin")]
    if mode == "save":
        for path, (fn, args) in zip(files, ((init_flat, (key, *hleaves)), (blocks_flat, (*leaves, *hleaves, nblocks)))):
            with open(path, "wb") as f:
                f.write(export.export(jax.jit(fn))(*args).serialize())
        return {"mode": mode}
    if mode == "serialised":
        e_init, e_blocks = (export.deserialize(bytearray(open(p, "rb").read())) for p in files)
        call_init, call_blocks = e_init.call, e_blocks.call
    else:
        call_init = jax.jit(init_flat).lower(key, *hleaves).compile()
        call_blocks = jax.jit(blocks_flat).lower(*leaves, *hleaves, nblocks).compile()
    t1 = time.perf_counter()
    state = jax.block_until_ready(call_init(key, *hleaves))
    jax.block_until_ready(call_blocks(*state, *hleaves, jnp.int32(1)))
    return {"mode": mode, "preset": preset, "start_s": round(time.perf_counter() - t0, 3),
            "programs_ready_s": round(t1 - t0, 3)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="fast")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    p.add_argument("--folder", default=None, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.child, a.preset, a.folder)))
        return 0
    with tempfile.TemporaryDirectory() as folder:
        def run(mode):
            out = subprocess.run([sys.executable, __file__, "--child", mode, "--preset", a.preset, "--folder", folder],
                                 capture_output=True, text=True, check=True)
            return json.loads(out.stdout.strip().splitlines()[-1])

        run("save")
        run("traced"), run("serialised")  # fill the compile cache for both
        for _ in range(a.repeats):
            for mode in ("traced", "serialised"):
                print(json.dumps(run(mode)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
