"""The leaderboard: every controller on the test split of every scenario family, scored, ranked
and written out.

:func:`plan` turns names into a validated :class:`Plan` (policies, scenario families, seeds),
:func:`run` executes it as one job per (policy, scenario), each job one batched
:func:`~alkyl_gym.evaluation.rollout` over all seeds, spread over a process pool, and
:func:`write` renders ``leaderboard.md``, ``leaderboard.csv``, ``leaderboard.json`` and the
plots atomically into a folder. ``evaluate.py`` is the command line over these three.

Every policy runs on the same test seeds (:func:`~alkyl_gym.scenarios.episode_seeds`), so
ratios to the reference controller (:data:`REFERENCE`, the tuned observer-PI) are paired
episode by episode (:mod:`alkyl_gym.metrics`).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import platform
import re
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, cast

import numpy as np

from alkyl_gym._util import ENV_ID, close_match, jsonable, pin_threads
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

#: The controller every ratio is taken against: the paper's observer-PI, tuned at dt = 10 s.
REFERENCE = "observer_pi"
#: The paper's controller with the paper's own tuning.
PAPER = "observer_pi_paper"
#: The clairvoyant bound (baselines/bound.py): every row's regret is its ISEC above it, paired
#: per episode on the bound's cached seed subset (baselines/reference_cache.py).
BOUND = "clairvoyant"
SPLIT = "test"
#: Seeds per (policy, family) of the default run: about 70 s for the five baselines and two
#: agents on two cores (a job is one batched rollout, so seeds are cheap); ``--episodes 2000``
#: gives the full statistics (docs/leaderboard.md).
DEFAULT_EPISODES = 300
DEFAULT_WORKERS = 2
QUICK_EPISODES = 3
QUICK_SCENARIOS = ("nominal", "load")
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
FILES = ("leaderboard.md", "leaderboard.csv", "leaderboard.json")


# ------------------------------------------------------------------------------ policies


@dataclass(frozen=True)
class PolicySpec:
    """How a worker process builds a policy: a baseline by name or an agent from its model path."""

    name: str
    kind: str  # "baseline", "agent" or "reference" (a cached per-episode result, see BOUND)
    path: str | None = None


def _baselines() -> list[str]:
    try:
        import baselines
    except ImportError:
        return []
    names = getattr(baselines, "available", None)
    if callable(names):
        return list(names())
    return list(getattr(baselines, "POLICIES", {}))


def _baselines_default() -> list[str]:
    """The baselines of a default run: all but those registered as expensive."""
    try:
        import baselines
    except ImportError:
        return []
    try:
        return list(baselines.available(include_expensive=False))
    except TypeError:  # a registry without the flag
        return _baselines()


def _shipped_agents() -> dict[str, Path]:
    try:
        import agents
    except ImportError:
        return {}
    shipped = getattr(agents, "shipped_agents", None)
    return dict(shipped()) if callable(shipped) else {}


def _references() -> list[str]:
    try:
        from baselines import reference_cache
    except ImportError:
        return []
    return list(reference_cache.known_references())


def known_policies() -> dict[str, PolicySpec]:
    """Every policy the leaderboard knows by name: the baselines, the shipped agents, then the
    cached references (the clairvoyant bound)."""
    known = {name: PolicySpec(name, "baseline") for name in _baselines()}
    for name, path in _shipped_agents().items():
        known.setdefault(name, PolicySpec(name, "agent", str(path)))
    for name in _references():
        spec = known.get(name)
        if spec is None or (spec.kind == "baseline" and name not in _baselines_default()):
            # an expensive baseline (NMPC) that has a cache is scored from it
            known[name] = PolicySpec(name, "reference")
    return known


def _load_agent(path: str | Path) -> Any:
    import agents

    return agents.load_policy(Path(path))


def _check_agent(spec: PolicySpec) -> None:
    """Load an agent once up front, so a corrupt file fails before an hour of rollouts."""
    try:
        _load_agent(cast(str, spec.path))  # an agent spec always has a path
    except FileNotFoundError as err:
        raise FileNotFoundError(f"policy {spec.name!r}: no model at {spec.path}: {err}") from None
    except Exception as err:
        raise ValueError(
            f"policy {spec.name!r}: cannot load the model at {spec.path}: {err}"
        ) from None


def _agent_label(path: Path) -> str:
    """A run's name from its folder or model file: ``runs/sac_load_s0/best/model.zip`` is
    ``sac_load_s0_best``."""
    folder = path.resolve()
    if folder.is_file():
        folder = folder.parent
    if folder.name == "best":
        return f"{folder.parent.name}_best"
    return folder.name


def resolve_policies(names: Sequence[str] | None = None) -> list[PolicySpec]:
    """The policies ``names`` refer to (all known ones for ``None``), the reference first.

    A name is a baseline (``baselines.available()``), a shipped agent (``agents.shipped_agents()``)
    or a path to a saved model or run folder. The reference :data:`REFERENCE` is always included,
    since every ratio needs it. Agents are loaded once here to check them.

    Raises:
        ValueError: an unknown name (listing the known ones) or a model that does not load.
        FileNotFoundError: a path that does not exist.
    """
    known = known_policies()
    if names is None:
        # expensive baselines (NMPC: seconds per episode) are scored only when named
        cheap = set(_baselines_default())
        names = [n for n, s in known.items() if s.kind != "baseline" or n in cheap]
    specs: list[PolicySpec] = []
    for name in names:
        if name in known:
            spec = known[name]
        elif Path(name).is_file() and Path(name).suffix != ".zip":
            raise ValueError(
                f"policy {name!r} is a file but not a saved model: give a run folder or its "
                "model.zip (or a name: see --help)"
            )
        elif Path(name).exists():
            spec = PolicySpec(_agent_label(Path(name)), "agent", str(name))
        elif os.sep in name or name.endswith((".zip", ".pt", ".pkl")):
            raise FileNotFoundError(f"no model file or run folder at {name!r}")
        else:
            close = close_match(name, known)
            hint = f"did you mean {close!r}? " if close else ""
            raise ValueError(
                f"unknown policy {name!r}; {hint}known: {', '.join(known) or '(none)'} "
                "(or a path to a saved model or run folder)"
            )
        if spec.name in {s.name for s in specs}:
            continue
        specs.append(spec)
    if REFERENCE in known and REFERENCE not in {s.name for s in specs}:
        specs.insert(0, known[REFERENCE])
    if BOUND in known and BOUND not in {s.name for s in specs}:
        specs.append(known[BOUND])  # every regret needs it
    specs.sort(key=lambda s: s.name != REFERENCE)
    for spec in specs:
        if spec.kind == "agent":
            _check_agent(spec)
    return specs


def make_policy(spec: PolicySpec, env: Any) -> Any:
    """Build the policy of ``spec`` for ``env`` (a baseline reads the env's config and nominal plant)."""
    if spec.kind == "baseline":
        import baselines

        return baselines.make_policy(spec.name, env)
    return _load_agent(cast(str, spec.path))  # an agent spec always has a path


# ------------------------------------------------------------------------------ scenarios


def resolve_scenarios(names: Sequence[str] | None = None) -> list[str]:
    """The scenario families ``names`` (all built-in families for ``None``), checked.

    Raises:
        ValueError: an unknown family, listing the known ones.
        FileNotFoundError: a scenario file that does not exist.
    """
    return list(_scenario_sources(names))


def scenario_name(name: str) -> str:
    """``name`` as it may appear in a file name: letters, digits, ``_``, ``-`` and ``.`` only."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._-")
    return safe or "scenario"


def _scenario_sources(names: Sequence[str] | None) -> dict[str, str]:
    """``{shown name: what the env is given}`` for ``names``: a family is shown as itself, a
    scenario file by its ``name`` field, sanitised (:func:`scenario_name`) and made unique, so
    that a path never ends up in a column or an output file name."""
    from alkyl_gym.scenarios import FILE_SUFFIXES, SCENARIO_FAMILIES, resolve_scenario

    if names is None:
        return {name: name for name in SCENARIO_FAMILIES}
    out: dict[str, str] = {}
    for source in names:
        if source in out.values():
            continue
        scen = resolve_scenario(source, split=SPLIT)
        is_file = str(source).lower().endswith(FILE_SUFFIXES)
        base = scenario_name(scen.name if is_file else str(source))
        label, k = base, 1
        while label in out or (label in SCENARIO_FAMILIES and label != source):
            k += 1
            label = f"{base}_{k}"
        out[label] = source
    return out


def scenario_record(name: str) -> dict[str, Any]:
    """The test split's full spec and a short hash of it, which changes whenever the spec does."""
    from alkyl_gym.scenarios import resolve_scenario

    spec = resolve_scenario(name, split=SPLIT).to_dict()
    blob = json.dumps(spec, sort_keys=True, default=str).encode()
    return {"sha256": hashlib.sha256(blob).hexdigest()[:16], "spec": spec}


# ------------------------------------------------------------------------------ the plan


@dataclass(frozen=True)
class Plan:
    """What :func:`run` runs: every policy on every scenario's test split, on ``seeds``."""

    policies: tuple[PolicySpec, ...]
    scenarios: tuple[str, ...]  # the names shown (a family, or a scenario file's name)
    seeds: tuple[int, ...]
    #: (shown name, path) of the scenarios read from a file
    files: tuple[tuple[str, str], ...] = ()

    def source(self, scenario: str) -> str:
        """What the env is given for the scenario shown as ``scenario``: a family or a path."""
        return dict(self.files).get(scenario, scenario)


def plan(
    policies: Sequence[str] | None = None,
    scenarios: Sequence[str] | None = None,
    episodes: int | None = None,
    quick: bool = False,
) -> Plan:
    """A validated :class:`Plan`. ``quick``: few episodes of :data:`QUICK_SCENARIOS` unless given.

    Raises:
        ValueError: an unknown policy or scenario, a model that does not load, ``episodes < 1``.
        FileNotFoundError: a model or scenario path that does not exist.
    """
    from alkyl_gym.scenarios import episode_seeds

    if episodes is None:
        episodes = QUICK_EPISODES if quick else DEFAULT_EPISODES
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"`episodes` must be a positive integer, got {episodes!r}")
    if scenarios is None and quick:
        scenarios = QUICK_SCENARIOS
    scen = _scenario_sources(scenarios)
    files = tuple((name, src) for name, src in scen.items() if name != src)
    specs = resolve_policies(policies)
    return Plan(tuple(specs), tuple(scen), tuple(episode_seeds(SPLIT, episodes)), files)


