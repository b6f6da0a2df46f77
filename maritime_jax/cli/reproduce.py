"""``maritime-jax reproduce``: every experiment of the paper, results.json, report.md and the plots."""

from __future__ import annotations

import os

from experiments import common
from experiments.reproduce import _headline, run_all
from maritime_jax.cli.errors import CLIError
from maritime_jax.cli.flags import resolve_vessel
from maritime_jax.sim.vessel_io import is_vessel_file


def cli_reproduce(args) -> int:
    """Handler of ``maritime-jax reproduce``."""
    from maritime_jax.training.runs import RunDirError

    for flag, d in (("--expert-run", args.expert_run), ("--ablation-run", args.ablation_run)):
        if d is not None and not os.path.isdir(d):
            raise CLIError(f"{flag} {d} is not a directory")
    try:
        common.check_out_dir(args.out, args.overwrite, keep=(args.expert_run or "", args.ablation_run or ""))
    except common.OutDirError as e:
        raise CLIError(str(e)) from None
    vessel = args.vessel or "kcs"
    resolve_vessel(vessel)  # a bad name or file fails here, before anything runs
    if is_vessel_file(vessel):
        vessel = os.path.abspath(vessel)
    ctx = common.Context(out_dir=args.out, quick=args.quick, progress=not args.quiet,
                         expert_run=args.expert_run, ablation_run=args.ablation_run, vessel=vessel)
    command = f"maritime-jax reproduce --out {args.out}" + "".join(
        f" {flag}" for flag, on in (("--quick", args.quick), ("--overwrite", args.overwrite), ("--quiet", args.quiet))
        if on) + "".join(f" {flag} {d}" for flag, d in (("--expert-run", args.expert_run),
                                                        ("--ablation-run", args.ablation_run),
                                                        ("--vessel", args.vessel)) if d)
    common.say(f"maritime-jax reproduce: {'quick' if args.quick else 'full'} mode -> {args.out}")
    if args.quick:
        common.say(f"  ({common.QUICK_NOTE})")
    try:
        res = run_all(ctx, command=command)
    except RunDirError as e:
        raise CLIError(str(e)) from None
    common.say("")
    for line in _headline(res):
        common.say("- " + line)
    common.say(f"\ntotal wall time {res['timings']['total_wall_s']:.1f} s; wrote {ctx.path('results.json')} and "
               f"{ctx.path('report.md')}")
    return 0
