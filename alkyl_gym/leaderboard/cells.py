"""The leaderboard's cells: numbers, intervals, paths and settings as its tables print them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from alkyl_gym.leaderboard.record import Leaderboard


@dataclass(frozen=True)
class Names:
    """The names of the policies that play a role in a run (``lb.roles``), each with a word
    for a run without it, so that no text names a policy the library was not told of."""

    base: str
    paper: str
    bound: str
    rival: str
    contender: str


def names_of(lb: Leaderboard | dict[str, str]) -> Names:
    roles = lb if isinstance(lb, dict) else lb.roles
    return Names(
        roles.get("ratio_base", "the ratio base"),
        roles.get("paper", "the paper's tuning"),
        roles.get("bound", "the bound"),
        roles.get("rival", "the rival"),
        roles.get("contender", "the contender"),
    )


def fmt(x: float, ratio: bool = False, like: float | None = None) -> str:
    """``x`` to a precision set by its size (or by ``like``'s, so that an interval's bounds read
    as its value does)."""
    if x is None or not math.isfinite(x):
        return "–"
    ax = abs(x if like is None or not math.isfinite(like) else like)
    if ratio:  # three decimals near 1, where wins and losses are decided
        return f"{x:.3f}" if ax < 10 else f"{x:.1f}" if ax < 100 else f"{x:.0f}"
    if ax >= 100:
        return f"{x:,.0f}"
    if ax >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"


def fmt_ci(row: dict[str, Any], metric: str, ratio: bool = False) -> str:
    """``value [low, high]`` of ``metric``'s mean, or of its ratio to the ratio base."""
    col = f"{metric}_ratio" if ratio else f"{metric}_mean"
    low = f"{metric}_ratio_ci_low" if ratio else f"{metric}_ci_low"
    high = f"{metric}_ratio_ci_high" if ratio else f"{metric}_ci_high"
    v = row[col]
    return f"{fmt(v, ratio)} [{fmt(row[low], ratio, v)}, {fmt(row[high], ratio, v)}]"


def fmt_path(path: str, root: str | None = None) -> str:
    """``path`` relative to ``root`` (the application's folder; default the current one) when
    it lies inside it (the table reads the same on every checkout)."""
    base = Path.cwd() if root is None else Path(root)
    try:
        return str(Path(path).resolve().relative_to(base.resolve()))
    except ValueError:
        return path


def fmt_setting(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return "(" + ", ".join(f"{k}={fmt_setting(x)}" for k, x in v.items()) + ")"
    return str(v)


def fmt_regret_ci(row: dict[str, Any]) -> str:
    """``regret [low, high]`` of a row, ``–`` without a bound."""
    v = row.get("regret_mean", float("nan"))
    if v is None or not math.isfinite(v):
        return "–"
    return f"{fmt(v)} [{fmt(row['regret_ci_low'], like=v)}, {fmt(row['regret_ci_high'], like=v)}]"


def fmt_headroom(row: dict[str, Any], n: Names) -> str:
    """The share of the ratio base's headroom a row closes, in percent with its interval."""
    v = row.get("headroom_closed", float("nan"))
    if v is None or not math.isfinite(v) or row["policy"] == n.base or row["kind"] == "cached":
        return "–"
    lo, hi = row["headroom_closed_ci_low"], row["headroom_closed_ci_high"]
    return f"{100 * v:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def fmt_score(row: dict[str, Any], n: Names) -> str:
    """The mean normalised score of a row with its interval, ``–`` without a bound."""
    v = row.get("score_mean", float("nan"))
    if v is None or not math.isfinite(v) or row["policy"] in (n.base, n.bound):
        return "–"
    return f"{fmt(v, True)} [{fmt(row['score_ci_low'], True, v)}, {fmt(row['score_ci_high'], True, v)}]"


def fmt_interval(e: dict[str, float] | None, percent: bool = False) -> str:
    if not e:
        return "–"
    if percent:
        return f"{100 * e['value']:.0f} % [{100 * e['ci_low']:.0f}, {100 * e['ci_high']:.0f}]"
    return f"{e['value']:.3f} [{e['ci_low']:.3f}, {e['ci_high']:.3f}]"