# ------------------------------------------------------------------------------ running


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


#: How often a worker checks that the process that started it is still alive [s].
WATCHDOG_PERIOD = 0.5


def _exit_with_parent(parent: int) -> None:
    """Exit this process as soon as ``parent`` is gone (its children are re-parented then).

    A killed ``evaluate.py`` (SIGKILL, or ``timeout``'s SIGTERM) runs no cleanup, and its
    workers would go on running their jobs for minutes, blocked on a pipe nobody reads.
    Polling ``getppid`` covers every way the parent dies, on every POSIX system.
    """
    while os.getppid() == parent:
        time.sleep(WATCHDOG_PERIOD)
    os._exit(1)


def _worker_init(parent: int | None = None) -> None:
    if parent is not None:
        import threading

        threading.Thread(
            target=_exit_with_parent, args=(parent,), name="parent-watchdog", daemon=True
        ).start()
    # the pool parallelises over jobs: one thread each keeps two workers on two cores
    pin_threads(1, 1)


def _rollout(spec: PolicySpec, scenario: str, seeds: Sequence[int]) -> tuple[Any, Any]:
    from alkyl_gym.env import AlkylationVectorEnv
    from alkyl_gym.evaluation import rollout

    env = AlkylationVectorEnv(num_envs=len(seeds), scenario=scenario, split=SPLIT)
    policy = make_policy(spec, env)
    return policy, rollout(policy, seeds=seeds, env=env)


