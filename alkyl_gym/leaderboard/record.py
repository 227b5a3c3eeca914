"""The leaderboard's record: rows of means, intervals, paired ratios and regret per (policy,
scenario) (:func:`aggregate`), and the run's provenance (seeds, scenario specs, controller
settings, versions, commit)."""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from alkyl_gym.aggregates import iqm, normalized_score
from alkyl_gym.leaderboard.across import across_families, head_to_head
from alkyl_gym.leaderboard.planning import SPLIT, Plan, scenario_record
from alkyl_gym.metrics import (
    BOOTSTRAP_SEED,
    CONFIDENCE,
    METRICS,
    N_RESAMPLES,
    bootstrap_mean,
    paired_ratio,
    summarize,
    summary_columns,
)
from alkyl_gym.provenance import git, git_commit, modified_files, versions
from alkyl_gym.util import ENV_ID

#: Columns of ``leaderboard.csv`` and of the rows of ``leaderboard.json``, in order.
ID_COLUMNS = ("policy", "scenario", "kind", "privileged", "episodes")
#: Regret (ISEC − the bound, paired per episode on the bound's seeds) and the share of the
#: ratio base's headroom closed, 1 − regret / regret(ratio base), with bootstrap intervals.
REGRET_COLUMNS = (
    "regret_mean",
    "regret_ci_low",
    "regret_ci_high",
    "headroom_closed",
    "headroom_closed_ci_low",
    "headroom_closed_ci_high",
    "regret_episodes",
)
#: The normalised score per episode, (ISEC(ratio base) − ISEC) / (ISEC(ratio base) − bound):
#: 0 the ratio base, 1 the bound (:func:`alkyl_gym.aggregates.normalized_score`); its
#: mean over the bound's seeds with a bootstrap interval, and its interquartile mean.
SCORE_COLUMNS = ("score_mean", "score_ci_low", "score_ci_high", "score_iqm")
COLUMNS = (*ID_COLUMNS, *summary_columns(), *REGRET_COLUMNS, *SCORE_COLUMNS)


@dataclass
class JobResult:
    """One (policy, scenario): per-episode metrics and the first seed's trajectory for the plots.

    ``seeds`` are the seeds run: those asked for less ``skipped``, the seeds whose episode the
    env cannot start (a property of the scenario and the seed, never of the policy, so every
    policy of a family skips the same ones and the pairing holds).
    """

    policy: str
    kind: str
    scenario: str
    privileged: bool
    seeds: list[int]
    metrics: dict[str, np.ndarray]
    example: dict[str, np.ndarray]
    failures: list[str]
    describe: dict[str, Any]
    wall_s: float
    skipped: dict[int, str] = field(default_factory=dict)
    #: the policy's compute per plant and control interval, measured in the run [ms]
    #: (:attr:`~alkyl_gym.evaluation.Rollout.ms_per_step`); NaN for a cached row's playback
    ms_per_step: float = float("nan")


def _paired(res: JobResult, seeds: Sequence[int], metric: str = "isec") -> np.ndarray:
    """``res``'s per-episode ``metric`` on ``seeds`` (a subset of its own), in that order."""
    pos = {s: i for i, s in enumerate(res.seeds)}
    return np.asarray(res.metrics[metric])[[pos[s] for s in seeds]]


def _common(res: JobResult, bound: JobResult | None, ref: JobResult | None) -> list[int]:
    """The bound's seeds that ``res`` (and the ratio's base, if any) ran too, in the bound's order."""
    if bound is None:
        return []
    mine = set(res.seeds)
    return [s for s in bound.seeds if s in mine and (ref is None or s in set(ref.seeds))]


def episode_scores(
    res: JobResult, bound: JobResult | None, ref: JobResult | None
) -> tuple[list[int], np.ndarray] | None:
    """``(seeds, normalised scores)`` of ``res`` on the bound's seeds, or None without a bound
    or a ratio base."""
    common = _common(res, bound, ref)
    if not common or bound is None or ref is None:
        return None
    isec = _paired(res, common)
    return common, normalized_score(isec, _paired(bound, common), _paired(ref, common))


def _score(scores: tuple[list[int], np.ndarray] | None) -> dict[str, float]:
    out = dict.fromkeys(SCORE_COLUMNS, float("nan"))
    if scores is not None:
        est = bootstrap_mean(scores[1])
        out.update(score_mean=est.value, score_ci_low=est.ci_low, score_ci_high=est.ci_high)
        out["score_iqm"] = iqm([scores[1]])
    return out


