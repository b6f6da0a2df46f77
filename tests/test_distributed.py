"""A sweep over 2 processes with ``jax.distributed`` (gloo on 127.0.0.1) writes what one process writes.

Three ``maritime-jax sweep`` subprocesses run at once: processes 0 and 1 of a 2-process
``jax.distributed`` job (``JAX_COORDINATOR_ADDRESS=127.0.0.1:PORT --num-processes 2 --process-id i``,
one CPU device each; CPU collectives over gloo, selected in ``host.initialize_distributed``),
and a single process with 2 CPU devices. Both shard the 4 members over 2 devices, 2 per device, so
each device runs the same program on the same members and the outputs must be identical: every
byte of ``metrics.csv`` and ``summary.csv``, every array of ``actors.npz``, and every member's
results in ``summary.json`` (what differs there is only timing, load and ``process_count``). Only
process 0 writes: process 1's ``--out`` must stay absent.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import numpy as np

TINY = ["--episodes", "6", "--pd-episodes", "3", "--buffer-size", "2000", "--batch-size", "32",
        "--actor-hidden", "16,16", "--seeds", "2", "--set", "expert_noise_std=0.3,0.0", "--eval-path", "none",
        "--no-compact", "--quiet"]
TIMEOUT_S = 240


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(out, extra, **env):
    env = dict(os.environ, JAX_PLATFORMS="cpu", **env)
    env.pop("XLA_FLAGS", None)
    return subprocess.Popen([sys.executable, "-m", "maritime_jax", "sweep", "--out", str(out), *TINY, *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(procs):
    """Wait for every process (killing all on a timeout); their (returncode, stderr)."""
    deadline = time.monotonic() + TIMEOUT_S
    results = []
    try:
        for p in procs:
            _, err = p.communicate(timeout=max(1.0, deadline - time.monotonic()))
            results.append((p.returncode, err))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    return results


def test_two_process_sweep_equals_single_process(tmp_path):
    t0 = time.perf_counter()
    coord = {"JAX_COORDINATOR_ADDRESS": f"127.0.0.1:{free_port()}"}
    procs = [start(tmp_path / f"dist{i}", ["--num-processes", "2", "--process-id", str(i), "--devices", "1"],
                   **coord) for i in range(2)]
    procs.append(start(tmp_path / "single", ["--devices", "2"]))
    for rc, err in finish(procs):
        assert rc == 0, err[-3000:]
    wall = time.perf_counter() - t0

    dist, single = tmp_path / "dist0", tmp_path / "single"
    assert not (tmp_path / "dist1").exists()  # only process 0 writes
    for name in ("metrics.csv", "summary.csv", "config.json"):
        assert (dist / name).read_bytes() == (single / name).read_bytes(), name
    with np.load(dist / "actors.npz") as a, np.load(single / "actors.npz") as b:
        assert sorted(a.files) == sorted(b.files) == ["m0", "m1", "m2", "m3"]
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    sd, ss = (json.loads((d / "summary.json").read_text()) for d in (dist, single))
    assert sd["process_count"] == 2 and ss["process_count"] == 1
    assert sd["device_count"] == ss["device_count"] == 2
    assert sd["member_results"] == ss["member_results"] and sd["by_value"] == ss["by_value"]
    assert [g["padded_members"] for g in sd["groups"]] == [g["padded_members"] for g in ss["groups"]] == [4]
    assert len(sd["member_results"]) == 4 and all(r["episodes"] == 6 for r in sd["member_results"])
    # Outputs that differ between members, so equality above is not vacuous.
    assert len({r["env_steps"] for r in sd["member_results"]}) > 1
    print(f"2-process + single-process sweeps: {wall:.1f} s wall")


def test_initialize_selects_gloo_cpu_collectives(monkeypatch):
    """JAX 0.10.2 defaults ``jax_cpu_collectives_implementation`` to gloo; where it is unset (None:
    no cross-process CPU collectives), ``host.initialize_distributed`` chooses gloo before
    ``jax.distributed.initialize``. A choice the user made is kept."""
    import jax

    from maritime_jax import host  # the function the sweep CLI calls

    calls = []
    monkeypatch.setattr(jax.distributed, "initialize", lambda **kw: calls.append(kw))
    monkeypatch.delenv("JAX_COORDINATOR_ADDRESS", raising=False)
    before = jax.config.jax_cpu_collectives_implementation
    try:
        assert host.initialize_distributed() is False and calls == []
        jax.config.update("jax_cpu_collectives_implementation", None)
        monkeypatch.setenv("JAX_COORDINATOR_ADDRESS", "127.0.0.1:1")
        assert host.initialize_distributed(num_processes=2, process_id=1) is True
        assert jax.config.jax_cpu_collectives_implementation == "gloo"
        assert calls == [{"num_processes": 2, "process_id": 1}]
        jax.config.update("jax_cpu_collectives_implementation", "mpi")
        assert host.initialize_distributed(flag=True) is True
        assert jax.config.jax_cpu_collectives_implementation == "mpi"
    finally:
        jax.config.update("jax_cpu_collectives_implementation", before)
