"""What a teacher label costs, and how good each privileged teacher is, on train-split episodes.

A teacher-student trainer (``agents/imitation/dagger.py``) asks a privileged teacher for the action at
every state the student visits, so the teacher's ``predict`` per env step is the price of one
label. For each candidate teacher (``nmpc_oracle``: the NMPC on the true temperature, heat
generation and interval parameters; ``linearizing``: exact linearising feedback on the true
state) and the non-privileged references (``observer_pi``, ``nmpc``), this runs the teacher
itself on ``--episodes`` train-split seeds per family (a block no training, validation or
reward-balance run uses) and prints

- ms per label: the wall time of the teacher's ``predict`` per env and step (a batch of
  envs in one call, as the trainer calls it), measured in this run next to the observer-PI's;
- the mean episode ISEC (with the termination penalty) and its ratio to the tuned
  observer-PI's on the same seeds.

Run (from the repository root; about 10 minutes on one quiet core for the default)::

    python -m benchmarks.teacher_labels
    python -m benchmarks.teacher_labels --episodes 2 --families nominal load
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from typing import Any

import numpy as np

from alkyl_gym.evaluation import rollout
from alkyl_gym.scenarios import SCENARIO_FAMILIES, episode_seeds, seed_block
from baselines import make_policy

#: Train-split seeds of this benchmark: after the reward-balance block (800000-800015), before
#: the validation seeds (900000 on); training uses ``seed * 1000 + i`` for ``seed < 800``.
SEED_START = seed_block("teacher_labels").start
TEACHERS = ("observer_pi", "linearizing", "nmpc_oracle", "nmpc")


class Timed:
    """A policy whose ``predict`` wall time is summed (per call and per env row)."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.uses_info = bool(getattr(policy, "uses_info", False))
        self.seconds = 0.0
        self.rows = 0

    def predict(
        self,
        obs: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
        info: Any = None,
    ) -> Any:
        t0 = time.perf_counter()
        if self.uses_info:
            out = self.policy.predict(obs, state, episode_start, deterministic, info=info)
        else:
            out = self.policy.predict(obs, state, episode_start, deterministic)
        self.seconds += time.perf_counter() - t0
        self.rows += int(np.atleast_2d(obs).shape[0])
        return out


def measure(teacher: str, family: str, seeds: list[int]) -> dict[str, float]:
    """One episode per seed driven by ``teacher``; its cost per label and its mean ISEC."""
    policy = Timed(make_policy(teacher, None))
    r = rollout(policy, family, "train", seeds)
    isec = np.nansum(r.traces["isec"], axis=1) + np.nansum(r.traces["penalty"], axis=1)
    return {
        "ms_per_label": 1e3 * policy.seconds / max(policy.rows, 1),
        "mean_isec": float(np.mean(isec)),
        "terminated": int(r.terminated.sum()),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=3, help="train-split seeds per family")
    p.add_argument("--families", nargs="+", default=list(SCENARIO_FAMILIES))
    p.add_argument("--teachers", nargs="+", default=list(TEACHERS))
    p.add_argument("--json", default=None, help="also write the table to this file")
    args = p.parse_args(argv)
    if "observer_pi" not in args.teachers:
        args.teachers = ["observer_pi", *args.teachers]
    seeds = episode_seeds("train", args.episodes, start=SEED_START)
    print(f"# {platform.processor() or platform.machine()}, seeds {seeds[0]}..{seeds[-1]} (train)")
    print("| family | " + " | ".join(f"{t} ms/label, ISEC ratio" for t in args.teachers) + " |")
    print("|---|" + "---|" * len(args.teachers))
    table: dict[str, dict[str, dict[str, float]]] = {}
    for fam in args.families:
        row = {t: measure(t, fam, seeds) for t in args.teachers}
        ref = row["observer_pi"]["mean_isec"]
        for r in row.values():
            r["ratio"] = r["mean_isec"] / ref
        table[fam] = row
        cells = [f"{r['ms_per_label']:.2f}, {r['ratio']:.3f}" for r in row.values()]
        print(f"| {fam} | " + " | ".join(cells) + " |", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"seeds": seeds, "table": table}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