def unstartable_seeds(scenario: str, seeds: Sequence[int]) -> dict[int, str]:
    """The seeds of ``scenario``'s test split whose episode the env cannot start (no steady
    state holds the drawn initial temperature), with the reason."""
    from alkyl_gym.env import AlkylationEnv
    from alkyl_gym.model import SteadyStateError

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
    spec: PolicySpec, scenario: str, seeds: Sequence[int], name: str | None = None
) -> JobResult:
    """Run ``spec`` on all ``seeds`` of ``scenario``'s test split in one batched rollout.

    ``name`` is the scenario's name in the result (default ``scenario``, which may be a path).
    Seeds the env cannot start are found (only when a reset fails), skipped and reported.
    """
    from alkyl_gym.metrics import episode_metrics
    from alkyl_gym.model import SteadyStateError

    start = time.perf_counter()
    seeds = [int(s) for s in seeds]
    skipped: dict[int, str] = {}
    try:
        if spec.kind == "reference":
            return _reference_job(spec, scenario, seeds, start, name)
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
            f"{spec.name} on {name or scenario}: {type(err).__name__}: {err}"
        ) from err
    example = _example(result, result.seeds[0])
    return JobResult(
        policy=spec.name,
        kind=spec.kind,
        scenario=name or scenario,
        privileged=bool(getattr(policy, "uses_info", False)),
        seeds=list(result.seeds),
        metrics=episode_metrics(result),
        example=example,
        failures=[f for f in result.failure if f],
        describe=_describe(policy),
        wall_s=time.perf_counter() - start,
        skipped=skipped,
    )


