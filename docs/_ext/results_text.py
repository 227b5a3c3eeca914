"""The sentences of the site that state numbers of the shipped leaderboard, made from it:
the results page's headline and summary, and the README's sentence on the classical
controllers (docs/_ext/generate.py writes them; ``tests/test_docs.py`` checks the README's).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def best_agent(lb: Any, family: str) -> str | None:
    """The agent with the lowest mean ISEC on ``family`` (the leaderboard's "best agent")."""
    agents = [r for r in lb.rows if r["scenario"] == family and r["kind"] == "agent"]
    return min(agents, key=lambda r: r["isec_mean"])["policy"] if agents else None


#: The number words of the counts that sentences state (a family count is a word in prose).
NUMBER_WORDS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")
#: The name suffix of a controller tuned per family (a setting per built-in family).
PER_FAMILY = "@family"
_VERDICT_VERB = {"RL wins": "wins", "tie": "ties", "RL loses": "loses"}


def _count(n: int) -> str:
    return NUMBER_WORDS[n] if n < len(NUMBER_WORDS) else str(n)


def _names(items: Sequence[str]) -> str:
    """``a``, ``a and b``, ``a, b and c`` (each in backticks)."""
    quoted = [f"`{x}`" for x in items]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " and " + quoted[-1]


def _span(values: Sequence[float], digits: int = 3) -> str:
    lo, hi = f"{min(values):.{digits}f}", f"{max(values):.{digits}f}"
    return lo if lo == hi else f"{lo}–{hi}"


def _ratios(lb: Any, policy: str) -> dict[str, dict[str, Any]]:
    """``{family: row}`` of ``policy`` on the 300-seed tables (the ratios to the observer-PI)."""
    return {r["scenario"]: r for r in lb.rows if r["policy"] == policy}


def _iqm(lb: Any) -> dict[str, float]:
    return {a["policy"]: a["iqm"]["value"] for a in (lb.aggregates or {}).get("policies", [])}


def _of(k: int, n: int) -> str:
    """``all nine`` or ``eight of the nine``."""
    return f"all {_count(n)}" if k == n else f"{_count(k)} of the {_count(n)}"


def classical_ahead(lb: Any) -> dict[str, dict[str, Any]]:
    """Where each non-privileged classical controller tuned per family (``…@family``) does
    better than the best agent: ``{policy: {"families": [...], "paired": [...], "iqm": bool}}``
    (only those ahead somewhere). ``families``: a lower ratio to the observer-PI than the best
    agent of the family, on the same seeds; ``paired``: the head-to-head entries the best agent
    loses to it on its cached seeds (the rival); ``iqm``: a higher pooled IQM normalised score
    than every agent's."""
    fams = list(lb.meta["scenarios"])
    policies = lb.meta["policies"]
    iqm = _iqm(lb)
    agents = [p for p, rec in policies.items() if rec["kind"] == "agent"]
    top = max((iqm.get(a, float("-inf")) for a in agents), default=float("-inf"))
    best = {f: _ratios(lb, str(b))[f] for f in fams if (b := best_agent(lb, f))}
    rival = lb.meta["roles"].get("rival")
    out: dict[str, dict[str, Any]] = {}
    for p, rec in policies.items():
        if not p.endswith(PER_FAMILY) or rec["kind"] == "agent" or rec["privileged"]:
            continue
        rows = _ratios(lb, p)
        ahead = {
            "families": []
            if p == rival  # on its own seeds: met in the head-to-head instead
            else [
                f
                for f in fams
                if f in rows and f in best and rows[f]["isec_ratio"] < best[f]["isec_ratio"]
            ],
            "paired": [
                h for h in lb.head_to_head if h["rival"] == p and h["verdict"] == "RL loses"
            ],
            "iqm": iqm.get(p, float("-inf")) > top,
        }
        if any(ahead.values()):
            out[p] = ahead
    return out


def readme_headline(lb: Any) -> str:
    """The README's sentences under its table: against whom RL wins, where the headroom to the
    bound is closed, and where a classical controller tuned per family does better than the
    best agent (``tests/test_docs.py`` checks that the README holds them)."""
    fams = list(lb.meta["scenarios"])
    n = len(fams)
    best = {f: _ratios(lb, str(b))[f] for f in fams if (b := best_agent(lb, f))}
    wins = [f for f, r in best.items() if r["isec_ratio_ci_high"] < 1]
    verdicts = {h["scenario"]: h["verdict"] for h in lb.head_to_head}
    rival_wins = [f for f, v in verdicts.items() if v == "RL wins"]
    ties = [f for f, v in verdicts.items() if v == "tie"]
    closed = sorted(
        (f for f, r in best.items() if r.get("headroom_closed") is not None),
        key=lambda f: -best[f]["headroom_closed"],
    )
    out = [
        f"So RL beats the paper's controller on {'every family' if len(wins) == n else _of(len(wins), n) + ' families'}"
        f" and the NMPC on {_count(len(rival_wins)) if rival_wins else 'none'}"
        + (f" (a tie on {_names(ties)})" if ties else "")
    ]
    if len(closed) >= 4:
        low = closed[-3:]
        out[0] += (
            f"; the best agent closes most of the headroom to the bound on `{closed[0]}` "
            f"({100 * best[closed[0]]['headroom_closed']:.0f} %) and least on {_names(low)} "
            f"({_span([100 * best[f]['headroom_closed'] for f in low], 0)} %)."
        )
    else:
        out[0] += "."
    items = []
    for p, ahead in classical_ahead(lb).items():
        said = []
        if ahead["families"]:
            said.append("on " + _names(ahead["families"]))
        if ahead["paired"]:
            said.append(f"on {_of(len(ahead['paired']), n)} families (its cached seeds, paired)")
        if ahead["iqm"]:
            said.append("in the pooled IQM normalised score")
        items.append(f"`{p}` " + " and ".join(said))
    out.append(
        "A classical controller tuned per family does better than the best agent: "
        + "; ".join(items)
        + "."
        if items
        else "No classical controller tuned per family does better than the best agent."
    )
    return " ".join(out) + "\n"


def results_summary(lb: Any) -> tuple[str, str]:
    """The sentences of the results page that state numbers, from the shipped leaderboard: the
    headline (where a classical controller tuned per family beats the best agent), and one line
    per shipped agent with the NMPC head-to-head. The page's prose says what the agents are;
    every count, ratio and ranking it states is here."""
    fams = list(lb.meta["scenarios"])
    n = len(fams)
    base = lb.meta["ratio_base"]
    policies = lb.meta["policies"]
    agents = [p for p, rec in policies.items() if rec["kind"] == "agent"]
    iqm = _iqm(lb)
    best = {f: best_agent(lb, f) for f in fams}
    best_row = {f: _ratios(lb, str(best[f]))[f] for f in fams if best[f]}
    wins = [f for f, r in best_row.items() if r["isec_ratio_ci_high"] < 1]
    top = max(agents, key=lambda a: iqm.get(a, float("-inf")))
    out = [
        f"**The headline.** {_count(len(agents)).capitalize()} agents are shipped. On "
        f"{lb.meta['episodes']} test episodes of each of the {_count(n)} families, the best "
        f"agent beats the tuned observer-PI (`{base}`) with the whole interval below 1 on "
        f"{'all ' + _count(n) if len(wins) == n else _count(len(wins)) + ' of the ' + _count(n)}"
        " families. **A classical controller tuned per family does better than the best "
        "agent**:"
    ]
    items = []
    for p, ahead in classical_ahead(lb).items():
        said = []
        if ahead["families"]:
            rows = _ratios(lb, p)
            said.append(
                "on "
                + ", ".join(
                    f"`{f}` ({rows[f]['isec_ratio']:.3f} against `{best[f]}`'s "
                    f"{best_row[f]['isec_ratio']:.3f} × {base})"
                    for f in ahead["families"]
                )
            )
        if ahead["paired"]:
            loses = ahead["paired"]
            said.append(
                f"on {_of(len(loses), n)} families on its {loses[0]['episodes']} cached seeds, "
                "paired with the best agent of each (the best agent at "
                f"{_span([h['ratio']['value'] for h in loses])}× its mean ISEC, the whole "
                "interval above 1)"
            )
        if ahead["iqm"]:
            said.append(
                f"in the IQM normalised score pooled over the families ({iqm[p]:.3f} against "
                f"the best agent's, `{top}`, {iqm[top]:.3f})"
            )
        items.append(f"`{p}` " + " and ".join(said))
    out[0] += " " + "; ".join(items) + "." if items else " none does."
    headline = out[0] + "\n"
    out = [
        "**The shipped agents**, by IQM normalised score (× the tuned observer-PI per family, "
        "mean ISEC on the same 300 seeds):",
        "",
    ]
    for a in sorted(agents, key=lambda a: -iqm.get(a, float("-inf"))):
        rows = _ratios(lb, a)
        below = [f for f in fams if f in rows and rows[f]["isec_ratio_ci_high"] < 1]
        above = [f for f in fams if f in rows and rows[f]["isec_ratio_ci_low"] > 1]
        tie = [f for f in fams if f in rows and f not in below and f not in above]
        parts = []
        for word, group in (("below 1", below), ("a tie", tie), ("above 1", above)):
            if group:
                vals = _span([rows[f]["isec_ratio"] for f in group])
                where = "on all families" if len(group) == n else "on " + _names(group)
                parts.append(f"{word} {where} ({vals})")
        first = [f for f in fams if best[f] == a]
        lead = f"best agent on {_names(first)}; " if first else ""
        out.append(f"- `{a}` (IQM {iqm.get(a, float('nan')):.3f}): {lead}" + "; ".join(parts) + ".")
    if lb.head_to_head:
        h2h = lb.head_to_head
        rival_name, eps = h2h[0]["rival"], h2h[0]["episodes"]
        by = {}
        for h in h2h:
            by.setdefault(h["verdict"], []).append(h)
        said = []
        for verdict in ("RL wins", "tie", "RL loses"):
            group = by.get(verdict, [])
            if group:
                said.append(
                    f"{_VERDICT_VERB[verdict]} on {_count(len(group))} ("
                    + ", ".join(
                        f"`{h['scenario']}`: `{h['agent']}` {h['ratio']['value']:.3f}"
                        for h in group
                    )
                    + ")"
                )
        out += [
            "",
            f"**Against `{rival_name}`** on its {eps} cached seeds, paired episode by episode, "
            "the best agent of each family " + "; ".join(said) + ".",
        ]
        if lb.contender:
            c = lb.contender
            lost = [h for h in c if h["verdict"] == "RL loses"]
            out[-1] += (
                f" The agent named in advance, `{c[0]['agent']}`, loses on "
                f"{'all ' + _count(n) if len(lost) == n else _count(len(lost))} "
                f"(at {_span([h['ratio']['value'] for h in lost])}× its mean ISEC)."
                if lost
                else ""
            )
    closed = sorted(
        (
            (f, r["headroom_closed"])
            for f, r in best_row.items()
            if r.get("headroom_closed") is not None
        ),
        key=lambda x: -x[1],
    )
    if closed:
        out += [
            "",
            "**The headroom to the bound** that the best agent of each family closes (the share of "
            "the observer-PI's regret to the clairvoyant bound, on the bound's seeds), from most "
            "to least: " + ", ".join(f"`{f}` {100 * v:.0f} %" for f, v in closed) + ".",
        ]
    return headline, "\n".join(out) + "\n"
