"""Which expensive rows the leaderboard scores from the reference cache, and how it reads them.

The clairvoyant bound (:mod:`baselines.bound`) and the NMPC rows (:mod:`baselines.nmpc`, run
through :func:`baselines.registry.make_policy`) as :class:`~baselines.reference_cache.Reference`
objects (:func:`known_references`), registered with the leaderboard by
:func:`register_references` and read by it through :func:`leaderboard_episodes`.

Build (or complete) a cache::

    python -m baselines.references --reference clairvoyant --shipped
    python -m baselines.reference_cache --reference nmpc --shipped     # the same, older name
    python -m baselines.references --reference nmpc --backend ray [--address auto]  # on Ray
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from alkyl_gym.backends import BACKENDS, make_backend
from alkyl_gym.leaderboard.policies import ReferenceEpisodes
from baselines import bound
from baselines.reference_cache import (
    CACHE_EPISODES,
    DEFAULT_CHUNK,
    SHIPPED_DIR,
    Reference,
    cache_seeds,
    isec_by_seed,
    lookup,
    unsolved,
)

#: The leaderboard row of the non-privileged NMPC.
NMPC = "nmpc"
#: Bumped whenever the NMPC's code changes its actions (part of the cache key).
NMPC_METHOD_VERSION = 2


def episode_result(policy_name: str, scenario: Any, seed: int) -> dict[str, Any]:
    """One test episode of ``scenario`` driven by baseline ``policy_name``: what the reference
    cache stores (the leaderboard's ISEC, the requested coolant to play back, the failures)."""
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


def _reference(
    name: str, privileged: bool, description: str, extra: dict[str, Any] | None = None
) -> Reference:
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

    def compute(scenario: Any, seed: int) -> dict[str, Any]:
        return episode_result(name, scenario, seed)

    # how a pool's worker rebuilds it (the compute below is a closure)
    factory = f"baselines.references:{NMPC_REFERENCES[name].__name__}"
    return Reference(
        name, settings, compute, privileged=privileged, description=description, factory=factory
    )


def nmpc_reference() -> Reference:
    """The ``nmpc`` leaderboard row as a cached reference (a fixed subset of test seeds)."""
    return _reference(
        NMPC, False, "nonlinear MPC with an EKF offset estimate (baselines/nmpc.py), cached"
    )


def nmpc_oracle_reference() -> Reference:
    """† The ``nmpc_oracle`` row as a cached reference."""
    return _reference(
        "nmpc_oracle",
        True,
        "the NMPC from the true temperature, heat generation and plant parameters, cached",
        # info["params"] (the true θ, T_in, γ over the last interval) reached the env's info
        # after the first cache was built: the results changed, so does the key
        {"reads": "info: state, heat_generation, params"},
    )


def nmpc_family_reference() -> Reference:
    """The ``nmpc@family`` row (settings tuned per family) as a cached reference."""
    return _reference(
        "nmpc@family", False, "the NMPC with the setting tuned on each family's train split"
    )


#: Every cached NMPC row by name (scored from the cache where CasADi is installed).
NMPC_REFERENCES: dict[str, Callable[[], Reference]] = {
    NMPC: nmpc_reference,
    "nmpc_oracle": nmpc_oracle_reference,
    "nmpc@family": nmpc_family_reference,
}


def known_references() -> dict[str, Callable[[], Reference]]:
    """Every reference by name (factories: building one may import CasADi)."""
    refs: dict[str, Callable[[], Reference]] = {bound.NAME: bound.reference}
    if importlib.util.find_spec("casadi") is not None:  # the NMPC needs the extra [optimal]
        refs.update(NMPC_REFERENCES)
    return refs


def get_reference(name: str) -> Reference:
    known = known_references()
    if name not in known:
        raise ValueError(f"unknown reference {name!r}; known: {', '.join(known)}")
    return known[name]()


def register_references() -> None:
    """Register every cached reference with the leaderboard (the provider ``evaluate.py``
    names: ``"baselines.references:register_references"``), read by
    :func:`leaderboard_episodes`."""
    from alkyl_gym.leaderboard import register_policy

    for name in known_references():
        register_policy(name, "baselines.references:leaderboard_episodes", kind="reference")


def leaderboard_episodes(name: str, scenario: str, seeds: Sequence[int]) -> ReferenceEpisodes:
    """Reference ``name`` on the ``seeds`` of ``scenario``'s test split that the cache covers,
    as the leaderboard replays it (computed where the cache lacks them).

    Raises:
        ValueError: an unknown reference, or none of ``seeds`` in the cache.
        RuntimeError: a result to compute without the optional extra it needs.
    """
    ref = get_reference(name)
    covered = set(cache_seeds(scenario=scenario))
    subset = [int(s) for s in seeds if int(s) in covered]
    if not subset:
        raise ValueError(f"none of the seeds is in the {name} cache ({CACHE_EPISODES} seeds)")
    try:
        results = lookup(ref, scenario, subset)
    except ImportError as err:  # computing needs the optional extra; reading the cache does not
        raise RuntimeError(
            f"{name} on {scenario}: not in the shipped cache, and computing it needs "
            f"{err.name or 'casadi'} (pip install -e '.[optimal]')"
        ) from err
    unsolved_ = {s: why for s, r in results.items() if (why := unsolved(r))}
    solved = [s for s in subset if s not in unsolved_]
    return ReferenceEpisodes(
        settings=dict(ref.settings),
        settings_sha256=ref.sha256,
        privileged=ref.privileged,
        coolant={s: np.asarray(results[s]["coolant"], dtype=np.float64) for s in solved},
        isec={s: float(results[s]["isec"]) for s in solved},
        unsolved=unsolved_,
    )


def main(argv: Sequence[str] | None = None) -> int:
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    ap = argparse.ArgumentParser(
        prog="python -m baselines.references",
        description="Compute (or complete) the cache of an expensive per-episode reference.",
    )
    ap.add_argument("--reference", default="clairvoyant")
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
    args = ap.parse_args(argv)
    if args.chunk < 1:
        ap.error(f"--chunk must be >= 1, got {args.chunk}")
    try:
        ref = get_reference(args.reference)
        if args.episodes is not None:
            cache_seeds(args.episodes)  # checks it
        backend = make_backend(args.backend, args.workers, args.address)
    except (ValueError, ImportError) as err:
        ap.error(str(err))
    with backend:
        for scen in args.scenarios:
            seeds = cache_seeds(args.episodes, scen)
            res = lookup(
                ref,
                scen,
                seeds,
                write_to=SHIPPED_DIR if args.shipped else None,
                backend=backend,
                chunk=args.chunk,
            )
            done = isec_by_seed(res)
            print(f"{ref.name} {scen}: {len(done)} episodes, {len(res) - len(done)} unsolved")
            for s, r in res.items():
                if unsolved(r):
                    print(f"  seed {s}: {unsolved(r)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
