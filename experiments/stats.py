"""Statistics across seeds, number formatting and markdown tables of the experiments."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def fmt(x, digits: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, float) and not math.isfinite(x):
        return "nan"
    return f"{float(x):.{digits}f}"


def stat(values) -> dict:
    """Mean, std (ddof 1), median, quartiles, min and max of the finite values of a list of numbers;
    ``n`` counts every value, ``valid`` the finite ones (None and NaN are missing, e.g. a seed that never
    succeeded)."""
    x = np.asarray([np.nan if v is None else v for v in values], float)
    ok = x[np.isfinite(x)]
    if not len(ok):
        return {"n": int(len(x)), "valid": 0, "mean": None, "std": None, "median": None, "q1": None, "q3": None, "min": None,
                "max": None, "values": x.tolist()}
    return {"n": int(len(x)), "valid": int(len(ok)), "mean": float(ok.mean()), "std": float(ok.std(ddof=1)) if len(ok) > 1 else 0.0,
            "median": float(np.median(ok)), "q1": float(np.percentile(ok, 25)), "q3": float(np.percentile(ok, 75)),
            "min": float(ok.min()), "max": float(ok.max()), "values": x.tolist()}


def stat_cell(st: dict | None, digits: int = 4) -> str:
    """One seed: the number; several: ``mean ± std``."""
    if not st or st["mean"] is None:
        return "-"
    if st["n"] == 1:
        return fmt(st["mean"], digits)
    d = max(digits - 1, 2) if digits else 0
    missing = sum(v is None or not math.isfinite(v) for v in st["values"])
    return f"{st['mean']:.{d}f} ± {st['std']:.{d}f}" + (f" ({st['n'] - missing} of {st['n']})" if missing else "")


def seed_range(seeds) -> str:
    """``1 (65220)`` or ``16 (65220..65235)``."""
    return f"{len(seeds)} ({seeds[0]})" if len(seeds) == 1 else f"{len(seeds)} ({seeds[0]}..{seeds[-1]})"


def seeds_at(st: dict, target: float = 0.95) -> int:
    """Members whose value is at least ``target`` (the success count of the seed tables)."""
    return int(sum(v is not None and v >= target for v in st["values"]))


def median_member(values) -> int:
    """Index of the member at the median of ``values`` (lower median; the member plotted for a population)."""
    x = np.asarray(values, float)
    x = np.where(np.isfinite(x), x, np.inf)
    return int(np.argsort(x, kind="stable")[(len(x) - 1) // 2])


def verdict(ours: float, paper: float | None) -> str:
    """Plain-words comparison of our d_RMSE with the paper's (lower is better)."""
    if paper is None or ours is None or not math.isfinite(ours):
        return "-"
    if ours <= paper:
        return "meets/beats paper"
    ratio = ours / paper
    if ratio <= 1.10:
        return f"misses by {100 * (ratio - 1):.0f}% (within 10%)"
    return f"**misses** ({ratio:.2f}x paper)"


def md_table(header: list[str], rows: list[list[Any]]) -> str:
    """A GitHub-markdown table (cells already strings or formatted with :func:`fmt`)."""
    cell = lambda v: v if isinstance(v, str) else fmt(v)  # noqa: E731
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)