def _reference_job(
    spec: PolicySpec, scenario: str, seeds: list[int], start: float, name: str | None = None
) -> JobResult:
    """A cached reference on the seeds of ``seeds`` that its cache covers: the stored coolant
    sequences played back through the same rollout as every policy (all metrics), with the
    stored ISEC (the float64 replay) in place of the float32 playback's."""
    from alkyl_gym.env import AlkylationVectorEnv
    from alkyl_gym.evaluation import rollout
    from alkyl_gym.metrics import episode_metrics
    from baselines import reference_cache as rc

    ref = rc.get_reference(spec.name)
    covered = set(rc.cache_seeds(scenario=scenario))
    subset = [s for s in seeds if s in covered]
    if not subset:
        raise ValueError(
            f"none of the seeds is in the {spec.name} cache ({rc.CACHE_EPISODES} seeds)"
        )
    try:
        results = rc.lookup(ref, scenario, subset)
    except ImportError as err:  # computing needs the optional extra; reading the cache does not
        raise RuntimeError(
            f"{spec.name} on {scenario}: not in the shipped cache, and computing it needs "
            f"{err.name or 'casadi'} (pip install -e '.[optimal]')"
        ) from err
    unsolved = {s: why for s, r in results.items() if (why := rc.unsolved(r))}
    kept = [s for s in subset if s not in unsolved]
    if not kept:
        raise ValueError(f"{spec.name} on {scenario}: no cached episode solved: {unsolved}")
    env = AlkylationVectorEnv(num_envs=len(kept), scenario=scenario, split=SPLIT)
    policy = rc.Playback([results[s]["coolant"] for s in kept], env.config)
    result = rollout(policy, seeds=kept, env=env)
    metrics = episode_metrics(result)
    metrics["isec"] = np.array([float(results[s]["isec"]) for s in kept])
    example = _example(result, kept[0])
    return JobResult(
        policy=spec.name,
        kind=spec.kind,
        scenario=name or scenario,
        privileged=ref.privileged,
        seeds=kept,
        metrics=metrics,
        example=example,
        failures=[f for f in result.failure if f],
        describe={
            "settings_sha256": ref.sha256,
            **dict(ref.settings),
            **({"unsolved_seeds": {str(s): w for s, w in unsolved.items()}} if unsolved else {}),
        },
        wall_s=time.perf_counter() - start,
        skipped={},  # the reference's own gaps, not the family's: the other rows keep them
    )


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

    def row(self, policy: str, scenario: str) -> dict[str, Any]:
        for r in self.rows:
            if r["policy"] == policy and r["scenario"] == scenario:
                return r
        raise KeyError(f"no row for policy {policy!r} on {scenario!r}")


def _jobs(p: Plan) -> list[tuple[PolicySpec, str]]:
    # agents (torch per step) and hard families first, so the last jobs are short ones
    order = {"stress": 0, "cascade": 1, "delayed": 2, "startup": 3, "uncertain": 4, "load": 5}
    jobs = [(spec, s) for spec in p.policies for s in p.scenarios]
    # references last: they read the cache (and compute only for a scenario it has not seen)
    return sorted(
        jobs, key=lambda j: (j[0].kind == "reference", j[0].kind != "agent", order.get(j[1], 9))
    )


