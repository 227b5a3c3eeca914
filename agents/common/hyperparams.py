"""Hyperparameters of a training run, rl-baselines3-zoo style.

``agents/hyperparams/<algo>.yml`` holds one entry per env id; ``--hyperparams key=value``
overrides any key (values read as YAML). The script's own keys (:data:`SCRIPT_KEYS`: budget,
envs, design, validation, threads) are checked here, before anything is built or written; the
rest go to the algorithm (:func:`algo_kwargs`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.noise import NormalActionNoise

from agents import registry
from agents.env.designs import DESIGNS
from agents.env.mixture import Mixture
from agents.env.vec_env import check_env_kwargs
from agents.registry import check_algo as _check_algo
from alkyl_gym import ENV_ID, yaml_io
from alkyl_gym.scenarios import RUN_SEED_STRIDE, resolve_scenario, run_seeds, seed_block
from alkyl_gym.util import did_you_mean

#: The tables (``<algo>.yml``) live in ``agents/hyperparams/``, beside the shipped agents.
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"


#: Validation episodes use the seed plan's ``validation`` block of the train split
#: (:data:`alkyl_gym.scenarios.SEED_PLAN`); training seeds its ``training`` block.
VALIDATION_SEED_START = seed_block("validation").start


#: Training sub-env ``i`` of a run with seed ``s`` starts from episode seed ``s * SEED_STRIDE + i``.
SEED_STRIDE = RUN_SEED_STRIDE


#: Hyperparameters that the training script consumes; the rest go to the algorithm.
SCRIPT_KEYS = {
    "n_timesteps": 200_000,
    "policy": "MlpPolicy",
    "n_envs": 8,
    "history": 0,
    "normalize": {"norm_obs": True, "norm_reward": False},
    "env_kwargs": {},
    "eval_freq": 10_000,
    "eval_episodes": 16,
    "checkpoint_freq": 50_000,
    "noise_type": None,
    "noise_std": 0.1,
    "torch_threads": 1,
    "numba_threads": 1,
    "design": "window",
    "design_kwargs": {},
    "validation_score": "isec",
    "reward_balance": False,
    "critic_warmup": 0,
    # fine-tuning from --init with a penalty toward the student (agents/online/regularised.py)
    "prior_coef": 0.0,
    "prior_half_life": 0,
    "actor_ramp": 0,
    "privileged_critic": False,
}


#: What validation selects the best model by: the mean ISEC (averaged over a mixture's
#: families), or the mean over the families of the ratio of mean ISECs to the tuned observer-PI's
#: on the same seeds (so that no family's scale dominates a mixture).
#: ``worst``: the largest of the families' ratios (a checkpoint is as good as its worst family).
VALIDATION_SCORES = ("isec", "ratio", "worst")


class TrainingError(ValueError):
    """A bad request to the training script (unknown algorithm or scenario, not a run, ...)."""


def parse_overrides(items: Sequence[str] | None) -> dict[str, Any]:
    """``["gamma=0.98", "policy_kwargs={net_arch: [64, 64]}"]`` -> a dict (values read as YAML)."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise TrainingError(f"--hyperparams takes key=value pairs, got {item!r}")
        try:
            out[key.strip()] = yaml_io.load(value, f"--hyperparams {key}")
        except ValueError as exc:
            raise TrainingError(str(exc).replace("\n", " ")) from exc
    return out


