"""The final score of a few policies on scenario files: paired ratios, no bound.

``python -m agents.sweep.files_report --files docs/examples/*.yaml --policies challenger
challenger_robust nmpc --episodes 40 --out OUT.json`` rolls every policy out on the first
``--episodes`` test seeds of each file (the same seeds for every policy, the leaderboard's
``episode_seeds("test", n)``), and prints each policy's mean ISEC (with the termination penalty)
relative to the tuned ``observer_pi``'s and to the ``nmpc``'s (built for each file's env from its
declarations), with 95 % paired bootstrap intervals (:func:`alkyl_gym.metrics.paired_ratio`).

It is what ``evaluate.py --scenarios FILE`` scores, without the clairvoyant bound (about 30 s
an episode to solve) and without the figures: a quick final score on test seeds, to be read
once, never to choose a design by. ``OUT.json`` holds the per-episode costs.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.sweep.physical_report import episode_costs, policy_for, ratio_cell
from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.evaluation import rollout
from alkyl_gym.metrics import paired_ratio
from alkyl_gym.scenarios import episode_seeds

REFERENCES = ("observer_pi", "nmpc")


def score(names: list[str], files: list[Path], episodes: int) -> dict[str, dict[str, list[float]]]:
    """Per-episode costs: ``{policy: {file: [cost per test seed]}}``."""
    seeds = episode_seeds("test", episodes)
    out: dict[str, dict[str, list[float]]] = {}
    for name in names:
        t0 = time.perf_counter()
        for f in files:
            env = AlkylationVectorEnv(num_envs=len(seeds), scenario=str(f), split="test")
            costs = episode_costs(rollout(policy_for(name, env), seeds=seeds, env=env))
            out.setdefault(name, {})[f.name] = costs.tolist()
            env.close()
        print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
    return out


def table(costs: dict[str, dict[str, list[float]]]) -> str:
    """Each policy against each reference, per file (mean ratio [95 % paired interval])."""
    files = list(next(iter(costs.values())))
    refs = [r for r in REFERENCES if r in costs]
    head = "| policy | file | " + " | ".join(f"× {r}" for r in refs) + " |"
    lines = [head, "|---|---|" + "---|" * len(refs)]
    for name in costs:
        if name in refs:
            continue
        for f in files:
            cells = []
            for r in refs:
                e = paired_ratio(np.array(costs[name][f]), np.array(costs[r][f]))
                cells.append(ratio_cell(e))
            lines.append(f"| {name} | `{f}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--files", nargs="+", type=Path, required=True)
    p.add_argument("--policies", nargs="+", required=True)
    p.add_argument("--episodes", type=int, default=40, help="test seeds per file")
    p.add_argument("--out", type=Path, required=True, help="JSON of per-episode costs")
    args = p.parse_args(argv)
    from alkyl_gym.util import pin_threads

    pin_threads(1, 1)
    for f in args.files:
        if not f.is_file():
            p.error(f"--files: {str(f)!r} is not a file")
    names = [*REFERENCES, *(n for n in args.policies if n not in REFERENCES)]
    data: dict[str, Any] = {
        "seeds": f"test split, the first {args.episodes}",
        "costs": score(names, args.files, args.episodes),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(table(data["costs"]))


if __name__ == "__main__":
    main()
