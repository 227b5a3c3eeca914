"""Running a :class:`~alkyl_gym.leaderboard.planning.Plan`: one job per (policy, scenario),
each job one batched :func:`~alkyl_gym.evaluation.rollout` over all seeds, spread over a
backend (:mod:`alkyl_gym.backends`: a process pool by default, or Ray), then
:func:`~alkyl_gym.leaderboard.record.aggregate`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from alkyl_gym.backends import Backend, make_backend
from alkyl_gym.evaluation import Playback
from alkyl_gym.leaderboard.planning import SPLIT, Plan
from alkyl_gym.leaderboard.policies import PolicySpec, cached_episodes, make_policy
from alkyl_gym.leaderboard.record import JobResult, Leaderboard, aggregate
from alkyl_gym.scenarios import Scenario

DEFAULT_WORKERS = 2
#: A job: a policy, the scenario the env is given (a family or a path), the seeds, the
#: scenario's shown name and whether bars are shown (a cached row computing episodes).
#: (policy, the scenario given to the env: a family or a scenario read from a file, seeds,
#: the scenario's shown name, progress)
Job = tuple[PolicySpec, str | Scenario, tuple[int, ...], str, bool]


def _rollout(spec: PolicySpec, scenario: str | Scenario, seeds: Sequence[int]) -> tuple[Any, Any]:
    from alkyl_gym.env import AlkylationVectorEnv
    from alkyl_gym.evaluation import rollout

    env = AlkylationVectorEnv(num_envs=len(seeds), scenario=scenario, split=SPLIT)
    policy = make_policy(spec, env)
    return policy, rollout(policy, seeds=seeds, env=env)


def _shown(scenario: str | Scenario) -> str:
    """A scenario as a result names it: the family (or path) given, or a read scenario's name."""
    return scenario if isinstance(scenario, str) else scenario.name


def unstartable_seeds(scenario: str | Scenario, seeds: Sequence[int]) -> dict[int, str]:
    """The seeds of ``scenario``'s test split whose episode the env cannot start (no steady
    state holds the drawn initial temperature), with the reason."""
    from alkyl_gym.env import AlkylationEnv
    from alkyl_gym.physics.model import SteadyStateError

    env = AlkylationEnv(scenario=scenario, split=SPLIT)
    bad: dict[int, str] = {}
    for seed in seeds:
        try:
            env.reset(seed=int(seed))
        except SteadyStateError as err:
            bad[int(seed)] = str(err)
    return bad


def _describe(policy: Any) -> dict[str, Any]:
    """A controller's settings: its ``describe()``, or an agent's algorithm and window."""
    describe = getattr(policy, "describe", None)
    if callable(describe):
        return dict(describe())
    out: dict[str, Any] = {}
    model = getattr(policy, "model", None)
    if model is not None:
        out["algo"] = type(model).__name__
    if hasattr(policy, "history"):
        out["history"] = policy.history
    return out


def _example(result: Any, seed: int) -> dict[str, np.ndarray]:
    """The first episode of a rollout as the trajectory figure draws it (t = 0 first)."""
    n = int(result.length[0])
    tr = result.traces
    return {
        "seed": np.asarray(seed),
        "time": np.concatenate([[0.0], result.time[:n]]),
        "temperature": np.concatenate([[result.initial_temperature[0]], tr["temperature"][0, :n]]),
        "setpoint": np.concatenate([[tr["setpoint"][0, 0]], tr["setpoint"][0, :n]]),
        "coolant": np.concatenate([[result.initial_coolant[0]], tr["coolant"][0, :n]]),
    }


def run_job(
    spec: PolicySpec,
    scenario: str | Scenario,
    seeds: Sequence[int],
    name: str | None = None,
    progress: bool = True,
) -> JobResult:
    """Run ``spec`` on all ``seeds`` of ``scenario``'s test split in one batched rollout.

    ``name`` is the scenario's name in the result (default ``scenario``, which may be a path).
    Seeds the env cannot start are found (only when a reset fails), skipped and reported.
    ``progress``: a cached row that computes episodes shows its bar.
    """
    from alkyl_gym.metrics import episode_metrics
    from alkyl_gym.physics.model import SteadyStateError

    start = time.perf_counter()
    seeds = [int(s) for s in seeds]
    skipped: dict[int, str] = {}
    try:
        if spec.kind == "cached":
            return _cached_job(spec, scenario, seeds, start, name, progress)
        try:
            policy, result = _rollout(spec, scenario, seeds)
        except SteadyStateError:
            skipped = unstartable_seeds(scenario, seeds)
            kept = [s for s in seeds if s not in skipped]
            if not skipped or not kept:
                raise
            policy, result = _rollout(spec, scenario, kept)
    except Exception as err:
        raise RuntimeError(
            f"{spec.name} on {name or _shown(scenario)}: {type(err).__name__}: {err}"
        ) from err
    example = _example(result, result.seeds[0])
    return JobResult(
        policy=spec.name,
        kind=spec.kind,
        scenario=name or _shown(scenario),
        privileged=bool(getattr(policy, "uses_info", False)),
        seeds=list(result.seeds),
        metrics=episode_metrics(result),
        example=example,
        failures=[f for f in result.failure if f],
        describe=_describe(policy),
        wall_s=time.perf_counter() - start,
        skipped=skipped,
        ms_per_step=result.ms_per_step,
    )