def load_hyperparams(
    algo: str, overrides: dict[str, Any] | None = None, env_id: str = ENV_ID
) -> dict[str, Any]:
    """The resolved hyperparameters of ``algo`` for ``env_id``: the YAML entry plus ``overrides``."""
    check_algo(algo)
    path = HYPERPARAMS_DIR / f"{algo}.yml"
    table = yaml_io.load(path.read_text(), str(path)) or {}
    if env_id not in table:
        raise TrainingError(f"{path} has no entry for {env_id!r}; it has {sorted(table)}")
    defaults = {**SCRIPT_KEYS, **table[env_id]}
    for key, value in (overrides or {}).items():
        _check_override_type(key, value, defaults.get(key))
    hp = {**defaults, **(overrides or {})}
    if isinstance(hp["normalize"], bool):
        hp["normalize"] = {"norm_obs": hp["normalize"], "norm_reward": False}
    hp["normalize"] = {"norm_obs": False, "norm_reward": False, **(hp["normalize"] or {})}
    return hp


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_override_type(key: str, value: Any, default: Any) -> None:
    """An override of a number must be a number (``lin_<number>`` for a schedule)."""
    if not _is_number(default) or _is_number(value):
        return
    if key in ("learning_rate", "clip_range") and isinstance(value, str):
        try:
            float(value.removeprefix("lin_"))
            if value.startswith("lin_"):
                return
        except ValueError:
            pass
        raise TrainingError(f"`{key}` must be a number or lin_<number>, got {value!r}")
    raise TrainingError(f"`{key}` must be a number (default {default!r}), got {value!r}")


#: The most steps one train.py call may ask for (a typo guard: 10 billion env steps).
MAX_TIMESTEPS = 10**10


def check_hyperparams(hp: dict[str, Any]) -> None:
    """The script's own keys in range, before anything is built or written.

    Raises:
        TrainingError: naming the key, the range and the value.
    """
    from alkyl_gym.env import MAX_HISTORY

    ints = {
        "n_timesteps": (1, MAX_TIMESTEPS),
        "n_envs": (1, SEED_STRIDE),
        "history": (0, MAX_HISTORY),
        "eval_freq": (0, MAX_TIMESTEPS),
        "eval_episodes": (1, 10_000),
        "checkpoint_freq": (0, MAX_TIMESTEPS),
        "critic_warmup": (0, MAX_TIMESTEPS),
        "prior_half_life": (0, MAX_TIMESTEPS),
        "actor_ramp": (0, MAX_TIMESTEPS),
        "torch_threads": (1, 1024),
        "numba_threads": (1, 1024),
    }
    for key, (lo, hi) in ints.items():
        v = hp[key]
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            flag = {"n_timesteps": "--timesteps", "n_envs": "--n-envs", "history": "--history"}
            via = f" ({flag[key]})" if key in flag else ""
            raise TrainingError(f"`{key}`{via} must be an integer in {lo}..{hi}, got {v!r}")
    if hp["noise_type"] not in (None, "normal"):
        raise TrainingError(f"`noise_type` must be 'normal' or null, got {hp['noise_type']!r}")
    if not _is_number(hp["prior_coef"]) or not 0 <= hp["prior_coef"] <= 1e6:
        raise TrainingError(f"`prior_coef` must be a number in 0..1e6, got {hp['prior_coef']!r}")
    if not _is_number(hp["noise_std"]) or not hp["noise_std"] >= 0:
        raise TrainingError(f"`noise_std` must be a number >= 0, got {hp['noise_std']!r}")
    if not isinstance(hp["policy"], str):
        raise TrainingError(f"`policy` must be a policy name (MlpPolicy), got {hp['policy']!r}")
    try:
        check_env_kwargs(hp["env_kwargs"])
    except ValueError as exc:
        raise TrainingError(str(exc)) from exc
    if hp["validation_score"] not in VALIDATION_SCORES:
        raise TrainingError(
            f"`validation_score` must be one of {VALIDATION_SCORES}, got {hp['validation_score']!r}"
        )
    if not isinstance(hp["reward_balance"], bool):
        raise TrainingError(f"`reward_balance` must be true or false, got {hp['reward_balance']!r}")
    # .get: a run of an older train.py, resumed, has no such key
    if not isinstance(hp.get("privileged_critic", False), bool):
        raise TrainingError(
            f"`privileged_critic` must be true or false, got {hp['privileged_critic']!r}"
        )
    if hp["design"] not in DESIGNS:
        hint = did_you_mean(hp["design"], DESIGNS)
        raise TrainingError(f"unknown design {hp['design']!r}{hint}; known: {', '.join(DESIGNS)}")
    if not isinstance(hp["design_kwargs"] or {}, dict):
        raise TrainingError(f"`design_kwargs` must be a mapping, got {hp['design_kwargs']!r}")
    for key, v in hp["normalize"].items():
        if key in ("norm_obs", "norm_reward") and not isinstance(v, bool):
            raise TrainingError(f"`normalize.{key}` must be true or false, got {v!r}")


