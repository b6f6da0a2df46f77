"""``maritime-jax bench {sim,train,sweep}``: throughput benchmarks."""

from __future__ import annotations

import json

from maritime_jax import host
from maritime_jax.bench.sim import bench_scipy, bench_sim
from maritime_jax.bench.training import DEFAULT_MEMBERS, DEFAULT_SWEEP_EPISODES, bench_sweep, bench_train
from maritime_jax.cli.errors import CLIError
from maritime_jax.cli.flags import resolve_config, resolve_vessel


def cli_bench_sim(args) -> int:
    """``maritime-jax bench sim``: run :func:`bench_sim` (+ a short scipy baseline) and print it."""
    vessel = resolve_vessel(args.vessel or "kcs")
    host.configure(cpu_devices=True, tune_cpu=True)
    try:
        result = bench_sim(args.ships, args.steps, substeps=args.substeps, devices=args.devices,
                           repeats=args.repeats, vessel=vessel)
    except ValueError as e:
        raise CLIError(f"bench sim: {e}") from None
    scipy = bench_scipy(steps=100, vessel=vessel)
    result["scipy_ship_steps_per_s"] = scipy["ship_steps_per_s"]
    result["scipy_method"] = f"solve_ivp {scipy['method']} rtol={scipy['rtol']:g} atol={scipy['atol']:g}"
    result["speedup_vs_scipy"] = result["ship_steps_per_s"] / scipy["ship_steps_per_s"]
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{vessel.name}: {result['ship_steps_per_s'] / 1e6:.2f} M ship-steps/s ({result['ships']} ships x "
              f"{result['steps']} steps, substeps {result['substeps']}, {result['devices']} "
              f"{result['platform']} device(s), compile {result['compile_s']:.2f} s); "
              f"{result['speedup_vs_scipy']:.0f}x scipy {scipy['method']} "
              f"({scipy['ship_steps_per_s']:.0f} ship-steps/s)")
    return 0


def _config(args):

    ep, pd = getattr(args, "cfg_episodes", None), getattr(args, "cfg_pd_episodes", None)
    if ep is not None and pd is None:
        try:
            n = int(ep)
        except ValueError:
            pass  # config_from_args reports it
        else:
            args.cfg_pd_episodes = str(max(0, min(n, round(0.4 * n))))
    return resolve_config(args)


def cli_bench_train(args) -> int:
    """Handler of ``maritime-jax bench train``."""
    resolved = _config(args)
    res = {"preset": resolved.preset, **bench_train(resolved.config)}
    if args.json:
        print(json.dumps(res))
    else:
        print(" ".join(f"{k}={res[k]}" for k in ("preset", "episodes", "env_steps", "updates", "wall_s", "compile_s",
                                                   "env_steps_per_s", "updates_per_s"))
              + f" threads={res['host']['cpu_affinity']}")
    return 0


def cli_bench_sweep(args) -> int:
    """Handler of ``maritime-jax bench sweep``."""
    if getattr(args, "cfg_episodes", None) is None:
        args.cfg_episodes = str(DEFAULT_SWEEP_EPISODES)
    resolved = _config(args)
    host.configure(cpu_devices=args.devices or True)
    try:
        devices = host.select_devices(args.devices)
    except host.HostError as e:
        raise CLIError(str(e)) from None
    res = {"preset": resolved.preset, **bench_sweep(resolved.config, args.members or DEFAULT_MEMBERS,
                                                    devices=devices, vmap_width=args.vmap_width)}
    if args.json:
        print(json.dumps(res))
    else:
        for r in res["runs"]:
            print(" ".join(f"{k}={r[k]}" for k in ("members", "wall_s", "compile_s", "run_s", "members_per_s")))
    return 0
