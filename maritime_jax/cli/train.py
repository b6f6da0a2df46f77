"""``maritime-jax train``: one training run into a run directory (resumable)."""

from __future__ import annotations

from maritime_jax.cli.errors import CLIError
from maritime_jax.cli.flags import add_command, add_config_flags, add_threads, resolve_config, resume_changes


def add_parser(sub):
    p = add_command(sub, "train", cli_train, default_threads=1,
                    help="train DDPG (or --algo td3|sac) with the expert-seeded replay buffer")
    p.add_argument("--out", required=True, metavar="DIR", help="run directory")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true", help="continue the run in DIR from its checkpoint")
    mode.add_argument("--overwrite", action="store_true", help="replace the run files in a non-empty DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard event files (default: DIR/tensorboard)")
    add_threads(p, "default 1: a single small-network run is latency bound and measured ~2x faster "
                    "on one core than spread over two")
    add_config_flags(p)


def cli_train(args) -> int:
    """Handler of ``maritime-jax train``; ``--resume`` takes the run's saved config and preset, and
    the values given with it (``--config``, ``--field`` flags, ``--preset``) must agree with them,
    except fields that never change results (``chunk_episodes``)."""
    from maritime_jax.training.records import RecordError, check_out
    from maritime_jax.training.runs import resume_config, run_training

    try:
        check_out(args.out)
        if args.resume:
            changes, preset = resume_changes(args)
            config, preset = resume_config(args.out, changes, preset)
        else:
            resolved = resolve_config(args)
            config, preset = resolved.config, resolved.preset
        _, summary = run_training(config, args.out, resume=args.resume, overwrite=args.overwrite,
                                  progress=not args.quiet, preset=preset, tensorboard=not args.no_tensorboard)
    except RecordError as e:
        raise CLIError(str(e)) from None
    keys = ("preset", "episodes", "env_steps", "updates", "wall_s", "compile_s", "success_rate_last_500")
    print(" ".join(f"{k}={summary.get(k)}" for k in keys) + f" compile_cache_hit={summary['compile_cache']['hit']}")
    if "selection" in summary:
        sel = summary["selection"]
        print(f"policy selection: deploys the policy after {sel['chosen_episodes']} episodes (validation score "
              f"{sel['chosen_score']:.4f}, last iterate {sel['last_score']:.4f})")
    print(f"run written to {args.out}")
    return 0
