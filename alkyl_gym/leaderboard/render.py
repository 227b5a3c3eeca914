"""The leaderboard as text: ``leaderboard.md`` (who wins, the ratio matrix, a table per
family), ``leaderboard.csv`` and ``leaderboard.json``."""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any

from alkyl_gym.leaderboard.across import IMPROVEMENT_OVER
from alkyl_gym.leaderboard.cells import (
    csv_cell,
    fmt,
    fmt_ci,
    fmt_headroom,
    fmt_interval,
    fmt_path,
    fmt_regret_ci,
    fmt_score,
    fmt_setting,
    md_code,
    md_text,
    names_of,
)
from alkyl_gym.leaderboard.record import COLUMNS, Leaderboard
from alkyl_gym.metrics import STARTUP_WINDOW, paired_ratio
from alkyl_gym.util import jsonable

# ------------------------------------------------------------------------------ rendering


def _across(lb: Leaderboard) -> list[str]:
    """The section on the aggregates across families (empty without them)."""
    n = names_of(lb)
    over = [lb.roles[r] for r in IMPROVEMENT_OVER if r in lb.roles]
    agg = lb.aggregates
    if not agg:
        return []
    fams = agg["families"]
    lines = [
        "## Across the families",
        "",
        f"The **normalised score** of an episode is (ISEC({n.base}) − ISEC) / "
        f"(ISEC({n.base}) − ISEC({n.bound})): 0 is the tuned observer-PI, 1 the bound, on "
        f"the bound's seeds of each family. Pooled over the {len(fams)} families "
        f"({', '.join(fams)}), as Agarwal et al. (NeurIPS 2021) report RL benchmarks: the "
        "interquartile mean of the episode scores (IQM, robust to the episodes where the "
        "headroom is tiny); the mean and the optimality gap 1 − mean(min(score, 1)) over the "
        f"**family scores**, (mean ISEC({n.base}) − mean ISEC) / (mean ISEC({n.base}) − mean "
        f"ISEC({n.bound})) from each family's means on the bound's seeds (normalised per "
        "family as D4RL does: an episode weighs by its headroom, and one with almost none "
        "cannot decide it; the headroom closed of the family tables); and the "
        "probability that the policy scores higher than another on a random episode of a "
        "family, averaged over families; 95 % stratified-bootstrap intervals (episodes "
        "resampled within each family). `alkyl_gym/aggregates.py`.",
        "",
        "| policy | episodes | IQM | mean | optimality gap | "
        + " | ".join(f"P(> {o})" for o in over)
        + " |",
        "|---|---|---|---|---|" + "---|" * len(over),
    ]
    priv = {r["policy"]: r["privileged"] for r in lb.rows}
    for rec in agg["policies"]:
        name = f"{rec['policy']} †" if priv.get(rec["policy"]) else rec["policy"]
        poi = rec["probability_of_improvement"]
        lines.append(
            f"| {name} | {rec['episodes']} | {fmt_interval(rec['iqm'])} | "
            f"{fmt_interval(rec['mean'])} | {fmt_interval(rec['optimality_gap'])} | "
            + " | ".join(fmt_interval(poi.get(o), percent=True) for o in over)
            + " |"
        )
    return [*lines, ""]


