"""Argument parsing shared by the subcommands: the one-line-error parser, typed values, config flags."""

from __future__ import annotations

import argparse
import os

from maritime_jax.cli.errors import CLIError


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        sub = self.prog.split()[1:]
        raise CLIError(f"{' '.join(sub)}: {message}" if sub else message)


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def add_config_flags(p, skip=()):
    """One ``--field-name VALUE`` flag per :class:`~maritime_jax.training.config.TrainConfig` field."""
    from maritime_jax.training.config import FIELDS

    g = p.add_argument_group("training config (defaults: the paper's Table 1)")
    for name, f in FIELDS.items():
        if name in skip:
            continue
        d = f.default
        shown = ",".join(map(str, d)) if isinstance(d, tuple) else d
        g.add_argument("--" + name.replace("_", "-"), dest="cfg_" + name, default=None, metavar="V",
                       help=f"(default {shown})")


def config_from_args(args):
    """The TrainConfig given by the ``--field`` flags (CLIError naming a bad field)."""
    from maritime_jax.training import config as C

    changes = {}
    for name in C.FIELDS:
        text = getattr(args, "cfg_" + name, None)
        if text is not None:
            try:
                changes[name] = C.parse_value(name, text)
            except ValueError as e:
                raise CLIError(str(e)) from None
    if "vessel" in changes:  # a file is recorded by its absolute path, so the run finds it from anywhere
        from maritime_jax.sim.vessel_io import is_vessel_file

        if is_vessel_file(changes["vessel"]):
            changes["vessel"] = os.path.abspath(changes["vessel"])
    try:
        return C.TrainConfig(**changes)
    except ValueError as e:
        raise CLIError(str(e)) from None


def add_threads(p, default_help):
    p.add_argument("--threads", type=positive_int, default=None,
                   help=f"CPU cores this process may use ({default_help})")


def limit_threads(n: int | None) -> None:
    """Restrict this process to ``n`` CPU cores; a no-op once JAX's backend (its thread pools) exists.

    Importing jax is fine (the parser does, through the config module): the pools start with the
    first backend use, which is what this checks.
    """
    if n is None or not hasattr(os, "sched_setaffinity"):
        return
    from jax._src import xla_bridge

    if xla_bridge.backends_are_initialized():
        return
    cores = sorted(os.sched_getaffinity(0))
    if n < len(cores):
        os.sched_setaffinity(0, set(cores[:n]))


VESSEL_HELP = "a built-in vessel (see 'maritime-jax vessels') or a vessel .json file"


def add_vessel(p, default_help="kcs"):
    """``--vessel NAME|FILE.json`` (for the commands without the training-config flags)."""
    p.add_argument("--vessel", default=None, metavar="NAME|FILE", help=f"{VESSEL_HELP} (default {default_help})")


def resolve_vessel(spec: str):
    """The vessel of a ``--vessel`` value (CLIError with the valid choices or the file's problem)."""
    from maritime_jax.sim.vessel_io import get_vessel

    try:
        return get_vessel(spec)
    except ValueError as e:
        raise CLIError(f"--vessel: {e}") from None
