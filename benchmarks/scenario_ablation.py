"""Which part of a scenario file hurts a controller: the file as written against variants that
each remove one ingredient, scored as a ratio to the tuned observer-PI on the same seeds.

Run (from the repository root; about a minute per agent and file)::

    python -m benchmarks.scenario_ablation docs/examples/throughput_push.yaml --policy challenger

Each variant drops one thing: the setpoint steps, the measurement delay (set to the training
families' 1-3 samples), the coolant rate limit, the model uncertainty. A ratio that falls to
about 1 when one ingredient goes names what the controller cannot handle.
"""

from __future__ import annotations

import argparse
import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import yaml

from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.evaluation import rollout
from alkyl_gym.scenarios import Scenario

#: The variants: a name and what it does to the file's mapping.
VARIANTS: dict[str, Callable[[dict[str, Any]], None]] = {
    "as written": lambda s: None,
    "delay 1-3 samples": lambda s: s.update(delay={"randint": [1, 3]}),
    "no setpoint step": lambda s: s.update(
        profiles=[p for p in s.get("profiles", []) if p.get("target") != "setpoint"]
    ),
    "no rate limit": lambda s: s.pop("rate_limit", None),
    "no model uncertainty": lambda s: s.pop("uncertainty", None),
}


def mean_cost(make: Callable[[Any], Any], spec: dict[str, Any], seeds: list[int]) -> float:
    """Mean ISEC (with the termination penalty) of ``make(env)`` on ``spec``'s episodes; the
    policy is built for the env, so a baseline reads the variant's declarations (the NMPC its
    declared delay and lag), as on the leaderboard."""
    env = AlkylationVectorEnv(num_envs=len(seeds), scenario=Scenario.from_dict(spec), split="test")
    r = rollout(make(env), env=env, seeds=seeds)
    return float(np.mean(np.nansum(r.traces["isec"], 1) + np.nansum(r.traces["penalty"], 1)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("file", help="a scenario file (YAML)")
    p.add_argument("--policy", default="challenger", help="a shipped agent or a baseline name")
    p.add_argument("--episodes", type=int, default=12, help="test seeds from 10000000")
    args = p.parse_args()
    from agents import load_policy, shipped_agents
    from baselines.registry import make_policy

    shipped = shipped_agents()
    if args.policy in shipped:
        agent = load_policy(shipped[args.policy])
        make: Callable[[Any], Any] = lambda env: agent  # noqa: E731 - an agent reads no env
    else:
        make_policy(args.policy)  # an unknown name fails here, before any episode
        make = lambda env: make_policy(args.policy, env)  # noqa: E731
    with open(args.file) as f:
        base = yaml.safe_load(f)
    seeds = list(range(10_000_000, 10_000_000 + args.episodes))
    print(f"| variant of {base.get('name', args.file)} | {args.policy} | observer_pi | ratio |")
    print("|---|---|---|---|")
    for name, change in VARIANTS.items():
        spec = copy.deepcopy(base)
        change(spec)
        a = mean_cost(make, spec, seeds)
        b = mean_cost(lambda env: make_policy("observer_pi", env), spec, seeds)
        print(f"| {name} | {a:.1f} | {b:.1f} | {a / b:.3f} |", flush=True)


if __name__ == "__main__":
    main()