def _versus_rival(lb: Leaderboard) -> list[str]:
    """The section on the best agent against the NMPC per family (empty without it)."""
    n = names_of(lb)
    if not lb.head_to_head:
        return []
    lines = [
        f"## RL against the NMPC ({n.rival})",
        "",
        f"Per family, the agent with the least mean ISEC (on the full test seeds) against "
        f"`{n.rival}` on the seeds both ran (the NMPC's cached seeds): the paired ratio of mean "
        "ISEC (agent / NMPC, below 1 the agent is better) with its 95 % paired bootstrap "
        "interval. RL wins when the whole interval lies below 1, loses when it lies above. "
        "Picking the best agent on the test seeds flatters RL slightly.",
        "",
        f"| family | best agent | episodes | its ISEC | {n.rival}'s ISEC | ratio | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [_pairing_row(h, with_agent=True) for h in lb.head_to_head]
    return [*lines, ""]


def _pairing_row(h: dict[str, Any], with_agent: bool) -> str:
    """One family's row of a head-to-head table: episodes, the two mean ISECs, the paired
    ratio with its interval and the verdict (the agent's name first if ``with_agent``)."""
    r = h["ratio"]
    agent = f" {h['agent']} |" if with_agent else ""
    return (
        f"| {h['scenario']} |{agent} {h['episodes']} | {fmt(h['agent_isec_mean'])} | "
        f"{fmt(h['rival_isec_mean'])} | {fmt(r['value'], True)} "
        f"[{fmt(r['ci_low'], True, r['value'])}, {fmt(r['ci_high'], True, r['value'])}] | "
        f"**{h['verdict']}** |"
    )


def _contender(lb: Leaderboard) -> list[str]:
    """The section on the contender (the agent registered to meet the rival on every family)
    against the rival per family (empty without it)."""
    n = names_of(lb)
    if not lb.contender:
        return []
    wins = sum(h["ratio"]["value"] <= 1.0 for h in lb.contender)
    lines = [
        f"## The contender against the NMPC ({n.contender} / {n.rival})",
        "",
        f"`{n.contender}` (agents/README.md) against `{n.rival}` on every family, on the seeds both "
        "ran, as above; it is named in advance, not picked on the test seeds. Its mean ISEC is "
        f"at or below the NMPC's on {wins} of {len(lb.contender)} families.",
        "",
        f"| family | episodes | {n.contender}'s ISEC | {n.rival}'s ISEC | ratio | verdict |",
        "|---|---|---|---|---|---|",
    ]
    lines += [_pairing_row(h, with_agent=False) for h in lb.contender]
    return [*lines, ""]


def _bound_note(lb: Leaderboard) -> list[str]:
    """The paragraph on the bound and regret (empty without a bound row)."""
    n = names_of(lb)
    rows = [r for r in lb.rows if r["policy"] == n.bound]
    if not rows:
        return []
    n_ep = max(int(r["episodes"]) for r in rows)
    # a family with fewer episodes: seeds the solver did not converge on (in the cache's record)
    gaps = ", ".join(f"{r['scenario']} ({r['episodes']})" for r in rows if r["episodes"] < n_ep)
    return [
        f"`{n.bound} †` is the least ISEC each episode admits: the coolant sequence optimised "
        "knowing the true plant and every disturbance in advance (direct collocation + IPOPT, "
        "`baselines/bound/`), computed once for the first "
        f"{n_ep} test seeds of each family and cached (`baselines/data/`). **Regret** is a "
        "controller's ISEC minus the bound, paired episode by episode on those seeds (95 % "
        f"bootstrap interval); **headroom closed** is 1 − regret / {n.base}'s regret (paired "
        "interval): 0 % is the tuned observer-PI, 100 % the optimum. The **score** is the "
        f"same share per episode, (ISEC({n.base}) − ISEC) / (ISEC({n.base}) − bound), "
        "averaged over the episodes (bootstrap interval): each episode weighs the same, where "
        "the headroom closed weighs them by their headroom."
        + (f" Fewer solved episodes in the cache for: {gaps}." if gaps else ""),
        "",
    ]


def _violated(r: dict[str, Any]) -> str:
    """The episode violation rate (episodes with a sample outside ±1 K, the constraint that
    ``info["cost"]`` signals); "–" for a row recorded before the metric existed."""
    v = r.get("violation_mean")
    return "–" if v is None else f"{100 * v:.0f} %"


def _label(row: dict[str, Any]) -> str:
    label = md_text(row["policy"]) + (" †" if row["privileged"] else "")
    same = row.get("same_as")
    return f"{label} (= {md_text(same)})" if same else label


def _after_startup(r: dict[str, Any]) -> str:
    """The share of time outside ±1 K after the start-up window; "–" for an older record."""
    v = r.get("violation_after_startup_mean")
    return "–" if v is None or not math.isfinite(v) else f"{100 * v:.1f} %"


def _ms(lb: Leaderboard, r: dict[str, Any]) -> str:
    """The policy's compute per control interval on this family [ms], measured in the run
    (a cached row: when its episodes were computed); "–" where none was measured."""
    name = r.get("same_as") or r["policy"]
    v = (lb.meta.get("ms_per_step") or {}).get(name, {}).get(r["scenario"])
    if v is None or not math.isfinite(v):
        return "–"
    text = f"{v:.3g}" if v < 100 else f"{v:,.0f}"
    return f"{text} (cached)" if r["kind"] == "cached" else text


def _verdict(lb: Leaderboard, scen: str) -> dict[str, Any]:
    """The best agent on ``scen`` against the observer-PI: wins when the whole interval of the
    paired ISEC ratio lies below 1, loses when it lies above, a tie otherwise."""
    n = names_of(lb)
    rows = [r for r in lb.rows if r["scenario"] == scen]
    agents = [r for r in rows if r["kind"] == "agent"]
    fair = [r for r in rows if not r["privileged"]]
    # by the paired ratio to the ratio base, not the mean ISEC: the cached rows run 100 of the
    # 300 seeds, and a mean over other seeds is not comparable
    ratio = lambda r: r["isec_ratio"] if math.isfinite(r["isec_ratio"]) else math.inf  # noqa: E731
    best = min(fair, key=lambda r: (ratio(r), r["policy"])) if fair else None
    out: dict[str, Any] = {"scenario": scen, "best": best, "agent": None, "verdict": None}
    if not agents:
        return out
    agent = min(agents, key=lambda r: r["isec_mean"])
    out["agent"] = agent
    lo, hi = agent["isec_ratio_ci_low"], agent["isec_ratio_ci_high"]
    if not (math.isfinite(lo) and math.isfinite(hi)):
        out["verdict"] = f"no {n.base}"
    elif hi < 1.0:
        out["verdict"] = "RL wins"
    elif lo > 1.0:
        out["verdict"] = "RL loses"
    else:
        out["verdict"] = "tie"
    paper = lb.per_episode.get((n.paper, scen))
    if paper is not None:
        est = paired_ratio(lb.per_episode[(agent["policy"], scen)]["isec"], paper["isec"])
        out["vs_paper"] = est
    return out


def _header(lb: Leaderboard) -> list[str]:
    """The title, the run's record (episodes, seeds, commit, wall time) and how to read ISEC."""
    n, m = names_of(lb), lb.meta
    seeds = m["seeds"]
    return [
        f"# Leaderboard: {m['env_id']}, test splits",
        "",
        f"{m['episodes']} episodes per policy and family (test seeds {seeds[0]}–{seeds[-1]}, the "
        f"same for every policy), commit `{(m['git_commit'] or 'unknown')[:10]}`"
        f"{' (with uncommitted changes)' if m['git_dirty'] else ''}, {m['started_utc'] or ''}, "
        f"wall time {fmt(m['wall_time_s'] or float('nan'))} s on {m['cpu_count']} cores.",
        "",
        "ISEC is the paper's index (∫ (T − T_ref)² dt + ρ Σ Δu² dt, plus the termination "
        "penalty), lower is better. Intervals are 95 % bootstrap intervals over episodes; "
        f"`× {n.base}` is the ratio of mean ISEC to the tuned observer-PI on the same seeds "
        "(paired bootstrap). † marks a privileged controller that reads the true state and heat "
        "generation: a bound on what is reachable, not a competitor.",
        "",
        *_bound_note(lb),
    ]


def _who_wins_head(lb: Leaderboard, has_agents: bool) -> list[str]:
    """The heading and the header of the "Who wins" table (with agents or without)."""
    n = names_of(lb)
    if has_agents:
        return [
            "## Who wins",
            "",
            f"| family | best RL agent | its ISEC | × {n.base} | × {n.paper} | verdict | "
            f"its regret | headroom closed | {n.base}'s regret | best non-privileged |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
    return [
        "## Who wins",
        "",
        f"| family | best non-privileged | its ISEC | × {n.base} | its regret | "
        f"headroom closed | {n.base}'s regret |",
        "|---|---|---|---|---|---|---|",
    ]


def _who_wins_row(lb: Leaderboard, scen: str, has_agents: bool) -> tuple[str | None, str | None]:
    """One family's row of the "Who wins" table and its sentence (None where there is none)."""
    n = names_of(lb)
    v = _verdict(lb, scen)
    best = v["best"]
    best_txt = "–" if best is None else f"{best['policy']} ({fmt(best['isec_ratio'], True)}×)"
    ref_row = next((r for r in lb.rows if r["scenario"] == scen and r["policy"] == n.base), None)
    ref_regret = "–" if ref_row is None else fmt_regret_ci(ref_row)
    if not has_agents:
        if best is None:
            return None, None
        return (
            f"| {scen} | {best['policy']} | {fmt_ci(best, 'isec')} | "
            f"{fmt_ci(best, 'isec', True)} | {fmt_regret_ci(best)} | {fmt_headroom(best, n)} | "
            f"{ref_regret} |"
        ), None
    a = v["agent"]
    if a is None:
        return f"| {scen} | – | – | – | – | no agent | – | – | {ref_regret} | {best_txt} |", None
    vp = v.get("vs_paper")
    vp_txt = (
        "–"
        if vp is None
        else f"{fmt(vp.value, True)} [{fmt(vp.ci_low, True, vp.value)}, "
        f"{fmt(vp.ci_high, True, vp.value)}]"
    )
    row = (
        f"| {scen} | {a['policy']} | {fmt_ci(a, 'isec')} | {fmt_ci(a, 'isec', True)} | "
        f"{vp_txt} | **{v['verdict']}** | {fmt_regret_ci(a)} | {fmt_headroom(a, n)} | {ref_regret} | "
        f"{best_txt} |"
    )
    return row, _who_wins_sentence(lb, scen, v)


def _who_wins_sentence(lb: Leaderboard, scen: str, v: dict[str, Any]) -> str:
    """The sentence under the "Who wins" table for one family's best agent (verdict ``v``)."""
    n = names_of(lb)
    a, vp = v["agent"], v.get("vs_paper")
    ref = next((r for r in lb.rows if r["scenario"] == scen and r["policy"] == n.base), None)
    ref_txt = "" if ref is None else f" against {fmt(ref['isec_mean'])} for {n.base}"
    how = {
        "RL wins": "RL wins",
        "RL loses": "RL loses",
        "tie": "no clear winner (the interval spans 1)",
    }.get(v["verdict"], v["verdict"])
    paper_txt = (
        ""
        if vp is None
        else f" Against the paper's own tuning ({n.paper}) it scores {fmt(vp.value, True)}× "
        f"({fmt(vp.ci_low, True, vp.value)}–{fmt(vp.ci_high, True, vp.value)})."
    )
    return (
        f"- **{scen}**: {how}. The best agent, {a['policy']}, scores ISEC "
        f"{fmt(a['isec_mean'])}{ref_txt}: {fmt(a['isec_ratio'], True)}× "
        f"(95 % CI {fmt(a['isec_ratio_ci_low'], True, a['isec_ratio'])}–"
        f"{fmt(a['isec_ratio_ci_high'], True, a['isec_ratio'])})."
        f"{paper_txt}"
    )


def _who_wins(lb: Leaderboard) -> list[str]:
    """The "Who wins" section: per family the best agent against the observer-PI (or the best
    classical controller when no agent took part), the sentences and how to read them."""
    has_agents = any(r["kind"] == "agent" for r in lb.rows)
    lines = _who_wins_head(lb, has_agents)
    sentences = []
    for scen in lb.meta["scenarios"]:
        row, sentence = _who_wins_row(lb, scen, has_agents)
        if row is not None:
            lines.append(row)
        if sentence is not None:
            sentences.append(sentence)
    if sentences:
        lines += ["", *sentences]
    if has_agents:
        note = (
            "The verdict compares the best agent on each family with the tuned observer-PI: RL "
            "wins when the whole 95 % interval of the paired ISEC ratio lies below 1, loses when "
            "it lies above 1. Picking the best of several agents on the test seeds flatters RL "
            "slightly."
        )
    else:
        note = "No RL agent took part in this run: the table names the best classical controller."
    return [*lines, "", note, ""]


def _ratio_matrix(lb: Leaderboard) -> list[str]:
    """Every policy's ISEC ratio to the ratio base, one column per family."""
    n = names_of(lb)
    scenarios = list(lb.meta["scenarios"])
    lines = [
        f"## ISEC relative to {n.base} (lower is better)",
        "",
        "| policy | " + " | ".join(scenarios) + " |",
        "|---|" + "---|" * len(scenarios),
    ]
    policies = list(dict.fromkeys(r["policy"] for r in lb.rows))
    by_key = {(r["policy"], r["scenario"]): r for r in lb.rows}
    for pol in policies:
        cells = []
        label = pol
        for scen in scenarios:
            r = by_key.get((pol, scen))
            if r is None:
                cells.append("–")
                continue
            label = _label(r)
            cells.append(fmt_ci(r, "isec", True))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _family_table(lb: Leaderboard, scen: str) -> list[str]:
    """One family's table: every policy ranked by ISEC (a cached row unranked), all metrics."""
    n = names_of(lb)
    desc = md_text(lb.meta["scenarios"][scen]["spec"].get("description", ""))
    lines = [
        "",
        f"### {scen}",
        "",
        *([desc, ""] if desc else []),
        f"| # | policy | ISEC [K² s] | × {n.base} | score | regret [K² s] | "
        "headroom closed | IAE [K s] | max abs error [K] | time in ±1 K | violated | "
        f"outside ±1 K after {STARTUP_WINDOW:.0f} s | settling [s] | saturated | "
        "terminated | ms / step |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    rank = 0
    for r in (r for r in lb.rows if r["scenario"] == scen):
        if r["kind"] == "cached":  # on its own seed subset: not ranked
            shown = f"– | {_label(r)} ({r['episodes']} episodes)"
        else:
            rank += 1
            shown = f"{rank} | {_label(r)}"
        lines.append(
            f"| {shown} | {fmt_ci(r, 'isec')} | {fmt_ci(r, 'isec', True)} | {fmt_score(r, n)} | "
            f"{fmt_regret_ci(r)} | {fmt_headroom(r, n)} | "
            f"{fmt(r['iae_mean'])} | {fmt(r['max_abs_error_mean'])} | "
            f"{100 * r['time_in_band_mean']:.0f} % | {_violated(r)} | "
            f"{_after_startup(r)} | {fmt(r['settling_time_mean'])} | "
            f"{100 * r['saturated_mean']:.0f} % | {100 * r['terminated_mean']:.0f} % | "
            f"{_ms(lb, r)} |"
        )
    return lines


def _controllers(lb: Leaderboard) -> list[str]:
    """The controllers table (kind, settings, model path), then the seeds skipped and the
    integrator failures, if any."""
    m = lb.meta
    lines = ["", "## Controllers", "", "| policy | kind | settings |", "|---|---|---|"]
    for name, rec in m["policies"].items():
        kind = rec["kind"] + (", privileged †" if rec["privileged"] else "")
        settings = ", ".join(f"{k}={fmt_setting(v)}" for k, v in (rec["settings"] or {}).items())
        settings = md_text(settings)
        if rec.get("path"):
            path = md_code(fmt_path(rec["path"], lb.root))
            settings = path + (f"; {settings}" if settings else "")
        lines.append(f"| {md_text(name)} | {md_text(kind)} | {settings or '–'} |")
    if m.get("skipped_seeds"):
        lines += ["", "Seeds skipped for every policy (the env cannot start their episode):", ""]
        lines += [
            f"- {scen}: " + "; ".join(f"{seed} ({md_text(why)})" for seed, why in seeds_.items())
            for scen, seeds_ in m["skipped_seeds"].items()
        ]
    if m.get("integrator_failures"):
        lines += ["", "Integrator failures (episodes cut short):", ""]
        lines += [
            f"- {md_text(k)}: {len(v)}× {md_text(v[0])}"
            for k, v in m["integrator_failures"].items()
        ]
    return lines


def _columns_note() -> list[str]:
    """What the columns other than ISEC are, and where the full record is."""
    return [
        "",
        "Columns other than ISEC are episode means. Settling: the time after which |T − T_ref| "
        "stays within 0.5 K (the episode length if it never does). Outside ±1 K after "
        f"{STARTUP_WINDOW:.0f} s: the share of the samples after the start-up window outside "
        "the operating spec (the time in ±1 K counts the start-up). ms / step: the policy's "
        "median compute per plant and control interval, measured in this run on this machine "
        "(a batched call's time over the batch; a cached row's when it was computed). "
        "A row marked (= other) is the other's, reused: on a scenario file a setting tuned "
        "per family is the base's. Definitions: "
        "`alkyl_gym/metrics.py`; the full record (seeds, scenario specs, controller settings, versions, commit): "
        "`leaderboard.json`.",
        "",
    ]


def to_markdown(lb: Leaderboard) -> str:
    """``leaderboard.md``: who wins per family, the ISEC ratio matrix and a table per family,
    one builder per section."""
    lines = [
        *_header(lb),
        *_who_wins(lb),
        *_ratio_matrix(lb),
        *_across(lb),
        *_versus_rival(lb),
        *_contender(lb),
        "## Per family",
    ]
    for scen in lb.meta["scenarios"]:
        lines += _family_table(lb, scen)
    lines += [*_controllers(lb), *_columns_note()]
    return "\n".join(lines)


def to_json(lb: Leaderboard) -> str:
    """``leaderboard.json``: ``{"meta", "columns", "rows", "aggregates", "head_to_head"}``
    (:mod:`alkyl_gym.leaderboard.across`); NaN is ``null``."""
    doc = {
        "meta": lb.meta,
        "columns": list(COLUMNS),
        "rows": lb.rows,
        "aggregates": lb.aggregates,
        "head_to_head": lb.head_to_head,
        "contender": lb.contender,
    }
    return json.dumps(jsonable(doc), indent=1, allow_nan=False) + "\n"


def to_csv(lb: Leaderboard) -> str:
    """``leaderboard.csv``: one row per (policy, scenario), the columns of :data:`COLUMNS`."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
    writer.writeheader()
    for r in lb.rows:
        writer.writerow({c: csv_cell(r[c]) for c in COLUMNS})
    return buf.getvalue()
