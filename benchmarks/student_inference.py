"""Per-step inference cost of a shipped student against the NMPC, in one process.

``python -m benchmarks.student_inference [--agent challenger_robust] [--family delayed]`` (from the root)
times ``predict`` (the env's own step not counted) of

- the student, with :class:`~agents.files.safe_io.SavedModel`'s direct mean-action path,
- the same student through SB3's ``policy.predict`` (the path before it),
- the non-privileged ``nmpc``,

at batch 1 (one plant, as a controller is deployed) and batched (``--batch`` plants, as the
leaderboard's ``ms / step`` column runs them), one thread each, interleaved in rounds so that
all see the same machine load, and prints each one's median over the rounds with its ratio to
the NMPC's at batch 1. It also breaks the student's step into its parts (the design's
features, the network) so that one sees what is left to compile.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from agents import load_policy, shipped_agents
from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.util import pin_threads
from baselines.registry import make_policy

SEED = 900_100  # a validation seed: no test seed is read


def _episode_cost(make: Callable[[Any], Any], family: str, n: int, steps: int) -> float:
    """Mean seconds per ``predict`` call over ``steps`` steps of ``n`` plants."""
    env = AlkylationVectorEnv(num_envs=n, scenario=family, split="train")
    policy = make(env)
    obs, _ = env.reset(seed=[SEED + i for i in range(n)])
    state, spent = None, 0.0
    for t in range(steps):
        t0 = time.perf_counter()
        action, state = policy.predict(obs, state, np.full(n, t == 0), deterministic=True)
        spent += time.perf_counter() - t0
        obs, *_ = env.step(action)
    env.close()
    return spent / steps


def _parts(agent: str, family: str, steps: int) -> dict[str, float]:
    """The student's step at batch 1 split into the design's features and the network [ms]."""
    env = AlkylationVectorEnv(num_envs=1, scenario=family, split="train")
    policy = load_policy(shipped_agents()[agent]).for_env(env)
    obs, _ = env.reset(seed=[SEED])
    state, t_feat, t_net = None, 0.0, 0.0
    for t in range(steps):
        t0 = time.perf_counter()
        feats, dstate = policy.design.step_features(obs, state, np.full(1, t == 0))
        t1 = time.perf_counter()
        x = policy.normalizer.normalize_obs(feats) if policy.normalizer is not None else feats
        raw, _ = policy.model.predict(x, deterministic=True)
        t2 = time.perf_counter()
        action = policy.design.act(dstate, raw)
        t_feat, t_net = t_feat + (t1 - t0) + (time.perf_counter() - t2), t_net + (t2 - t1)
        state = dstate
        obs, *_ = env.step(action)
    env.close()
    return {"features_ms": 1e3 * t_feat / steps, "network_ms": 1e3 * t_net / steps}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agent", default="challenger_robust", help="a shipped agent")
    p.add_argument("--family", default="delayed")
    p.add_argument("--steps", type=int, default=120, help="control steps per timing")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--batch", type=int, default=36, help="plants in the batched timing")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    args = p.parse_args(argv)
    pin_threads(1, 1)
    run = shipped_agents()[args.agent]

    def student(env: Any) -> Any:
        return load_policy(run).for_env(env)

    def student_sb3(env: Any) -> Any:
        policy = load_policy(run).for_env(env)
        policy.model._mean_action = None  # SB3's own predict
        return policy

    def nmpc(env: Any) -> Any:
        return make_policy("nmpc", env)

    makers = {"student": student, "student via SB3 predict": student_sb3, "nmpc": nmpc}
    times: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        for name, make in makers.items():
            times.setdefault(f"{name}, batch 1", []).append(
                _episode_cost(make, args.family, 1, args.steps)
            )
            n = args.batch
            per_plant = _episode_cost(make, args.family, n, max(args.steps // 4, 10)) / n
            times.setdefault(f"{name}, batch {n} (per plant)", []).append(per_plant)
    ref = float(np.median(times["nmpc, batch 1"]))
    rows = {
        k: {"ms": 1e3 * float(np.median(v)), "ratio": float(np.median(v)) / ref}
        for k, v in times.items()
    }
    parts = _parts(args.agent, args.family, args.steps)
    if args.json:
        print(json.dumps({"rows": rows, "parts": parts, "args": vars(args)}, indent=1))
    else:
        print(f"{args.agent} on {args.family}, median of {args.rounds} rounds, one thread:")
        print("| policy | ms per control step | ratio to the NMPC at batch 1 |")
        print("|---|---|---|")
        for k, v in rows.items():
            print(f"| {k} | {v['ms']:.3f} | {v['ratio']:.3f} |")
        print(
            f"student at batch 1: design features {parts['features_ms']:.3f} ms, "
            f"network {parts['network_ms']:.3f} ms"
        )
    return {"rows": rows, "parts": parts}


if __name__ == "__main__":
    main()
