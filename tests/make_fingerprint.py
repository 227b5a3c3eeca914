"""Regenerate ``tests/data/training_fingerprint.json``: short seeded SAC and PPO runs.

``tests/test_fingerprint.py`` retrains the same tiny runs (one thread, tiny nets, a few thousand
steps) and compares their validation ISEC and the first coolant moves of the trained policy
with the stored numbers. A difference means the behaviour under the agents changed (the env,
the scenarios, the observation or reward, the training code or a dependency): the shipped
agents' recorded commands no longer reproduce them. Retrain and re-ship what that change
affects, or, if the change is meant and the agents are accounted for, regenerate on purpose::

    python tests/make_fingerprint.py

and say in the commit why the fingerprint moved.

The runs are made with MKL's conditional numerical reproducibility pinned
(:data:`PINNED_ENV`, ``MKL_CBWR=COMPATIBLE``): torch's float32 matrix products then take one
code path on every x86-64 CPU, Intel or AMD, instead of the fastest one each CPU offers (which
moved the SAC run's coolant by 1.5e-6 K, one float32 ulp of the action, between an Intel and an
AMD machine). MKL reads the setting when it loads, so the runs go in a fresh interpreter
(:func:`fingerprint_in_subprocess`); torch's own vectorised kernels still differ between
instruction-set classes, which the test checks (``torch_cpu_capability``).
"""

from __future__ import annotations

import csv
import json
import os
import platform
import subprocess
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

#: The environment the runs are made in: MKL pinned to its one cross-CPU code path.
PINNED_ENV = {"MKL_CBWR": "COMPATIBLE"}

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
#: The generalist's design (a residual on the tuned observer-PI, agents/env/designs.py), on PPO's
#: tiny run: a change of the design's transform or of the observer-PI under it moves this one.
RUNS["ppo_residual"] = {
    "algo": "ppo",
    "n_timesteps": RUNS["ppo"]["n_timesteps"],
    "hyperparams": {**RUNS["ppo"]["hyperparams"], "design": "residual", "history": 4},
}


def fingerprint(algo: str, out: Path, seed: int = SEED) -> dict[str, Any]:
    """Train ``algo``'s tiny run (seed ``seed``) in ``out`` and return its numbers."""
    from agents.files.policy import load_policy
    from agents.online.training import TrainRequest, train
    from alkyl_gym.evaluation import rollout

    spec = RUNS[algo]
    hp = {**spec["hyperparams"], "torch_threads": 1, "numba_threads": 1}
    request = TrainRequest(
        spec.get("algo", algo),
        SCENARIO,
        seed=seed,
        timesteps=spec["n_timesteps"],
        out=out,
        hyperparams=hp,
    )
    run = train(request, progress_bar=False, verbose=0)
    rows = list(csv.DictReader((run / "logs" / "validation.csv").open()))
    policy = load_policy(run)
    coolant = rollout(policy, SCENARIO, "train", [ROLLOUT_SEED]).traces["coolant"][0, :N_ACTIONS]
    return {
        "timesteps": int(rows[-1]["timesteps"]),
        "validation_mean_isec": float(rows[-1]["mean_isec"]),
        "coolant": [float(c) for c in coolant],
    }


def fingerprint_all(seed: int = SEED, algos: list[str] | None = None) -> dict[str, dict[str, Any]]:
    """The runs of :data:`RUNS` (all, or ``algos``; seed ``seed``), in temporary folders."""
    with tempfile.TemporaryDirectory() as tmp:
        return {a: fingerprint(a, Path(tmp) / a, seed=seed) for a in algos or list(RUNS)}


def fingerprint_in_subprocess(
    seed: int = SEED, algos: list[str] | None = None, env: dict[str, str] | None = None
) -> dict[str, dict[str, Any]]:
    """:func:`fingerprint_all` in a fresh interpreter with :data:`PINNED_ENV` (and ``env``) set
    (MKL reads it when it loads, so it cannot be set in a process that has imported torch)."""
    env = {**os.environ, **PINNED_ENV, **(env or {})}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--print", "--seed", str(seed)]
    cmd += ["--algos", ",".join(algos)] if algos else []
    done = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-4000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _pinned() -> bool:
    return all(os.environ.get(k) == v for k, v in PINNED_ENV.items())


def main(argv: list[str]) -> int:
    from agents.online.training import versions

    seed = int(argv[argv.index("--seed") + 1]) if "--seed" in argv else SEED
    algos = argv[argv.index("--algos") + 1].split(",") if "--algos" in argv else None
    if "--print" in argv:  # the test's subprocess: the numbers as one JSON line on stdout
        print(json.dumps(fingerprint_all(seed, algos)))
        return 0
    if not _pinned():
        print(f"run with {PINNED_ENV} set (python tests/make_fingerprint.py sets it)")
        return 2
    start = time.perf_counter()
    runs = fingerprint_all(seed)
    v = versions()
    data = {
        "scenario": SCENARIO,
        "seed": SEED,
        "rollout_seed": ROLLOUT_SEED,
        "runs": runs,
        "made_at_commit": v.get("commit"),
        "versions": {k: v[k] for k in v if k not in ("commit", "modified")},
        "platform": platform.platform(),
        "pinned_env": PINNED_ENV,
    }
    FINGERPRINT_PATH.parent.mkdir(exist_ok=True)
    FINGERPRINT_PATH.write_text(json.dumps(data, indent=1) + "\n")
    isec = {a: round(r["validation_mean_isec"], 2) for a, r in runs.items()}
    print(
        f"wrote {FINGERPRINT_PATH} in {time.perf_counter() - start:.1f} s: validation ISEC {isec}"
    )
    return 0


if __name__ == "__main__":
    if not _pinned() and "--print" not in sys.argv:
        # MKL reads its setting when it loads: start again with it set, before torch is imported
        os.execve(sys.executable, [sys.executable, *sys.argv], {**os.environ, **PINNED_ENV})
    np.set_printoptions(precision=6)
    sys.exit(main(sys.argv[1:]))