def _regret(res: JobResult, bound: JobResult | None, ref: JobResult | None) -> dict[str, float]:
    """Regret (ISEC − bound, paired on the bound's seeds) and the headroom closed, relative to
    the ratio base's regret on the same seeds (paired bootstrap)."""
    out = dict.fromkeys(REGRET_COLUMNS, float("nan"))
    common = _common(res, bound, ref)
    if bound is None or not common:
        return out
    b = _paired(bound, common)
    diff = _paired(res, common) - b
    est = bootstrap_mean(diff)
    out.update(regret_mean=est.value, regret_ci_low=est.ci_low, regret_ci_high=est.ci_high)
    out["regret_episodes"] = len(common)
    if ref is not None:
        share = paired_ratio(diff, _paired(ref, common) - b)
        out.update(
            headroom_closed=1.0 - share.value,
            headroom_closed_ci_low=1.0 - share.ci_high,
            headroom_closed_ci_high=1.0 - share.ci_low,
        )
    return out


@dataclass
class Leaderboard:
    """Scored rows (one per policy and scenario), the plots' trajectories and the run's record."""

    rows: list[dict[str, Any]]
    examples: dict[tuple[str, str], dict[str, np.ndarray]]
    meta: dict[str, Any]
    per_episode: dict[tuple[str, str], dict[str, np.ndarray]] = field(repr=False)
    #: the application's folder: paths inside it are shown relative to it
    root: str | None = None
    #: ``(policy, scenario)``: (the bound's seeds it ran, their normalised scores)
    scores: dict[tuple[str, str], tuple[list[int], np.ndarray]] = field(
        default_factory=dict, repr=False
    )
    #: across the families: see :func:`alkyl_gym.leaderboard.across.across_families`
    aggregates: dict[str, Any] = field(default_factory=dict)
    #: per family, the best agent against the rival NMPC (:func:`~.across.head_to_head`)
    head_to_head: list[dict[str, Any]] = field(default_factory=list)
    #: per family, the agent registered as the contender against the rival (if scored)
    contender: list[dict[str, Any]] = field(default_factory=list)

    @property
    def roles(self) -> dict[str, str]:
        """``{role: policy name}`` of the run (:data:`~.policies.ROLES`)."""
        return dict(self.meta.get("roles") or {})

    def row(self, policy: str, scenario: str) -> dict[str, Any]:
        for r in self.rows:
            if r["policy"] == policy and r["scenario"] == scenario:
                return r
        raise KeyError(f"no row for policy {policy!r} on {scenario!r}")


def aggregate(
    p: Plan,
    results: Iterable[JobResult],
    *,
    wall_s: float = float("nan"),
    started: datetime | None = None,
    cwd: str | Path | None = None,
) -> Leaderboard:
    """Rows of mean, interval and paired ratio to the ratio base, regret and normalised score,
    ranked by ISEC per scenario; the aggregates across the families and the head-to-head.
    Which policy is the ratio base, the bound, the rival and the contender is what the plan's
    specs say (their registered ``role``)."""
    roles = p.roles
    base, bound_name = roles.get("ratio_base"), roles.get("bound")
    by_key = {(r.policy, r.scenario): r for r in results}
    rows: list[dict[str, Any]] = []
    scores: dict[tuple[str, str], tuple[list[int], np.ndarray]] = {}
    paired: dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for scen in p.scenarios:
        ref = by_key.get((str(base), scen)) if base is not None else None
        bound = by_key.get((str(bound_name), scen)) if bound_name is not None else None
        scen_rows = []
        for spec in p.policies:
            res = by_key.get((spec.name, scen))
            if res is None:
                continue
            ref_metrics = None if ref is None else ref.metrics
            if ref is not None and res.kind == "cached" and set(res.seeds) <= set(ref.seeds):
                # a cached row runs a subset of the seeds: pair on that subset
                ref_metrics = {m: _paired(ref, res.seeds, m) for m in ref.metrics}
            elif ref is not None and ref.seeds != res.seeds:
                raise ValueError(
                    f"{res.policy} and {base} on {scen} ran different seeds: cannot pair them"
                )
            row: dict[str, Any] = {
                "policy": res.policy,
                "scenario": scen,
                "kind": res.kind,
                "privileged": res.privileged,
                "episodes": len(res.seeds),
            }
            if "same_as" in res.describe:  # another policy's row, reused (runner.reused)
                row["same_as"] = res.describe["same_as"]
            stats = summarize(res.metrics, ref_metrics)
            row.update({c: stats.get(c, float("nan")) for c in summary_columns()})
            row.update(_regret(res, bound, ref))
            sc = episode_scores(res, bound, ref)
            if sc is not None and bound is not None and ref is not None:
                scores[(res.policy, scen)] = sc
                paired[(res.policy, scen)] = (
                    _paired(res, sc[0]),
                    _paired(bound, sc[0]),
                    _paired(ref, sc[0]),
                )
            row.update(_score(sc))
            scen_rows.append(row)
        # the cached rows (on their own seed subset) head their family, unranked
        scen_rows.sort(key=lambda r: (r["kind"] != "cached", r["isec_mean"], r["policy"]))
        rows.extend(scen_rows)
    examples = {k: r.example for k, r in by_key.items()}
    meta = _meta(p, list(by_key.values()), wall_s, started, cwd)
    per_episode = {k: r.metrics for k, r in by_key.items()}
    root = str(Path.cwd() if cwd is None else Path(cwd).resolve())
    lb = Leaderboard(
        rows=rows, examples=examples, meta=meta, per_episode=per_episode, root=root, scores=scores
    )
    lb.aggregates = across_families(scores, p.scenarios, roles, paired)
    isec = {k: (r.seeds, r.metrics["isec"]) for k, r in by_key.items()}
    rival, contender = roles.get("rival"), roles.get("contender")
    if rival is not None:
        lb.head_to_head = [
            h for s in p.scenarios if (h := head_to_head(rows, isec, s, rival)) is not None
        ]
    if rival is not None and contender is not None:
        lb.contender = [
            h
            for s in p.scenarios
            if (h := head_to_head(rows, isec, s, rival, contender)) is not None
        ]
    return lb


