"""``maritime-jax train``: one training run into a run directory (resumable)."""

from __future__ import annotations

from maritime_jax.cli.errors import CLIError
from maritime_jax.cli.flags import resolve_config
from maritime_jax.training.runs import RunDirError, run_training


def cli_train(args) -> int:
    """Handler of ``maritime-jax train``."""
    resolved = resolve_config(args)
    try:
        _, summary = run_training(resolved.config, args.out, resume=args.resume, overwrite=args.overwrite,
                                  progress=not args.quiet, preset=resolved.preset)
    except RunDirError as e:
        raise CLIError(str(e)) from None
    keys = ("preset", "episodes", "env_steps", "updates", "wall_s", "compile_s", "success_rate_last_500")
    print(" ".join(f"{k}={summary[k]}" for k in keys))
    print(f"run written to {args.out}")
    return 0
