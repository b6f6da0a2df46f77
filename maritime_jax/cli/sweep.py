"""``maritime-jax sweep``: a seeds x hyperparameter grid in one compiled, sharded call per static group."""

from __future__ import annotations

from maritime_jax.cli.errors import CLIError
from maritime_jax.cli.flags import resolve_config
from maritime_jax.tasks.paths import PATH_NAMES
from maritime_jax.training.sweep import (
    DEFAULT_EVAL_PATHS, SweepError, format_report, make_members, maybe_initialize_distributed, parse_grid, run_sweep,
    select_devices, setup_cpu_devices,
)


def cli_sweep(args) -> int:
    """Handler of ``maritime-jax sweep``."""
    try:
        grid = parse_grid(args.set)
    except SweepError as e:
        raise CLIError(str(e)) from None
    resolved = resolve_config(args)
    base = resolved.config
    try:
        make_members(base, args.seeds, grid)  # every member's config is valid before JAX starts
    except SweepError as e:
        raise CLIError(str(e)) from None
    paths = list(dict.fromkeys(args.eval_path)) if args.eval_path else list(DEFAULT_EVAL_PATHS)
    if paths == ["none"]:
        paths = []
    for p in paths:
        if p not in PATH_NAMES:
            raise CLIError(f"--eval-path: unknown path {p!r}; valid paths: {', '.join(PATH_NAMES)} (or none)")
    try:
        maybe_initialize_distributed(args.distributed, args.num_processes, args.process_id)
        setup_cpu_devices(args.devices)
        devices = select_devices(args.devices)
        result = run_sweep(base, args.seeds, grid, args.out, eval_paths=paths, devices=devices,
                           vmap_width=args.vmap_width, compact=False if args.no_compact else None,
                           progress=not args.quiet, overwrite=args.overwrite, preset=resolved.preset)
    except SweepError as e:
        raise CLIError(str(e)) from None
    import jax

    if jax.process_index() == 0:
        print(format_report(result.summary))
    return 0