# ------------------------------------------------------------------------------ the record


def recorded_path(path: str | None, root: str | Path | None = None) -> str | None:
    """An agent's path as the record keeps it: relative to the run's folder ``root`` (default
    the current one) when it lies inside, else to the git checkout that holds it, else as given,
    so that a shipped record names ``agents/trained/ppo_mixed``, never the machine it ran on."""
    if path is None:
        return None
    where = Path(path).resolve()
    try:
        return where.relative_to(Path.cwd() if root is None else Path(root).resolve()).as_posix()
    except ValueError:
        pass
    top = git("rev-parse", "--show-toplevel", cwd=where if where.is_dir() else where.parent)
    if top:
        try:
            return where.relative_to(Path(top).resolve()).as_posix()
        except ValueError:
            pass
    return str(path)


def _meta(
    p: Plan,
    results: list[JobResult],
    wall_s: float,
    started: datetime | None,
    cwd: str | Path | None = None,
) -> dict[str, Any]:
    import alkyl_gym
    from alkyl_gym.env import EnvConfig

    dirty = modified_files(cwd)
    first: dict[str, JobResult] = {}
    for res in results:
        first.setdefault(res.policy, res)
    policies = {
        spec.name: {
            "kind": spec.kind,
            "privileged": first[spec.name].privileged,
            "path": recorded_path(spec.path, cwd),
            "settings": first[spec.name].describe,
        }
        for spec in p.policies
        if spec.name in first
    }
    failures = {f"{r.policy} on {r.scenario}": r.failures for r in results if r.failures}
    compute: dict[str, dict[str, float]] = {}
    for r in results:
        if math.isfinite(r.ms_per_step) and "same_as" not in r.describe:
            compute.setdefault(r.policy, {})[r.scenario] = round(r.ms_per_step, 4)
    skipped: dict[str, dict[str, str]] = {}
    for r in results:
        for seed, why in r.skipped.items():
            skipped.setdefault(r.scenario, {})[str(seed)] = why
    return {
        "env_id": ENV_ID,
        "env_version": ENV_ID.rsplit("-", 1)[-1],
        "alkyl_gym_version": alkyl_gym.__version__,
        "env_config": dataclasses.asdict(EnvConfig()),
        "split": SPLIT,
        "episodes": len(p.seeds),
        "seeds": list(p.seeds),
        "scenarios": {s: scenario_record(p.source(s)) for s in p.scenarios},
        "policies": policies,
        "ratio_base": p.roles.get("ratio_base"),
        "roles": p.roles,
        "metrics": {m.name: {"unit": m.unit, "description": m.description} for m in METRICS},
        "bootstrap": {
            "resamples": N_RESAMPLES,
            "confidence": CONFIDENCE,
            "seed": BOOTSTRAP_SEED,
            "method": "percentile; ratios paired on seeds",
        },
        "integrator_failures": failures,
        "skipped_seeds": skipped,
        "git_commit": git_commit(cwd),
        "git_dirty": None if dirty is None else bool(dirty),
        "started_utc": None if started is None else started.isoformat(timespec="seconds"),
        "wall_time_s": round(wall_s, 2) if math.isfinite(wall_s) else None,
        "job_time_s": round(sum(r.wall_s for r in results), 2),
        # measured, so it differs between runs: with the provenance, not the rows
        "ms_per_step": compute,
        "command": " ".join(sys.argv),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "versions": versions(),
    }
