"""The leaderboard's cells: numbers, intervals, paths and settings as its tables print them,
and the one escape of every text that enters a table (:func:`md_text`, :func:`md_code`,
:func:`csv_cell`): a model's path, a config's settings, a scenario file's description."""

from __future__ import annotations

import html
import math
import re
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


#: Whitespace and control characters (a newline would end a table row): one space each run.
_BREAKS = re.compile(r"[\s\x00-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]+")
#: Markdown's inline syntax that could open a code span, a link or a cell: escaped.
_INLINE = re.compile(r"([\\`|\[\]*])")
#: What starts a block (a heading, a quote, a list, a setext underline) at a line's start.
_BLOCK = re.compile(r"^(\d{1,9}(?=[.)])|)([#>+=-]|(?<=\d)[.)])")
#: A CSV cell that a spreadsheet reads as a formula (OWASP's list).
_FORMULA = ("=", "+", "-", "@", "\t", "\r")


def _one_line(text: object) -> str:
    return _BREAKS.sub(" ", str(text)).strip()


def md_text(text: object) -> str:
    """``text`` as plain text in a markdown table or paragraph: on one line (no fake row), with
    markdown's inline syntax (`` ` ``, ``|``, ``[``, ``]``, ``*``, ``\\``) and a leading block
    marker (``#``, ``>``, ``-``, ``1.``) backslash-escaped and HTML's ``< > &`` as entities, so
    that no text from a file adds a row, a cell, a heading, a link or a tag."""
    out = html.escape(_INLINE.sub(r"\\\1", _one_line(text)), quote=False)
    return _BLOCK.sub(r"\1\\\2", out)


def md_code(text: object) -> str:
    """``text`` as a code span in a markdown table: on one line, fenced by more backticks than
    any run inside it, ``|`` escaped (GitHub's tables split a code span at a bare ``|``)."""
    flat = _one_line(text).replace("|", "\\|")
    fence = "`" * (1 + max((len(r) for r in re.findall(r"`+", flat)), default=0))
    pad = " " if flat.startswith("`") or flat.endswith("`") else ""
    return f"{fence}{pad}{flat}{pad}{fence}"


def csv_cell(value: Any) -> Any:
    """``value`` as a CSV cell: a text that a spreadsheet would read as a formula (starting
    ``= + - @``, a tab or a return) gets a leading ``'``; numbers are left as they are."""
    if isinstance(value, str) and value.startswith(_FORMULA):
        return "'" + value
    return value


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
