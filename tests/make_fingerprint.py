"""Regenerate ``tests/data/training_fingerprint.json``: short seeded SAC and PPO runs.

``tests/test_fingerprint.py`` retrains the same tiny runs (one thread, tiny nets, a few thousand
steps) and compares their validation ISEC and the first coolant moves of the trained policy
with the stored numbers. A difference means the behaviour under the agents changed (the env,
the scenarios, the observation or reward, the training code or a dependency): the shipped
agents' recorded commands no longer reproduce them. Retrain and re-ship what that change
affects, or, if the change is meant and the agents are accounted for, regenerate on purpose::

    python tests/make_fingerprint.py

and say in the commit why the fingerprint moved.
"""

from __future__ import annotations

import csv
import json
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

FINGERPRINT_PATH = Path(__file__).parent / "data" / "training_fingerprint.json"
ROOT = Path(__file__).resolve().parents[1]
if __name__ == "__main__" and str(ROOT) not in sys.path:
    # run as a script: fingerprint this checkout's code, not an installed copy elsewhere
    sys.path.insert(0, str(ROOT))

SCENARIO = "load"
SEED = 0
#: Coolant moves of the trained policy compared, from the start of one fixed validation episode.
N_ACTIONS = 30
ROLLOUT_SEED = 900_123  # a train-split seed, away from the training sub-envs' seeds
#: Tiny, fast runs: two sub-envs, 16-unit nets, one validation at the end on two episodes.
RUNS: dict[str, dict[str, Any]] = {
    "sac": {
        "n_timesteps": 1500,
        "hyperparams": {
            "n_envs": 2,
            "learning_starts": 500,
            "batch_size": 64,
            "gradient_steps": 1,
            "buffer_size": 5000,
            "eval_freq": 0,
            "eval_episodes": 2,
            "checkpoint_freq": 0,
            "policy_kwargs": {"net_arch": [16, 16]},
        },
    },
    "ppo": {
        "n_timesteps": 2048,
        "hyperparams": {
            "n_envs": 2,
            "n_steps": 256,
            "batch_size": 128,
            "n_epochs": 2,
            "eval_freq": 0,
            "eval_episodes": 2,
            "checkpoint_freq": 0,
            "policy_kwargs": {"net_arch": [16, 16], "log_std_init": -1.0},
        },
    },
}
#: The generalist's design (a residual on the tuned observer-PI, agents/designs.py), on PPO's
#: tiny run: a change of the design's transform or of the observer-PI under it moves this one.
RUNS["ppo_residual"] = {
    "algo": "ppo",
    "n_timesteps": RUNS["ppo"]["n_timesteps"],
    "hyperparams": {**RUNS["ppo"]["hyperparams"], "design": "residual", "history": 4},
}


def fingerprint(algo: str, out: Path, seed: int = SEED) -> dict[str, Any]:
    """Train ``algo``'s tiny run (seed ``seed``) in ``out`` and return its numbers."""
    from agents.policy import load_policy
    from agents.training import train
    from alkyl_gym.evaluation import rollout

    spec = RUNS[algo]
    hp = {**spec["hyperparams"], "torch_threads": 1, "numba_threads": 1}
    run = train(
        spec.get("algo", algo), SCENARIO, seed=seed, timesteps=spec["n_timesteps"], out=out,
        hyperparams=hp, progress_bar=False, verbose=0,
    )  # fmt: skip
    rows = list(csv.DictReader((run / "logs" / "validation.csv").open()))
    policy = load_policy(run)
    coolant = rollout(policy, SCENARIO, "train", [ROLLOUT_SEED]).traces["coolant"][0, :N_ACTIONS]
    return {
        "timesteps": int(rows[-1]["timesteps"]),
        "validation_mean_isec": float(rows[-1]["mean_isec"]),
        "coolant": [float(c) for c in coolant],
    }


def main() -> int:
    from agents.training import versions

    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        runs = {algo: fingerprint(algo, Path(tmp)) for algo in RUNS}
    v = versions()
    data = {
        "scenario": SCENARIO,
        "seed": SEED,
        "rollout_seed": ROLLOUT_SEED,
        "runs": runs,
        "made_at_commit": v.get("commit"),
        "versions": {k: v[k] for k in v if k not in ("commit", "modified")},
        "platform": platform.platform(),
    }
    FINGERPRINT_PATH.parent.mkdir(exist_ok=True)
    FINGERPRINT_PATH.write_text(json.dumps(data, indent=1) + "\n")
    isec = {a: round(r["validation_mean_isec"], 2) for a, r in runs.items()}
    print(
        f"wrote {FINGERPRINT_PATH} in {time.perf_counter() - start:.1f} s: validation ISEC {isec}"
    )
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=6)
    sys.exit(main())
