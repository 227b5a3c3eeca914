"""The cached rows: which expensive leaderboard rows are scored from the cache, how the
leaderboard reads them, and the command that builds the cache.

The clairvoyant bound (:mod:`baselines.bound`) and the NMPC rows (:mod:`baselines.nmpc`, run
through :func:`baselines.registry.make_policy`) as :class:`~baselines.cache.CachedRow` objects
(:func:`known_rows`), registered with the leaderboard by :func:`register_cached_rows` and read
by it through :func:`leaderboard_episodes`.

Build (or complete) a cache, here, on a process pool or on Ray (one job per chunk of episodes,
the same results)::

    python -m baselines.cached_rows --row clairvoyant --shipped --backend process --workers 2
    python -m baselines.cached_rows --row nmpc --backend ray [--address auto]
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from alkyl_gym.backends import BACKENDS, make_backend
from alkyl_gym.leaderboard.policies import CachedEpisodes
from alkyl_gym.scenarios import Scenario
from baselines import bound
from baselines.cache import (
    CACHE_EPISODES,
    DEFAULT_CHUNK,
    SHIPPED_DIR,
    CachedRow,
    cache_seeds,
    cached,
    isec_by_seed,
    lookup,
    unsolved,
)

#: The leaderboard row of the non-privileged NMPC.
NMPC = "nmpc"
#: Bumped whenever the NMPC's code changes its actions (part of the cache key).
NMPC_METHOD_VERSION = 2


def bound_result(settings: bound.BoundSettings, scenario: Scenario, seed: int) -> dict[str, Any]:
    """The bound of one test episode of ``scenario``: what the cache stores."""
    return bound.solve_episode(bound.episode_data(scenario, seed), settings)


def bound_row(settings: bound.BoundSettings | None = None) -> CachedRow:
    """The clairvoyant bound as a cached row (its results cached per episode, keyed by these
    settings)."""
    default = settings is None
    settings = settings or bound.BoundSettings()
    return CachedRow(
        bound.NAME,
        {"method_version": bound.METHOD_VERSION, **settings.to_dict()},
        functools.partial(bound_result, settings),
        privileged=True,
        failures=(bound.BoundError,),
        description="the least ISEC of the episode, knowing the true plant and every "
        "disturbance in advance (direct collocation + IPOPT; baselines/bound/)",
        rebuild=bound_row if default else None,
    )


def episode_result(policy_name: str, scenario: Any, seed: int) -> dict[str, Any]:
    """One test episode of ``scenario`` driven by baseline ``policy_name``: what the cache
    stores (the leaderboard's ISEC, the requested coolant to play back, the failures)."""
    from alkyl_gym.env import AlkylationVectorEnv
    from alkyl_gym.evaluation import rollout
    from alkyl_gym.metrics import episode_metrics
    from baselines.registry import make_policy

    env = AlkylationVectorEnv(num_envs=1, scenario=scenario, split="test")
    policy = make_policy(policy_name, env)
    t0 = time.perf_counter()
    ro = rollout(policy, seeds=[int(seed)], env=env)
    wall = time.perf_counter() - t0
    n = int(ro.length[0])
    u = ro.traces["coolant_requested"][0, :n]
    # an episode that ended early is played back to its end with the last request held
    coolant = np.concatenate([u, np.full(env.config.n_steps - n, u[-1])])
    stats = getattr(policy, "stats", {})
    return {
        "isec": float(episode_metrics(ro)["isec"][0]),
        "coolant": coolant.tolist(),
        "solver_failures": int(stats.get("failures", 0)),
        "estimator_failures": int(stats.get("estimator_failures", 0)),
        "ms_per_step": round(1e3 * wall / max(n, 1), 3),
        "describe": policy.describe(),
    }


def _nmpc_row(
    name: str, privileged: bool, description: str, extra: dict[str, Any] | None = None
) -> CachedRow:
    from baselines.registry import make_policy, per_family_settings, tuned_defaults

    base = name.split("@")[0]
    settings: dict[str, Any] = {
        "method_version": NMPC_METHOD_VERSION,
        "policy": name,
        "describe": make_policy(name).describe(),
        "tuned": tuned_defaults("nmpc"),
    }
    if name.endswith("@family"):
        settings["per_family"] = per_family_settings(base)
    settings.update(extra or {})
    return CachedRow(
        name,
        settings,
        functools.partial(episode_result, name),
        privileged=privileged,
        description=description,
        rebuild=NMPC_ROWS[name],
    )


def nmpc_row() -> CachedRow:
    """The ``nmpc`` leaderboard row, cached (a fixed subset of test seeds)."""
    return _nmpc_row(
        NMPC, False, "nonlinear MPC with an EKF offset estimate (baselines/nmpc.py), cached"
    )


def nmpc_oracle_row() -> CachedRow:
    """† The ``nmpc_oracle`` row, cached."""
    return _nmpc_row(
        "nmpc_oracle",
        True,
        "the NMPC from the true temperature, heat generation and plant parameters, cached",
        # info["params"] (the true θ, T_in, γ over the last interval) reached the env's info
        # after the first cache was built: the results changed, so does the key
        {"reads": "info: state, heat_generation, params"},
    )


def nmpc_family_row() -> CachedRow:
    """The ``nmpc@family`` row (settings tuned per family), cached."""
    return _nmpc_row(
        "nmpc@family", False, "the NMPC with the setting tuned on each family's train split"
    )


#: Every cached NMPC row by name (scored from the cache where CasADi is installed).
NMPC_ROWS: dict[str, Callable[[], CachedRow]] = {
    NMPC: nmpc_row,
    "nmpc_oracle": nmpc_oracle_row,
    "nmpc@family": nmpc_family_row,
}


def known_rows() -> dict[str, Callable[[], CachedRow]]:
    """Every cached row by name (builders: building one may import CasADi)."""
    rows: dict[str, Callable[[], CachedRow]] = {bound.NAME: bound_row}
    if importlib.util.find_spec("casadi") is not None:  # the NMPC needs the extra [optimal]
        rows.update(NMPC_ROWS)
    return rows


def get_row(name: str) -> CachedRow:
    known = known_rows()
    if name not in known:
        raise ValueError(f"unknown cached row {name!r}; known: {', '.join(known)}")
    return known[name]()


def register_cached_rows() -> None:
    """Register every cached row with the leaderboard (the provider ``evaluate.py`` names:
    ``"baselines.cached_rows:register_cached_rows"``), read by :func:`leaderboard_episodes`."""
    from alkyl_gym.leaderboard import register_policy

    # the bound takes every regret; the per-family NMPC is the agents' rival, and on a
    # scenario file (no family tuning) the NMPC itself
    roles = {bound.NAME: "bound", "nmpc@family": "rival"}
    for name in known_rows():
        register_policy(
            name,
            "baselines.cached_rows:leaderboard_episodes",
            kind="cached",
            role=roles.get(name),
            same_on_files=NMPC if name == "nmpc@family" else None,
        )


def leaderboard_episodes(
    name: str, scenario: str | Scenario, seeds: Sequence[int], progress: bool = True
) -> CachedEpisodes:
    """Cached row ``name`` on the ``seeds`` of ``scenario``'s test split that the cache covers
    (the first :data:`CACHE_EPISODES`), as the leaderboard replays it.

    A built-in family is read from the shipped data only (its cache is built by this module's
    command, hours of CPU, never by a leaderboard run): seeds it does not hold yet are reported
    as ``uncached``. A scenario file's episodes are computed where the user cache lacks them
    (``progress``: with a bar).

    Raises:
        ValueError: an unknown row, or none of ``seeds`` in the cache.
        RuntimeError: a result to compute without the optional extra it needs.
    """
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    row = get_row(name)
    shown = scenario if isinstance(scenario, str) else scenario.name
    covered = set(cache_seeds())
    subset = [int(s) for s in seeds if int(s) in covered]
    if not subset:
        raise ValueError(f"none of the seeds is in the {name} cache ({CACHE_EPISODES} seeds)")
    try:
        if scenario in SCENARIO_FAMILIES:
            results = cached(row, scenario, subset)
            if not results:
                raise ValueError(
                    f"{name} on {scenario}: none of the seeds is in the shipped cache (build "
                    f"it: python -m baselines.cached_rows --row {name} --shipped)"
                )
        else:
            results = lookup(row, scenario, subset, progress=progress)
    except ImportError as err:  # computing needs the optional extra; reading the cache does not
        raise RuntimeError(
            f"{name} on {shown}: not in the shipped cache, and computing it needs "
            f"{err.name or 'casadi'} (pip install -e '.[optimal]')"
        ) from err
    unsolved_ = {s: why for s, r in results.items() if (why := unsolved(r))}
    solved = [s for s in subset if s in results and s not in unsolved_]
    return CachedEpisodes(
        settings=dict(row.settings),
        settings_sha256=row.sha256,
        privileged=row.privileged,
        coolant={s: np.asarray(results[s]["coolant"], dtype=np.float64) for s in solved},
        isec={s: float(results[s]["isec"]) for s in solved},
        unsolved=unsolved_,
        uncached=[s for s in subset if s not in results],
        # measured when the episode was cached (the bound's results record none)
        ms_per_step=float(np.median(times))
        if (
            times := [
                float(results[s]["ms_per_step"]) for s in solved if "ms_per_step" in results[s]
            ]
        )
        else float("nan"),
    )


def main(argv: Sequence[str] | None = None) -> int:
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    ap = argparse.ArgumentParser(
        prog="python -m baselines.cached_rows",
        description="Compute (or complete) the cache of an expensive leaderboard row.",
    )
    ap.add_argument("--row", default="clairvoyant", help="the row: %(default)s, or an NMPC row")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIO_FAMILIES))
    ap.add_argument(
        "--episodes", type=int, default=None, help="seeds per family (default: the cache's)"
    )
    ap.add_argument(
        "--shipped", action="store_true", help=f"write into the shipped data ({SHIPPED_DIR})"
    )
    ap.add_argument(
        "--backend",
        choices=BACKENDS,
        default="serial",
        help="where the episodes are computed: this process (default), a process pool, or Ray "
        "(the extra [distributed])",
    )
    ap.add_argument("--workers", type=int, default=2, help="pool processes or local Ray CPUs")
    ap.add_argument("--address", default=None, help="with --backend ray: the cluster to join")
    ap.add_argument(
        "--chunk", type=int, default=DEFAULT_CHUNK, help="episodes per job (%(default)s)"
    )
    ap.add_argument(
        "--retry-failed",
        action="store_true",
        help="compute again the episodes recorded as failed (after a fix of the method)",
    )
    args = ap.parse_args(argv)
    if args.chunk < 1:
        ap.error(f"--chunk must be >= 1, got {args.chunk}")
    try:
        row = get_row(args.row)
        if args.episodes is not None:
            cache_seeds(args.episodes)  # checks it
        backend = make_backend(args.backend, args.workers, args.address)
    except (ValueError, ImportError) as err:
        ap.error(str(err))
    with backend:
        for scen in args.scenarios:
            seeds = cache_seeds(args.episodes)
            res = lookup(
                row,
                scen,
                seeds,
                write_to=SHIPPED_DIR if args.shipped else None,
                backend=backend,
                chunk=args.chunk,
                retry_failed=args.retry_failed,
            )
            done = isec_by_seed(res)
            print(f"{row.name} {scen}: {len(done)} episodes, {len(res) - len(done)} unsolved")
            for s, r in res.items():
                if unsolved(r):
                    print(f"  seed {s}: {unsolved(r)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
