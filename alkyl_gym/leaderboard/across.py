"""The leaderboard across its families: the normalised score's aggregates per policy, and the
best agent against the per-family NMPC head to head on each family.

:func:`across_families` pools every policy's normalised scores (0 the tuned observer-PI, 1 the
bound, per episode, on the bound's seeds) over the families of the run: IQM, mean, optimality
gap, and the probability of improvement over the policies of the roles in
:data:`IMPROVEMENT_OVER` (the ratio base, the rival), each with a stratified-bootstrap 95 %
interval (:mod:`alkyl_gym.aggregates`). :func:`head_to_head` pairs, on one family, the agent with
the least mean ISEC and the rival on the seeds both ran.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from alkyl_gym.aggregates import (
    Triple,
    family_bootstrap,
    family_mean,
    family_optimality_gap,
    iqm,
    mean_score,
    optimality_gap,
    probability_of_improvement_ci,
    stratified_bootstrap,
)
from alkyl_gym.metrics import BOOTSTRAP_SEED, CONFIDENCE, N_RESAMPLES, Estimate, paired_ratio

#: ``(policy, scenario)``: (the seeds, the per-episode values on them)
PerEpisode = Mapping[tuple[str, str], tuple[Sequence[int], np.ndarray]]

#: The roles whose policies every other is compared with by the probability of improvement.
IMPROVEMENT_OVER = ("ratio_base", "rival")


def _est(e: Estimate) -> dict[str, float]:
    return {"value": e.value, "ci_low": e.ci_low, "ci_high": e.ci_high}


def across_families(
    scores: PerEpisode,
    scenarios: Sequence[str],
    roles: Mapping[str, str],
    paired: Mapping[tuple[str, str], Triple] | None = None,
) -> dict[str, Any]:
    """The aggregates of every policy scored on all ``scenarios`` (the bound, ``roles``'s
    ``bound``, left out: its score is 1 by definition), best IQM first; ``{}`` where no family
    has a bound. The probability of improvement is taken over the policies of the roles of
    :data:`IMPROVEMENT_OVER`, keyed by their names. ``paired``: ``(policy, scenario)``: the
    ISEC triple of :func:`~alkyl_gym.aggregates.family_score` on the same seeds as
    ``scores``, from which the mean and the optimality gap are taken (family scores); without
    it they are taken over the episode scores.

    Returns:
        ``{"families", "score", "method", "policies": [{"policy", "episodes", "iqm",
        "mean", "optimality_gap", "probability_of_improvement": {other: interval}}]}``, every
        interval ``{"value", "ci_low", "ci_high"}``.
    """
    scenarios = list(scenarios)
    names = list(dict.fromkeys(p for p, _ in scores))
    fams = {
        p: [np.asarray(scores[(p, s)][1]) for s in scenarios]
        for p in names
        if p != roles.get("bound") and all((p, s) in scores for s in scenarios)
    }
    if not fams:
        return {}
    over = [roles[r] for r in IMPROVEMENT_OVER if r in roles]
    base, bound = roles.get("ratio_base", "the ratio base"), roles.get("bound", "the bound")
    out = []
    for p, f in fams.items():
        rec: dict[str, Any] = {"policy": p, "episodes": int(sum(a.size for a in f))}
        rec["iqm"] = _est(stratified_bootstrap(iqm, f))
        triples = [paired[(p, s)] for s in scenarios] if paired is not None else None
        if triples is not None:
            rec["mean"] = _est(family_bootstrap(family_mean, triples))
            rec["optimality_gap"] = _est(family_bootstrap(family_optimality_gap, triples))
        else:
            rec["mean"] = _est(stratified_bootstrap(mean_score, f))
            rec["optimality_gap"] = _est(stratified_bootstrap(optimality_gap, f))
        # kept for comparison: one episode with a tiny headroom can decide it
        rec["mean_of_episode_scores"] = _est(stratified_bootstrap(mean_score, f))
        rec["probability_of_improvement"] = {
            other: _est(probability_of_improvement_ci(f, fams[other]))
            for other in over
            if other in fams and other != p
        }
        out.append(rec)
    out.sort(key=lambda r: (-r["iqm"]["value"], r["policy"]))
    return {
        "families": scenarios,
        "score": f"per episode (ISEC({base}) - ISEC) / (ISEC({base}) - "
        f"ISEC({bound})) on the bound's seeds: 0 {base}, 1 the bound",
        "method": {
            "bootstrap": "stratified: episodes resampled within each family; for the "
            "probability of improvement both policies' episodes independently",
            "resamples": N_RESAMPLES,
            "confidence": CONFIDENCE,
            "seed": BOOTSTRAP_SEED,
            "iqm": "25 % trimmed mean of every episode score pooled",
            "mean": "mean over families of the family score (mean ISEC(base) - mean ISEC) / "
            "(mean ISEC(base) - mean ISEC(bound)) on the bound's seeds",
            "optimality_gap": "1 - mean(min(family score, 1)), families weighted equally",
            "mean_of_episode_scores": "mean over families of the episode scores' means "
            "(an episode with tiny headroom can decide it)",
            "probability_of_improvement": "P(X > Y) per family (Mann-Whitney U / (n_x n_y), "
            "ties half), averaged over families",
        },
        "policies": out,
    }


def head_to_head(
    rows: Sequence[Mapping[str, Any]],
    isec: PerEpisode,
    scenario: str,
    rival: str,
    agent: str | None = None,
) -> dict[str, Any] | None:
    """The agent with the least mean ISEC on ``scenario`` (or the agent named ``agent``)
    against ``rival`` on the seeds both ran: the paired ratio of mean ISEC (agent / rival)
    with its bootstrap interval and the verdict (``"RL wins"`` when the interval lies below 1,
    ``"RL loses"`` above, else ``"tie"``); None without the agent or the rival."""
    agents = [r for r in rows if r["scenario"] == scenario and r["kind"] == "agent"]
    if agent is not None:
        agents = [r for r in agents if r["policy"] == agent]
    if not agents or (rival, scenario) not in isec:
        return None
    agent = min(agents, key=lambda r: (r["isec_mean"], r["policy"]))["policy"]
    a_seeds, a_isec = isec[(agent, scenario)]
    r_seeds, r_isec = isec[(rival, scenario)]
    pos = {int(s): i for i, s in enumerate(a_seeds)}
    common = [int(s) for s in r_seeds if int(s) in pos]
    if not common:
        return None
    rpos = {int(s): i for i, s in enumerate(r_seeds)}
    x = np.asarray(a_isec)[[pos[s] for s in common]]
    y = np.asarray(r_isec)[[rpos[s] for s in common]]
    est = paired_ratio(x, y)
    verdict = "RL wins" if est.ci_high < 1.0 else "RL loses" if est.ci_low > 1.0 else "tie"
    return {
        "scenario": scenario,
        "agent": agent,
        "rival": rival,
        "episodes": len(common),
        "agent_isec_mean": float(x.mean()),
        "rival_isec_mean": float(y.mean()),
        "ratio": _est(est),
        "verdict": verdict,
    }
