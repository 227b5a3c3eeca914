"""The command line of ``train.py`` (the parser; :func:`agents.online.training.main` runs it)."""

from __future__ import annotations

import argparse

from agents import registry
from agents.env.designs import DESIGNS
from agents.online.hyperparams import (
    HYPERPARAMS_DIR,
    SCRIPT_KEYS,
    SEED_STRIDE,
)
from alkyl_gym import ENV_ID, yaml_io
from alkyl_gym.scenarios import RUN_SEEDS, SCENARIO_FAMILIES

#: The offline algorithms (agents/offline/learn.py), which learn from --dataset alone.
OFFLINE_ALGOS = tuple(registry.names("offline"))
#: Teacher-student distillation (agents/imitation/dagger.py): a teacher labels the student's states.
DISTILL_ALGOS = tuple(registry.names("distill"))


def _yaml_defaults(key: str) -> str:
    """``"ppo 1000000, sac 200000, td3 200000"``: each algorithm's YAML value of ``key``."""
    parts = []
    for algo in registry.names("online"):
        try:
            table = yaml_io.load((HYPERPARAMS_DIR / f"{algo}.yml").read_text()) or {}
            parts.append(f"{algo} {table[ENV_ID].get(key, SCRIPT_KEYS.get(key))}")
        except (OSError, KeyError, ValueError):
            continue
    return ", ".join(parts)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py",
        description=f"Train a Stable-Baselines3 agent on {ENV_ID}.",
        epilog="example: python train.py --algo sac --scenario load --seed 0 --timesteps 200000 --out runs/",
    )
    p.add_argument(
        "--algo", default="sac",
        help=f"one of {', '.join(registry.names('online'))}, offline from --dataset: {', '.join(OFFLINE_ALGOS)}, or distilled from a teacher: {', '.join(DISTILL_ALGOS)} (default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--dataset", nargs="+", default=None, metavar="ID",
        help="offline algorithms: the Minari datasets to learn from: ids (alkyl_gym/<family>/<kind>-v0) or kinds (historian step-tests: one per --scenario family, or all nine with --scenario all); python -m agents.datasets builds them (docs/offline.md)",
    )  # fmt: skip
    p.add_argument(
        "--dataset-root", default="datasets",
        help="the folder holding the datasets (Minari's MINARI_DATASETS_PATH; default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--teacher", default=None,
        help="dagger: the teacher, a baseline name (default: nmpc_oracle; a privileged one reads the env's info)",
    )  # fmt: skip
    p.add_argument(
        "--labels", type=int, default=None,
        help="dagger: the label budget, teacher calls of one env for one step (default: 20000)",
    )  # fmt: skip
    p.add_argument(
        "--scenario", default="nominal",
        help=f"a scenario family ({', '.join(SCENARIO_FAMILIES)}), a scenario file, or a comma-separated mixture (nominal,load); the train split is used (default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--seed", type=int, default=0,
        help=f"{RUN_SEEDS.start}..{RUN_SEEDS.stop - 1}; picks the training episodes (the seed plan's training block: seed * {SEED_STRIDE} + sub-env) and the network's initialisation (default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--timesteps", type=int, default=None,
        help=f"env steps (default: the YAML's n_timesteps: {_yaml_defaults('n_timesteps')})",
    )  # fmt: skip
    p.add_argument("--out", default="runs", help="folder for the run folder (default: %(default)s)")
    p.add_argument(
        "--name", default=None, help="run folder name (default: <algo>_<scenario>_s<seed>)"
    )
    p.add_argument(
        "--n-envs", type=int, default=None,
        help=f"reactors stepped together, 1..{SEED_STRIDE} (default: the YAML's n_envs: {_yaml_defaults('n_envs')})",
    )  # fmt: skip
    p.add_argument(
        "--history", type=int, default=None,
        help=f"past frames in the observation window (default: the YAML's history: {_yaml_defaults('history')})",
    )  # fmt: skip
    p.add_argument(
        "--design", default=None,
        help=f"the agent's design: {', '.join(DESIGNS)} (agents/env/designs.py; settings via --hyperparams 'design_kwargs={{scale: 2}}'; default: the YAML's, else window)",
    )  # fmt: skip
    p.add_argument(
        "--hyperparams", nargs="+", default=None, metavar="KEY=VALUE",
        help="override hyperparameters (values in YAML: gamma=0.98 'policy_kwargs={net_arch: [64, 64]}'); the defaults are in agents/hyperparams/<algo>.yml",
    )  # fmt: skip
    p.add_argument(
        "--init", default=None, metavar="RUN",
        help="ppo: start from this run's policy (a dagger student or a ppo run; its design and history are used) and fine-tune it; critic_warmup=N holds the actor still for the first N steps (agents/imitation/finetune.py)",
    )  # fmt: skip
    p.add_argument(
        "--resume",
        default=None,
        metavar="RUN",
        help="continue this run folder for --timesteps more steps",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--verbose",
        type=int,
        default=1,
        help="0 quiet, 1 summary, 2 SB3's log (default: %(default)s)",
    )
    return p