def run(
    p: Plan,
    workers: int = DEFAULT_WORKERS,
    progress: bool = True,
    on_result: Callable[[JobResult], None] | None = None,
) -> Leaderboard:
    """Run every job of ``p`` (``workers`` processes; 1: in this process) and aggregate."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"`workers` must be a positive integer, got {workers!r}")
    from tqdm.auto import tqdm

    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    jobs = _jobs(p)
    results: list[JobResult] = []
    # no ETA: jobs differ by 100× in cost (agents and hard families first), so the rate of the
    # first jobs predicted 54:39 for an 80 s run
    bar = tqdm(
        total=len(jobs), desc="leaderboard", unit="job", disable=not progress,
        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} jobs [{elapsed}]{postfix}",
    )  # fmt: skip

    def done(res: JobResult) -> None:
        results.append(res)
        bar.set_postfix_str(f"{res.policy} on {res.scenario}")
        bar.update()
        if on_result is not None:
            on_result(res)

    try:
        if workers == 1 or len(jobs) == 1:
            for spec, scen in jobs:
                done(run_job(spec, p.source(scen), p.seeds, scen))
        else:
            import multiprocessing as mp

            # spawn: numba's thread pool and torch are not fork-safe; kernels are cached on disk
            pool = ProcessPoolExecutor(
                max_workers=min(workers, len(jobs)),
                mp_context=mp.get_context("spawn"),
                initializer=_worker_init,
                initargs=(os.getpid(),),
            )
            try:
                futures = [pool.submit(run_job, spec, p.source(s), p.seeds, s) for spec, s in jobs]
                for fut in as_completed(futures):
                    done(fut.result())
            except BaseException:
                # an error or an interrupt: drop the queued jobs and stop the running ones now
                # rather than wait minutes for them
                _stop_workers(pool)
                raise
            finally:
                pool.shutdown(wait=True, cancel_futures=True)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    return aggregate(p, results, wall_s=wall, started=started)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued jobs of ``pool`` and terminate its workers."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if callable(terminate):
        terminate()
        return
    # before Python 3.14 only the private table knows them (and shutdown() clears it)
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.terminate()


def aggregate(
    p: Plan,
    results: Iterable[JobResult],
    *,
    wall_s: float = float("nan"),
    started: datetime | None = None,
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
    meta = _meta(p, list(by_key.values()), wall_s, started)
    per_episode = {k: r.metrics for k, r in by_key.items()}
    return Leaderboard(rows=rows, examples=examples, meta=meta, per_episode=per_episode)


# ------------------------------------------------------------------------------ the record


def _meta(
    p: Plan, results: list[JobResult], wall_s: float, started: datetime | None
) -> dict[str, Any]:
    import alkyl_gym
    from alkyl_gym.env import EnvConfig

    dirty = modified_files()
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
        "git_commit": git_commit(),
        "git_dirty": None if dirty is None else bool(dirty),
        "started_utc": None if started is None else started.isoformat(timespec="seconds"),
        "wall_time_s": round(wall_s, 2) if math.isfinite(wall_s) else None,
        "job_time_s": round(sum(r.wall_s for r in results), 2),
        "command": " ".join(sys.argv),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "versions": versions(),
    }


# ------------------------------------------------------------------------------ rendering


def _fmt(x: float, ratio: bool = False, like: float | None = None) -> str:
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


def _ci(row: dict[str, Any], metric: str, ratio: bool = False) -> str:
    """``value [low, high]`` of ``metric``'s mean, or of its ratio to the reference."""
    col = f"{metric}_ratio" if ratio else f"{metric}_mean"
    low = f"{metric}_ratio_ci_low" if ratio else f"{metric}_ci_low"
    high = f"{metric}_ratio_ci_high" if ratio else f"{metric}_ci_high"
    v = row[col]
    return f"{_fmt(v, ratio)} [{_fmt(row[low], ratio, v)}, {_fmt(row[high], ratio, v)}]"


def _shown_path(path: str) -> str:
    """``path`` relative to the repository when it lies inside it (the table reads the same on
    every checkout)."""
    root = Path(__file__).resolve().parents[1]
    try:
        return str(Path(path).resolve().relative_to(root))
    except ValueError:
        return path


