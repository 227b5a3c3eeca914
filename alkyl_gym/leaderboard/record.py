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

from alkyl_gym._util import ENV_ID
from alkyl_gym.leaderboard.planning import SPLIT, Plan, scenario_record
from alkyl_gym.leaderboard.policies import BOUND, REFERENCE
from alkyl_gym.metrics import (
    BOOTSTRAP_SEED,
    CONFIDENCE,
    METRICS,
    N_RESAMPLES,
    paired_ratio,
    summarize,
    summary_columns,
)
from alkyl_gym.provenance import git_commit, modified_files, versions

#: Columns of ``leaderboard.csv`` and of the rows of ``leaderboard.json``, in order.
ID_COLUMNS = ("policy", "scenario", "kind", "privileged", "episodes")
#: Regret (ISEC − the bound, paired per episode on the bound's seeds) and the share of the
#: observer-PI's headroom closed, 1 − regret / regret(observer_pi), with bootstrap intervals.
REGRET_COLUMNS = (
    "regret_mean",
    "regret_ci_low",
    "regret_ci_high",
    "headroom_closed",
    "headroom_closed_ci_low",
    "headroom_closed_ci_high",
    "regret_episodes",
)
COLUMNS = (*ID_COLUMNS, *summary_columns(), *REGRET_COLUMNS)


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


def _paired(res: JobResult, seeds: Sequence[int], metric: str = "isec") -> np.ndarray:
    """``res``'s per-episode ``metric`` on ``seeds`` (a subset of its own), in that order."""
    pos = {s: i for i, s in enumerate(res.seeds)}
    return np.asarray(res.metrics[metric])[[pos[s] for s in seeds]]


def _regret(res: JobResult, bound: JobResult | None, ref: JobResult | None) -> dict[str, float]:
    """Regret (ISEC − bound, paired on the bound's seeds) and the headroom closed, relative to
    the reference's regret on the same seeds (paired bootstrap)."""
    from alkyl_gym.metrics import bootstrap_mean

    out = dict.fromkeys(REGRET_COLUMNS, float("nan"))
    if bound is None:
        return out
    mine = set(res.seeds)
    common = [s for s in bound.seeds if s in mine and (ref is None or s in set(ref.seeds))]
    if not common:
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
    """Rows of mean, interval and paired ratio to :data:`REFERENCE`, ranked by ISEC per scenario."""
    by_key = {(r.policy, r.scenario): r for r in results}
    rows: list[dict[str, Any]] = []
    for scen in p.scenarios:
        ref = by_key.get((REFERENCE, scen))
        bound = by_key.get((BOUND, scen))
        scen_rows = []
        for spec in p.policies:
            res = by_key.get((spec.name, scen))
            if res is None:
                continue
            ref_metrics = None if ref is None else ref.metrics
            if ref is not None and res.kind == "reference" and set(res.seeds) <= set(ref.seeds):
                # a cached reference runs a subset of the seeds: pair on that subset
                ref_metrics = {m: _paired(ref, res.seeds, m) for m in ref.metrics}
            elif ref is not None and ref.seeds != res.seeds:
                raise ValueError(
                    f"{res.policy} and {REFERENCE} on {scen} ran different seeds: cannot pair them"
                )
            row: dict[str, Any] = {
                "policy": res.policy,
                "scenario": scen,
                "kind": res.kind,
                "privileged": res.privileged,
                "episodes": len(res.seeds),
            }
            stats = summarize(res.metrics, ref_metrics)
            row.update({c: stats.get(c, float("nan")) for c in summary_columns()})
            row.update(_regret(res, bound, ref))
            scen_rows.append(row)
        # the references (on their own seed subset) head their family, unranked
        scen_rows.sort(key=lambda r: (r["kind"] != "reference", r["isec_mean"], r["policy"]))
        rows.extend(scen_rows)
    examples = {k: r.example for k, r in by_key.items()}
    meta = _meta(p, list(by_key.values()), wall_s, started, cwd)
    per_episode = {k: r.metrics for k, r in by_key.items()}
    root = str(Path.cwd() if cwd is None else Path(cwd).resolve())
    return Leaderboard(rows=rows, examples=examples, meta=meta, per_episode=per_episode, root=root)


# ------------------------------------------------------------------------------ the record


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
            "path": spec.path,
            "settings": first[spec.name].describe,
        }
        for spec in p.policies
        if spec.name in first
    }
    failures = {f"{r.policy} on {r.scenario}": r.failures for r in results if r.failures}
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
        "reference": REFERENCE,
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
        "command": " ".join(sys.argv),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "versions": versions(),
    }
