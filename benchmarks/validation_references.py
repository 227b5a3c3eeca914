"""The reference controllers on the agents' validation seeds: what a trained agent's validation
row compares with.

Agents are selected on train-split validation seeds (900000 on, 16 per family by default, see
``agents.common.callbacks``), never on test seeds. This scores baselines on those same seeds, per
family, as the validation does (mean ISEC with the termination penalty over the tuned
observer-PI's on the same seeds), so that a run's ``logs/validation.csv`` can be read against
the NMPC without looking at a test seed. Not used for selection.

Run (from the repository root; about 40 minutes on one core for the three NMPC rows)::

    python -m benchmarks.validation_references --policies nmpc@family nmpc nmpc_oracle \\
        --out docs/data/challenger/validation_references.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from agents.common.callbacks import episode_costs, ratio_base_costs, validation_seeds
from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.scenarios import SCENARIO_FAMILIES
from baselines.registry import make_policy


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policies", nargs="+", default=["nmpc@family", "nmpc", "nmpc_oracle"])
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    seeds = validation_seeds(args.episodes)
    out: dict[str, dict[str, float]] = {}
    for name in args.policies:
        out[name] = {}
        for family in SCENARIO_FAMILIES:
            t0 = time.time()
            # the env only tells a per-family baseline its family (nmpc@family's settings)
            policy = make_policy(name, AlkylationVectorEnv(num_envs=1, scenario=family))
            cost = episode_costs(policy, family, seeds)["mean_isec"]
            out[name][family] = float(cost / np.mean(ratio_base_costs([family], seeds)[0]))
            print(f"{name} {family} {out[name][family]:.4f} ({time.time() - t0:.0f} s)", flush=True)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