def check_privileged_critic(algo: str, hp: dict[str, Any]) -> None:
    """``privileged_critic`` is for PPO's ``MlpPolicy`` (an actor-critic with a state-value
    critic; SAC's and TD3's critics read the action too, and are not built for it here).

    Raises:
        TrainingError: naming the algorithm or policy that cannot take it.
    """
    if not hp.get("privileged_critic"):
        return
    if not registry.get(algo).privileged_critic:
        raise TrainingError(
            f"`privileged_critic` is for ppo (an asymmetric actor-critic), not {algo}: "
            "drop it or train with --algo ppo"
        )
    if hp["policy"] != "MlpPolicy":
        raise TrainingError(
            f"`privileged_critic` builds its own MlpPolicy; it does not take policy={hp['policy']!r}"
        )
    kwargs = dict(hp.get("policy_kwargs") or {})
    if kwargs.get("share_features_extractor"):
        raise TrainingError(
            "`privileged_critic` needs separate feature extractors: drop "
            "policy_kwargs.share_features_extractor"
        )


def check_algo(algo: str) -> None:
    try:
        _check_algo(algo)
    except ValueError as exc:
        raise TrainingError(str(exc)) from exc


def check_run_seed(seed: Any) -> None:
    """A run seed that the seed plan has training seeds for (:data:`alkyl_gym.scenarios.RUN_SEEDS`:
    its sub-envs draw the ``training`` block, never a dataset's, the validation's or the
    reward balance's episodes)."""
    try:
        run_seeds(int(seed) if isinstance(seed, np.integer) else seed, 0)
    except ValueError as exc:
        raise TrainingError(str(exc)) from exc


def check_scenario(scenario: Any) -> Mixture:
    """``scenario`` parsed into a :class:`~agents.env.mixture.Mixture` whose every part the
    train split resolves (a family, a scenario file, a Scenario).

    Raises:
        TrainingError: an empty mixture, or the part that does not resolve, as one line.
    """
    try:
        mixture = Mixture.parse(scenario)
    except ValueError as exc:
        raise TrainingError(str(exc)) from exc
    for part in mixture:
        try:
            resolve_scenario(part, "train")
        except (ValueError, FileNotFoundError, TypeError) as exc:
            raise TrainingError(str(exc)) from exc
    return mixture


def _schedule(value: Any) -> Any:
    """Zoo-style ``lin_3e-4``: a learning rate falling linearly to 0."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress: progress * start
    return value


def algo_kwargs(algo: str, hp: dict[str, Any], n_actions: int = 1) -> dict[str, Any]:
    kwargs = {k: v for k, v in hp.items() if k not in SCRIPT_KEYS}
    for key in ("learning_rate", "clip_range"):
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key])
    if hp.get("noise_type"):
        if hp["noise_type"] != "normal":
            raise TrainingError(f"noise_type must be 'normal' or null, got {hp['noise_type']!r}")
        kwargs["action_noise"] = NormalActionNoise(
            np.zeros(n_actions), float(hp["noise_std"]) * np.ones(n_actions)
        )
    return kwargs


def design_spec(hp: dict[str, Any]) -> dict[str, Any]:
    """The design that ``hp`` asks for, as :func:`agents.env.designs.make_design` reads it."""
    return {"name": hp["design"], "history": int(hp["history"]), **dict(hp["design_kwargs"] or {})}


def best_key(hp: dict[str, Any]) -> str:
    """``best_validation_isec`` or ``best_validation_ratio``: the config field of the best score."""
    return f"best_validation_{hp.get('validation_score', 'isec')}"
