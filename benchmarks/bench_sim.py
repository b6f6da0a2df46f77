"""Scaling benchmark of the vectorised simulator: ship-steps/s vs ships, 1 vs 2 host devices.

    python benchmarks/bench_sim.py --out benchmarks/results [--vessel kvlcc2]

Writes ``sim.json`` (all measurements) and ``sim_scaling.png`` (log-log) to ``--out`` (``sim_<vessel>.json``
and ``sim_scaling_<vessel>.png`` for another vessel than KCS). The CPU
device count is fixed when JAX starts, so every device count runs in its own subprocess with
``XLA_FLAGS=--xla_force_host_platform_device_count=D``; the parent also times the scipy
``solve_ivp`` baseline (one ship, one solve per step) for the speed-up ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

SHIPS = [1, 4, 16, 64, 256, 1024, 4096, 16384, 65536]


def steps_for(ships: int, budget: float) -> int:
    """Steps per timed run: about ``budget`` ship-steps, between 100 and 4000 steps."""
    return int(min(4000, max(100, budget // ships)))


def worker(args) -> None:
    from maritime_jax import host
    from maritime_jax.bench.sim import bench_sim

    host.configure(cpu_devices=True, tune_cpu=True)  # XLA_FLAGS already fixes the device count; this adds the rest
    from maritime_jax.sim import get_vessel

    vessel = get_vessel(args.vessel)
    for n in args.ships:
        res = bench_sim(n, steps_for(n, args.budget), substeps=args.substeps, devices=args.devices,
                        repeats=args.repeats, vessel=vessel)
        print(json.dumps(res), flush=True)


def run_devices(devices: int, args) -> list[dict]:
    env = dict(os.environ)
    flags = " ".join(f for f in env.get("XLA_FLAGS", "").split()
                     if not f.startswith("--xla_force_host_platform_device_count"))
    env["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={devices}".strip()
    cmd = [sys.executable, __file__, "--worker", "--devices", str(devices), "--repeats", str(args.repeats),
           "--budget", str(args.budget), "--vessel", args.vessel, "--ships", *map(str, args.ships)]
    if args.substeps:
        cmd += ["--substeps", str(args.substeps)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    for r in rows:
        print(f"  devices={devices} ships={r['ships']:>6} steps={r['steps']:>5}: "
              f"{r['ship_steps_per_s'] / 1e6:8.3f} M ship-steps/s (compile {r['compile_s']:.2f} s, "
              f"load {r['loadavg_1min']:.1f})", flush=True)
    return rows


def plot(result: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.8))
    for dev, rows in sorted(result["runs"].items()):
        ax.loglog([r["ships"] for r in rows], [r["ship_steps_per_s"] for r in rows], "o-",
                  label=f"JAX float32, {dev} CPU device{'s' if int(dev) > 1 else ''}")
    sc = result["scipy"]["ship_steps_per_s"]
    ax.axhline(sc, color="gray", ls="--", label=f"scipy solve_ivp {result['scipy']['method']} (1 ship)")
    ax.axhline(5e6, color="tab:red", ls=":", label="target 5 M ship-steps/s")
    ax.set_xlabel("ships simulated in parallel")
    ax.set_ylabel("ship-steps per second (wall clock)")
    m = result["machine"]
    ax.set_title(f"{m.get('vessel', 'kcs').upper()} MMG step (RK4, {m['substeps']} sub-steps, wind) on {m['cores']} CPU cores")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="benchmarks/results")
    p.add_argument("--ships", type=int, nargs="+", default=SHIPS)
    p.add_argument("--devices-list", type=int, nargs="+", default=[1, 2])
    p.add_argument("--budget", type=float, default=4e6, help="ship-steps per timed run (default 4e6)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--substeps", type=int, default=None)
    p.add_argument("--scipy-steps", type=int, default=300)
    p.add_argument("--vessel", default="kcs", help="built-in vessel name or vessel .json file (default kcs)")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--devices", type=int, default=1, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        worker(args)
        return 0

    os.makedirs(args.out, exist_ok=True)
    t0 = time.time()
    from maritime_jax import files
    from maritime_jax.bench.sim import bench_scipy  # the parent only runs scipy
    from maritime_jax.sim import DEFAULT_SUBSTEPS, get_vessel

    scipy = bench_scipy(steps=args.scipy_steps, vessel=get_vessel(args.vessel))
    print(f"scipy solve_ivp {scipy['method']}: {scipy['ship_steps_per_s']:.0f} ship-steps/s", flush=True)
    runs = {}
    for d in args.devices_list:
        runs[str(d)] = run_devices(d, args)
    first = runs[str(args.devices_list[0])][0]
    result = {
        "machine": {"cores": first["host"]["cpu_count"], "substeps": args.substeps or DEFAULT_SUBSTEPS, "vessel": args.vessel,
                    "platform": first["platform"], "python": first["host"]["python"],
                    "jax_version": first["host"]["jax"]},
        "host": first["host"],
        "scipy": scipy,
        "runs": runs,
        "speedup_vs_scipy": {d: {str(r["ships"]): r["ship_steps_per_s"] / scipy["ship_steps_per_s"] for r in rows}
                             for d, rows in runs.items()},
        "wall_s": time.time() - t0,
    }
    tag = "" if args.vessel == "kcs" else "_" + "".join(c if c.isalnum() else "_" for c in args.vessel)
    files.write_json(os.path.join(args.out, f"sim{tag}.json"), result)
    plot(result, os.path.join(args.out, f"sim_scaling{tag}.png"))
    print(f"wrote {args.out}/sim{tag}.json and {args.out}/sim_scaling{tag}.png in {result['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
