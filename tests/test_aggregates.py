"""The normalised score and its aggregates across families (alkyl_gym/aggregates.py), in the
leaderboard (alkyl_gym/leaderboard/across.py): hand computations, rliable where installed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from alkyl_gym import aggregates as ag
from alkyl_gym import leaderboard as lb
from alkyl_gym.metrics import METRIC_NAMES

# two families, four and three episodes (the families may differ in size)
A = np.array([0.1, 0.9, 0.5, 0.3])
B = np.array([1.2, -0.4, 0.7])

# the roles the application registers (baselines/, agents/)
RATIO_BASE = "observer_pi"
RIVAL = "nmpc@family"
BOUND = "clairvoyant"
CHALLENGER = "challenger"


def test_normalized_score_places_the_ratio_base_at_0_and_the_bound_at_1():
    base = np.array([10.0, 200.0, 30.0])
    bound = np.array([5.0, 100.0, 29.0])
    isec = np.array([10.0, 100.0, 31.0])
    assert ag.normalized_score(isec, bound, base).tolist() == [0.0, 1.0, -1.0]
    assert ag.normalized_score(np.array([7.5]), bound[:1], base[:1]).tolist() == [0.5]
    with pytest.raises(ValueError, match="no headroom"):
        ag.normalized_score(isec, bound, np.array([10.0, 100.0, 30.0]))
    with pytest.raises(ValueError, match="pair up"):
        ag.normalized_score(isec[:2], bound, base)


def test_point_estimates_by_hand():
    pooled = np.sort(np.concatenate([A, B]))  # 7 scores: the IQM trims int(0.25 * 7) = 1 each side
    assert ag.iqm([A, B]) == pytest.approx(pooled[1:-1].mean())
    assert ag.mean_score([A, B]) == pytest.approx((A.mean() + B.mean()) / 2)
    clipped = (np.minimum(A, 1).mean() + np.minimum(B, 1).mean()) / 2
    assert ag.optimality_gap([A, B]) == pytest.approx(1 - clipped)
    # P(X > Y): on family 1 X beats 3 of 4 pairs, on family 2 1 of 2 plus a tie (half)
    x = [np.array([2.0, 1.0]), np.array([0.0])]
    y = [np.array([1.5, 0.5]), np.array([0.0, 1.0])]
    assert ag.probability_of_improvement(x, y) == pytest.approx((3 / 4 + 0.5 / 2) / 2)
    assert ag.probability_of_improvement(x, x) == pytest.approx(0.5)
    tau = np.array([0.0, 0.5])
    assert ag.performance_profile([A, B], tau).tolist() == pytest.approx(
        [(4 / 4 + 2 / 3) / 2, (1 / 4 + 2 / 3) / 2]  # strictly above: 0.5 is not
    )


def test_the_bootstrap_resamples_within_each_family():
    # every resample of a family of zeros and one of ones has mean score 0.5: a bootstrap that
    # pooled the families would mix them
    zeros, ones = np.zeros(20), np.ones(20)
    est = ag.stratified_bootstrap(ag.mean_score, [zeros, ones])
    assert (est.value, est.ci_low, est.ci_high) == (0.5, 0.5, 0.5)
    wide = ag.stratified_bootstrap(ag.iqm, [A, B])
    assert wide.ci_low < wide.value < wide.ci_high
    # seeded: the same numbers every time; another seed, other numbers
    assert ag.stratified_bootstrap(ag.iqm, [A, B]) == wide
    assert ag.stratified_bootstrap(ag.iqm, [A, B], seed=1) != wide
    poi = ag.probability_of_improvement_ci([A, B], [A - 0.2, B - 0.2])
    assert poi.ci_low <= poi.value <= poi.ci_high
    assert poi.value == pytest.approx(ag.probability_of_improvement([A, B], [A - 0.2, B - 0.2]))


def _tables():
    rng = np.random.default_rng(3)
    x = rng.normal(0.5, 0.4, size=(50, 3))  # rliable's layout: (runs, tasks)
    y = rng.normal(0.3, 0.4, size=(40, 3))
    return x, y


def test_the_same_point_estimates_as_rliable():
    rm = pytest.importorskip("rliable.metrics")
    x, y = _tables()
    fx, fy = list(x.T), list(y.T)
    assert ag.iqm(fx) == pytest.approx(rm.aggregate_iqm(x), abs=1e-12)
    assert ag.mean_score(fx) == pytest.approx(rm.aggregate_mean(x), abs=1e-12)
    assert ag.optimality_gap(fx) == pytest.approx(rm.aggregate_optimality_gap(x), abs=1e-12)
    assert ag.probability_of_improvement(fx, fy) == pytest.approx(
        rm.probability_of_improvement(x, y), abs=1e-12
    )


def test_the_same_intervals_as_rliable():
    rm = pytest.importorskip("rliable.metrics")
    try:
        from rliable import library as rl
    except Exception as err:  # its bootstrap needs `arch`, which may not import (pandas 3)
        pytest.skip(f"rliable.library does not import here: {type(err).__name__}: {err}")
    x, y = _tables()
    fx, fy = list(x.T), list(y.T)
    # the same estimator, other random numbers: equal to their Monte Carlo error
    np.random.seed(0)  # noqa: NPY002 (rliable draws from NumPy's global generator)
    reps = 4000
    _, ci = rl.get_interval_estimates(
        {"x": x}, lambda s: np.array([rm.aggregate_iqm(s)]), reps=reps
    )
    ours = ag.stratified_bootstrap(ag.iqm, fx, n_resamples=reps)
    assert ours.ci_low == pytest.approx(ci["x"][0, 0], abs=0.01)
    assert ours.ci_high == pytest.approx(ci["x"][1, 0], abs=0.01)
    _, ci = rl.get_interval_estimates(
        {"xy": [x, y]}, lambda a, b: np.array([rm.probability_of_improvement(a, b)]), reps=1000
    )
    ours = ag.probability_of_improvement_ci(fx, fy, n_resamples=1000)
    assert ours.ci_low == pytest.approx(ci["xy"][0, 0], abs=0.02)
    assert ours.ci_high == pytest.approx(ci["xy"][1, 0], abs=0.02)


# ------------------------------------------------------------------------------ the leaderboard


def _job(policy, scenario, isec, seeds, kind="baseline", privileged=False):
    isec = np.asarray(isec, dtype=float)
    metrics = {m: np.zeros_like(isec) for m in METRIC_NAMES}
    metrics["isec"] = isec
    t = np.linspace(0.0, 3600.0, 5)
    example = {"time": t, "temperature": 283 + 0 * t, "setpoint": 283 + 0 * t, "coolant": t}
    return lb.JobResult(
        policy, kind, scenario, privileged, list(seeds), metrics, example, [], {}, 0.1
    )


def _board(challenger: bool = False):
    """Two families, four seeds; the bound and the rival NMPC cached on the first three (and,
    if asked, a challenger worse than agent_x on nominal, better on load)."""
    seeds = (1, 2, 3, 4)
    base = {"nominal": [10.0, 20.0, 40.0, 80.0], "load": [100.0, 50.0, 30.0, 60.0]}
    bound = {"nominal": [6.0, 10.0, 20.0], "load": [50.0, 40.0, 10.0]}
    # the agent closes 1/2, 1/4, 1/2 of the headroom on nominal and 0, 1, 1/2 on load
    agent = {"nominal": [8.0, 17.5, 30.0, 70.0], "load": [100.0, 40.0, 20.0, 55.0]}
    rival = {"nominal": [9.0, 15.0, 25.0], "load": [90.0, 45.0, 25.0]}
    specs = (
        lb.PolicySpec(RATIO_BASE, "baseline", role="ratio_base"),
        lb.PolicySpec("agent_x", "agent", "x.zip"),
        lb.PolicySpec(RIVAL, "cached", role="rival"),
        lb.PolicySpec(BOUND, "cached", role="bound"),
    )
    results = []
    for scen in ("nominal", "load"):
        results += [
            _job(RATIO_BASE, scen, base[scen], seeds),
            _job("agent_x", scen, agent[scen], seeds, kind="agent"),
            _job(RIVAL, scen, rival[scen], seeds[:3], kind="cached"),
            _job(BOUND, scen, bound[scen], seeds[:3], kind="cached", privileged=True),
        ]
    if challenger:
        specs += (lb.PolicySpec(CHALLENGER, "agent", "c.pt", role="contender"),)
        ch = {"nominal": [9.0, 18.0, 30.0, 90.0], "load": [80.0, 40.0, 20.0, 50.0]}
        results += [_job(CHALLENGER, s, ch[s], seeds, kind="agent") for s in ch]
    return lb.aggregate(lb.Plan(specs, ("nominal", "load"), seeds), results, wall_s=1.0)


def test_the_leaderboard_scores_each_episode_and_pools_the_families():
    board = _board()
    r = board.row("agent_x", "nominal")
    assert r["score_mean"] == pytest.approx((0.5 + 0.25 + 0.5) / 3)
    assert r["score_ci_low"] <= r["score_mean"] <= r["score_ci_high"]
    assert board.row(RATIO_BASE, "load")["score_mean"] == 0.0
    assert board.row(BOUND, "load")["score_mean"] == 1.0
    agg = {p["policy"]: p for p in board.aggregates["policies"]}
    assert BOUND not in agg and board.aggregates["families"] == ["nominal", "load"]
    x = agg["agent_x"]
    fam = [np.array([0.5, 0.25, 0.5]), np.array([0.0, 1.0, 0.5])]
    # six scores: the IQM trims one each side of 0, 0.25, 0.5, 0.5, 0.5, 1
    assert x["iqm"]["value"] == pytest.approx(0.4375)
    # the mean and the gap over the family scores, from each family's mean ISEC
    family = ((70 - 55.5) / (70 - 36), (180 - 160) / (180 - 100))
    assert x["mean"]["value"] == pytest.approx(np.mean(family))
    assert x["optimality_gap"]["value"] == pytest.approx(1 - np.mean(family))
    episodes = (np.mean(fam[0]) + np.mean(fam[1])) / 2
    assert x["mean_of_episode_scores"]["value"] == pytest.approx(episodes)
    # every agent episode scores above the observer-PI's zeros but the tied one on load
    poi = x["probability_of_improvement"]
    assert poi[RATIO_BASE]["value"] == pytest.approx((1.0 + (2 + 0.5) / 3) / 2)
    rival = {"nominal": [1 / 4, 5 / 10, 15 / 20], "load": [10 / 50, 5 / 10, 5 / 20]}
    by_hand = np.mean(
        [
            ag.probability_of_improvement([fam[k]], [np.array(rival[s])])
            for k, s in enumerate(("nominal", "load"))
        ]
    )
    assert poi[RIVAL]["value"] == pytest.approx(by_hand)


def test_head_to_head_pairs_the_best_agent_with_the_rival_on_its_seeds():
    board = _board()
    h = {x["scenario"]: x for x in board.head_to_head}
    assert h["nominal"]["episodes"] == 3 and h["nominal"]["agent"] == "agent_x"
    assert h["nominal"]["ratio"]["value"] == pytest.approx((8 + 17.5 + 30) / (9 + 15 + 25))
    assert h["load"]["ratio"]["value"] == pytest.approx(160 / 160)
    assert h["load"]["verdict"] == "tie"
    md = lb.to_markdown(board)
    assert "## Across the families" in md and f"## RL against the NMPC ({RIVAL})" in md


def test_the_challenger_meets_the_rival_on_every_family_even_where_it_is_not_best():
    board = _board(challenger=True)
    best = {x["scenario"]: x["agent"] for x in board.head_to_head}
    assert best == {"nominal": "agent_x", "load": CHALLENGER}
    h = {x["scenario"]: x for x in board.contender}
    assert set(h) == {"nominal", "load"} and all(x["agent"] == CHALLENGER for x in h.values())
    assert h["nominal"]["ratio"]["value"] == pytest.approx((9 + 18 + 30) / (9 + 15 + 25))
    assert h["load"]["ratio"]["value"] == pytest.approx(140 / 160)
    md = lb.to_markdown(board)
    assert "## The contender against the NMPC" in md and "on 1 of 2 families" in md
    assert json.loads(lb.to_json(board))["contender"][0]["agent"] == CHALLENGER
    # without a challenger the section is absent
    assert _board().contender == [] and "The contender against" not in lb.to_markdown(_board())


def test_the_json_carries_scores_and_aggregates_and_reruns_identically():
    one, two = lb.to_json(_board()), lb.to_json(_board())
    doc = json.loads(one)
    assert {"aggregates", "head_to_head"} <= set(doc)
    assert "score_mean" in doc["columns"] and "score_iqm" in doc["rows"][0]
    for line_one, line_two in zip(one.splitlines(), two.splitlines(), strict=True):
        if "started_utc" not in line_one and "wall_time_s" not in line_one:
            assert line_one == line_two
    assert "score_mean" in lb.to_csv(_board()).splitlines()[0]