def _cached_job(
    spec: PolicySpec,
    scenario: str | Scenario,
    seeds: list[int],
    start: float,
    name: str | None = None,
    progress: bool = True,
) -> JobResult:
    """A cached row on the seeds of ``seeds`` that its cache covers: the stored coolant
    sequences played back through the same rollout as every policy (all metrics), with the
    stored ISEC (the float64 replay) in place of the float32 playback's."""
    from alkyl_gym.env import AlkylationVectorEnv
    from alkyl_gym.evaluation import rollout
    from alkyl_gym.metrics import episode_metrics

    ref = cached_episodes(spec, scenario, seeds, progress)
    unsolved = dict(ref.unsolved)
    kept = [s for s in seeds if s in ref.coolant]
    if not kept:
        raise ValueError(f"{spec.name} on {scenario}: no cached episode solved: {unsolved}")
    env = AlkylationVectorEnv(num_envs=len(kept), scenario=scenario, split=SPLIT)
    policy = Playback([ref.coolant[s] for s in kept], env.config)
    result = rollout(policy, seeds=kept, env=env)
    metrics = episode_metrics(result)
    metrics["isec"] = np.array([float(ref.isec[s]) for s in kept])
    example = _example(result, kept[0])
    return JobResult(
        policy=spec.name,
        kind=spec.kind,
        scenario=name or _shown(scenario),
        privileged=ref.privileged,
        seeds=kept,
        metrics=metrics,
        example=example,
        failures=[f for f in result.failure if f],
        describe={
            "settings_sha256": ref.settings_sha256,
            **dict(ref.settings),
            **({"unsolved_seeds": {str(s): w for s, w in unsolved.items()}} if unsolved else {}),
            **({"uncached_seeds": len(ref.uncached)} if ref.uncached else {}),
        },
        wall_s=time.perf_counter() - start,
        skipped={},  # the cached row's own gaps, not the family's: the other rows keep them
        ms_per_step=ref.ms_per_step,
    )


def reused(p: Plan) -> dict[tuple[str, str], str]:
    """``{(policy, scenario): the policy whose row it takes}``: on a scenario read from a file,
    a policy registered ``same_on_files`` as another policy of the plan (a setting tuned per
    built-in family, which falls back to the base's there) is not run again."""
    names = {s.name for s in p.policies}
    files = {name for name, _ in p.files}
    return {
        (spec.name, scen): spec.same_on_files
        for spec in p.policies
        if spec.same_on_files in names and spec.same_on_files != spec.name
        for scen in p.scenarios
        if scen in files
    }


def _reuse(res: JobResult, spec: PolicySpec) -> JobResult:
    """``res`` (the base's row) as the row of ``spec``, labelled so in its settings."""
    return dataclasses.replace(
        res, policy=spec.name, kind=spec.kind, describe={"same_as": res.policy, **res.describe}
    )


def jobs_of(p: Plan, progress: bool = True) -> list[Job]:
    """The jobs of ``p`` (less those :func:`reused`), the longest first so that the last
    ones are short."""
    # agents (torch per step) and hard families first, so the last jobs are short ones
    order = {"stress": 0, "cascade": 1, "delayed": 2, "startup": 3, "uncertain": 4, "load": 5}
    skip = reused(p)
    jobs = [(spec, s) for spec in p.policies for s in p.scenarios if (spec.name, s) not in skip]
    # cached rows last: they read the cache (and compute only for a scenario it has not seen)
    jobs.sort(key=lambda j: (j[0].kind == "cached", j[0].kind != "agent", order.get(j[1], 9)))
    return [(spec, p.source(s), tuple(p.seeds), s, progress) for spec, s in jobs]


def run(
    p: Plan,
    workers: int = DEFAULT_WORKERS,
    progress: bool = True,
    on_result: Callable[[JobResult], None] | None = None,
    cwd: str | Path | None = None,
    backend: str | Backend = "process",
    address: str | None = None,
) -> Leaderboard:
    """Run every job of ``p`` and aggregate.

    The jobs run on ``backend`` (:mod:`alkyl_gym.backends`): ``"process"``, a pool of
    ``workers`` processes (1: in this process); ``"ray"``, one Ray task per job, on a local Ray
    with ``workers`` CPUs or on the cluster at ``address``; ``"serial"``; or a
    :class:`~alkyl_gym.backends.Backend` the caller made (and closes). The result does not
    depend on the backend. ``cwd``: the application's folder, whose git commit the record
    names (default: the current directory).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"`workers` must be a positive integer, got {workers!r}")
    from tqdm.auto import tqdm

    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    jobs = jobs_of(p, progress)
    results: list[JobResult] = []
    # no ETA: jobs differ by 100× in cost (agents and hard families first), so the rate of the
    # first jobs predicted 54:39 for an 80 s run
    bar = tqdm(
        total=len(jobs),
        desc="leaderboard",
        unit="job",
        disable=not progress,
        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} jobs [{elapsed}]{postfix}",
    )

    def done(res: JobResult) -> None:
        results.append(res)
        bar.set_postfix_str(f"{res.policy} on {res.scenario}")
        bar.update()
        if on_result is not None:
            on_result(res)

    try:
        with contextlib.ExitStack() as stack:
            if isinstance(backend, Backend):
                pool = backend
            else:
                pool = stack.enter_context(make_backend(backend, workers, address))
            for _, res in pool.imap_unordered(run_job, jobs):
                done(res)
    finally:
        bar.close()
    specs = {s.name: s for s in p.policies}
    by_key = {(r.policy, r.scenario): r for r in results}
    for (name, scen), base in reused(p).items():
        if (base, scen) in by_key:
            results.append(_reuse(by_key[(base, scen)], specs[name]))
    wall = time.perf_counter() - t0
    return aggregate(p, results, wall_s=wall, started=started, cwd=cwd)