def _setting(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return "(" + ", ".join(f"{k}={_setting(x)}" for k, x in v.items()) + ")"
    return str(v)


def _regret_ci(row: dict[str, Any]) -> str:
    """``regret [low, high]`` of a row, ``–`` without a bound."""
    v = row.get("regret_mean", float("nan"))
    if v is None or not math.isfinite(v):
        return "–"
    return (
        f"{_fmt(v)} [{_fmt(row['regret_ci_low'], like=v)}, {_fmt(row['regret_ci_high'], like=v)}]"
    )


def _headroom(row: dict[str, Any]) -> str:
    """The share of the reference's headroom a row closes, in percent with its interval."""
    v = row.get("headroom_closed", float("nan"))
    if (
        v is None
        or not math.isfinite(v)
        or row["policy"] == REFERENCE
        or row["kind"] == "reference"
    ):
        return "–"
    lo, hi = row["headroom_closed_ci_low"], row["headroom_closed_ci_high"]
    return f"{100 * v:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _bound_note(lb: Leaderboard) -> list[str]:
    """The paragraph on the bound and regret (empty without a bound row)."""
    rows = [r for r in lb.rows if r["policy"] == BOUND]
    if not rows:
        return []
    n = max(int(r["episodes"]) for r in rows)
    # a family with fewer episodes: seeds the solver did not converge on (in the cache's record)
    gaps = ", ".join(f"{r['scenario']} ({r['episodes']})" for r in rows if r["episodes"] < n)
    return [
        f"`{BOUND} †` is the least ISEC each episode admits: the coolant sequence optimised "
        "knowing the true plant and every disturbance in advance (direct collocation + IPOPT, "
        "`baselines/bound.py`), computed once for the first "
        f"{n} test seeds of each family and cached (`baselines/data/`). **Regret** is a "
        "controller's ISEC minus the bound, paired episode by episode on those seeds (95 % "
        f"bootstrap interval); **headroom closed** is 1 − regret / {REFERENCE}'s regret (paired "
        "interval): 0 % is the tuned observer-PI, 100 % the optimum."
        + (f" Fewer solved episodes in the cache for: {gaps}." if gaps else ""),
        "",
    ]


def _label(row: dict[str, Any]) -> str:
    return f"{row['policy']} †" if row["privileged"] else row["policy"]


def _verdict(lb: Leaderboard, scen: str) -> dict[str, Any]:
    """The best agent on ``scen`` against the observer-PI: wins when the whole interval of the
    paired ISEC ratio lies below 1, loses when it lies above, a tie otherwise."""
    rows = [r for r in lb.rows if r["scenario"] == scen]
    agents = [r for r in rows if r["kind"] == "agent"]
    fair = [r for r in rows if not r["privileged"]]
    best = min(fair, key=lambda r: r["isec_mean"]) if fair else None
    out: dict[str, Any] = {"scenario": scen, "best": best, "agent": None, "verdict": None}
    if not agents:
        return out
    agent = min(agents, key=lambda r: r["isec_mean"])
    out["agent"] = agent
    lo, hi = agent["isec_ratio_ci_low"], agent["isec_ratio_ci_high"]
    if not (math.isfinite(lo) and math.isfinite(hi)):
        out["verdict"] = "no reference"
    elif hi < 1.0:
        out["verdict"] = "RL wins"
    elif lo > 1.0:
        out["verdict"] = "RL loses"
    else:
        out["verdict"] = "tie"
    paper = lb.per_episode.get((PAPER, scen))
    if paper is not None:
        est = paired_ratio(lb.per_episode[(agent["policy"], scen)]["isec"], paper["isec"])
        out["vs_paper"] = est
    return out


def to_markdown(lb: Leaderboard) -> str:
    """``leaderboard.md``: who wins per family, the ISEC ratio matrix and a table per family."""
    m = lb.meta
    scenarios = list(m["scenarios"])
    seeds = m["seeds"]
    lines = [
        f"# Leaderboard: {m['env_id']}, test splits",
        "",
        f"{m['episodes']} episodes per policy and family (test seeds {seeds[0]}–{seeds[-1]}, the "
        f"same for every policy), commit `{(m['git_commit'] or 'unknown')[:10]}`"
        f"{' (with uncommitted changes)' if m['git_dirty'] else ''}, {m['started_utc'] or ''}, "
        f"wall time {_fmt(m['wall_time_s'] or float('nan'))} s on {m['cpu_count']} cores.",
        "",
        "ISEC is the paper's index (∫ (T − T_ref)² dt + ρ Σ Δu² dt, plus the termination "
        "penalty), lower is better. Intervals are 95 % bootstrap intervals over episodes; "
        f"`× {REFERENCE}` is the ratio of mean ISEC to the tuned observer-PI on the same seeds "
        "(paired bootstrap). † marks a privileged controller that reads the true state and heat "
        "generation: a bound on what is reachable, not a competitor.",
        "",
        *_bound_note(lb),
        "## Who wins",
        "",
    ]
    has_agents = any(r["kind"] == "agent" for r in lb.rows)
    if has_agents:
        lines += [
            f"| family | best RL agent | its ISEC | × {REFERENCE} | × {PAPER} | verdict | "
            f"its regret | headroom closed | {REFERENCE}'s regret | best non-privileged |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
    else:
        lines += [
            f"| family | best non-privileged | its ISEC | × {REFERENCE} | its regret | "
            f"headroom closed | {REFERENCE}'s regret |",
            "|---|---|---|---|---|---|---|",
        ]
    sentences = []
    for scen in scenarios:
        v = _verdict(lb, scen)
        best = v["best"]
        best_txt = "–" if best is None else f"{best['policy']} ({_fmt(best['isec_mean'])})"
        ref_row = next(
            (r for r in lb.rows if r["scenario"] == scen and r["policy"] == REFERENCE), None
        )
        ref_regret = "–" if ref_row is None else _regret_ci(ref_row)
        if not has_agents:
            if best is not None:
                lines.append(
                    f"| {scen} | {best['policy']} | {_ci(best, 'isec')} | "
                    f"{_ci(best, 'isec', True)} | {_regret_ci(best)} | {_headroom(best)} | "
                    f"{ref_regret} |"
                )
            continue
        a = v["agent"]
        if a is None:
            lines.append(
                f"| {scen} | – | – | – | – | no agent | – | – | {ref_regret} | {best_txt} |"
            )
            continue
        vp = v.get("vs_paper")
        vp_txt = (
            "–"
            if vp is None
            else f"{_fmt(vp.value, True)} [{_fmt(vp.ci_low, True, vp.value)}, "
            f"{_fmt(vp.ci_high, True, vp.value)}]"
        )
        lines.append(
            f"| {scen} | {a['policy']} | {_ci(a, 'isec')} | {_ci(a, 'isec', True)} | "
            f"{vp_txt} | **{v['verdict']}** | {_regret_ci(a)} | {_headroom(a)} | {ref_regret} | "
            f"{best_txt} |"
        )
        ref = next((r for r in lb.rows if r["scenario"] == scen and r["policy"] == REFERENCE), None)
        ref_txt = "" if ref is None else f" against {_fmt(ref['isec_mean'])} for {REFERENCE}"
        how = {
            "RL wins": "RL wins",
            "RL loses": "RL loses",
            "tie": "no clear winner (the interval spans 1)",
        }.get(v["verdict"], v["verdict"])
        paper_txt = (
            ""
            if vp is None
            else f" Against the paper's own tuning ({PAPER}) it scores {_fmt(vp.value, True)}× "
            f"({_fmt(vp.ci_low, True, vp.value)}–{_fmt(vp.ci_high, True, vp.value)})."
        )
        sentences.append(
            f"- **{scen}**: {how}. The best agent, {a['policy']}, scores ISEC "
            f"{_fmt(a['isec_mean'])}{ref_txt}: {_fmt(a['isec_ratio'], True)}× "
            f"(95 % CI {_fmt(a['isec_ratio_ci_low'], True, a['isec_ratio'])}–"
            f"{_fmt(a['isec_ratio_ci_high'], True, a['isec_ratio'])})."
            f"{paper_txt}"
        )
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
    lines += [
        "",
        note,
        "",
        f"## ISEC relative to {REFERENCE} (lower is better)",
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
            cells.append(_ci(r, "isec", True))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "## Per family"]
    for scen in scenarios:
        rec = m["scenarios"][scen]
        desc = rec["spec"].get("description", "")
        lines += [
            "",
            f"### {scen}",
            "",
            *([desc, ""] if desc else []),
            f"| # | policy | ISEC [K² s] | × {REFERENCE} | regret [K² s] | headroom closed | "
            "IAE [K s] | max abs error [K] | time in ±1 K | settling [s] | saturated | terminated |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        rank = 0
        for r in (r for r in lb.rows if r["scenario"] == scen):
            if r["kind"] == "reference":  # on its own seed subset: not ranked
                shown = f"– | {_label(r)} ({r['episodes']} episodes)"
            else:
                rank += 1
                shown = f"{rank} | {_label(r)}"
            lines.append(
                f"| {shown} | {_ci(r, 'isec')} | {_ci(r, 'isec', True)} | "
                f"{_regret_ci(r)} | {_headroom(r)} | "
                f"{_fmt(r['iae_mean'])} | {_fmt(r['max_abs_error_mean'])} | "
                f"{100 * r['time_in_band_mean']:.0f} % | {_fmt(r['settling_time_mean'])} | "
                f"{100 * r['saturated_mean']:.0f} % | {100 * r['terminated_mean']:.0f} % |"
            )
    lines += ["", "## Controllers", "", "| policy | kind | settings |", "|---|---|---|"]
    for name, rec in m["policies"].items():
        kind = rec["kind"] + (", privileged †" if rec["privileged"] else "")
        settings = ", ".join(f"{k}={_setting(v)}" for k, v in (rec["settings"] or {}).items())
        if rec.get("path"):
            settings = f"`{_shown_path(rec['path'])}`" + (f"; {settings}" if settings else "")
        lines.append(f"| {name} | {kind} | {settings or '–'} |")
    if m.get("skipped_seeds"):
        lines += ["", "Seeds skipped for every policy (the env cannot start their episode):", ""]
        lines += [
            f"- {scen}: " + "; ".join(f"{seed} ({why})" for seed, why in seeds_.items())
            for scen, seeds_ in m["skipped_seeds"].items()
        ]
    if m.get("integrator_failures"):
        lines += ["", "Integrator failures (episodes cut short):", ""]
        lines += [f"- {k}: {len(v)}× {v[0]}" for k, v in m["integrator_failures"].items()]
    lines += [
        "",
        "Columns other than ISEC are episode means. Settling: the time after which |T − T_ref| "
        "stays within 0.5 K (the episode length if it never does). Definitions: "
        "`alkyl_gym/metrics.py`; the full record (seeds, scenario specs, controller settings, versions, commit): "
        "`leaderboard.json`.",
        "",
    ]
    return "\n".join(lines)


def to_json(lb: Leaderboard) -> str:
    """``leaderboard.json``: ``{"meta": ..., "columns": [...], "rows": [...]}``; NaN is ``null``."""
    doc = {"meta": lb.meta, "columns": list(COLUMNS), "rows": lb.rows}
    return json.dumps(jsonable(doc), indent=1, allow_nan=False) + "\n"


def to_csv(lb: Leaderboard) -> str:
    """``leaderboard.csv``: one row per (policy, scenario), the columns of :data:`COLUMNS`."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
    writer.writeheader()
    for r in lb.rows:
        writer.writerow({c: r[c] for c in COLUMNS})
    return buf.getvalue()


# ------------------------------------------------------------------------------ writing


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _umask()


def _stage(path: Path, data: bytes, staged: list[tuple[Path, Path]]) -> None:
    """Write ``data`` to a temporary file beside ``path``, recorded in ``staged`` (temporary,
    final) before a byte is written, so that the caller can always clean it up."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    staged.append((Path(tmp), path))
    with os.fdopen(fd, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give it an ordinary file's mode


def _is_output(name: str) -> bool:
    """Whether ``name`` is a file that :func:`write` writes (the tables or a figure)."""
    return (
        name in FILES
        or name == "isec_ratio.png"
        or (name.startswith("trajectories_") and name.endswith(".png"))
    )


def _is_staged(name: str) -> bool:
    """Whether ``name`` is one of :func:`_stage`'s temporaries (``.<output>.<random>.tmp``)."""
    return (
        name.startswith(".") and name.endswith(".tmp") and _is_output(name[1:-4].rsplit(".", 1)[0])
    )


def write(lb: Leaderboard, out: str | Path, plots: bool = True) -> list[Path]:
    """Write the leaderboard files (and the plots) into ``out``, atomically.

    Everything is rendered and staged in temporary files in ``out`` first; only when all of them
    are complete are they moved over the old ones (``os.replace``), so an interrupted or failed
    run leaves the previous leaderboard as it was. The run owns the leaderboard's files in
    ``out``: temporaries left by a killed run are removed first, and the tables and figures of
    an earlier run that this one does not write (another family's figure; the figures, with
    ``plots=False``) after, so the folder never mixes two runs. Other files are left alone.
    Returns the paths written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.iterdir():
        if _is_staged(stale.name) and stale.is_file():
            with contextlib.suppress(OSError):
                stale.unlink()
    staged: list[tuple[Path, Path]] = []
    try:
        texts = {"leaderboard.md": to_markdown(lb), "leaderboard.csv": to_csv(lb)}
        texts["leaderboard.json"] = to_json(lb)
        for name, text in texts.items():
            _stage(out / name, text.encode(), staged)
        if plots:
            from alkyl_gym import leaderboard_plots

            for name, png in leaderboard_plots.render_all(lb).items():
                _stage(out / name, png, staged)
    except BaseException:
        for tmp, _ in staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise
    for tmp, final in staged:
        os.replace(tmp, final)
    written = {final.name for _, final in staged}
    for old in out.iterdir():
        if _is_output(old.name) and old.name not in written and old.is_file():
            with contextlib.suppress(OSError):
                old.unlink()
    return [final for _, final in staged]
