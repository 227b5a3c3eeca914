"""Training of SB3 agents on Alkylation-v1, as rl-baselines3-zoo does it.

Hyperparameters come from ``agents/hyperparams/<algo>.yml`` keyed by env id, overridden by
``--hyperparams key=value``. Every run gets a folder::

    runs/sac_load_s0/
        config.yml          exact resolved settings, command, seed, versions, wall time
        command.txt         the command line(s) that produced it (one per train/resume)
        model.zip           the final model          vecnormalize.pkl  its observation statistics
        best/               the model with the best validation ISEC (and its statistics)
        checkpoints/        periodic checkpoints     replay_buffer.pkl (off-policy, for --resume)
        logs/progress.csv   SB3's training log       logs/validation.csv  validation ISEC
        logs/events.*       TensorBoard events (only if the tensorboard package is installed)

Validation runs the current policy on held-out seeds of the train split (disjoint from the
training seeds) through :func:`alkyl_gym.evaluation.rollout`, the leaderboard's own path, on the
default env.
"""

from __future__ import annotations

import argparse
import csv
import difflib
import importlib.metadata
import json
import pickle
import platform
import shlex
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from agents.algos import ALGOS
from agents.algos import check_algo as _check_algo
from agents.designs import DESIGNS, Design, make_design
from agents.policy import (
    BEST_DIR,
    CONFIG_FILE,
    MODEL_FILE,
    VECNORMALIZE_FILE,
    AgentPolicy,
    read_run_config,
)
from agents.vec_env import AlkylationSB3VecEnv, split_scenarios
from alkyl_gym import ENV_ID, yaml_io
from alkyl_gym.evaluation import rollout
from alkyl_gym.scenarios import SCENARIO_FAMILIES, episode_seeds, resolve_scenario

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: Validation episodes use train-split seeds from here on; training seeds stay below it.
VALIDATION_SEED_START = 900_000
#: Training sub-env ``i`` of a run with seed ``s`` starts from episode seed ``s * SEED_STRIDE + i``.
SEED_STRIDE = 1000
REPLAY_BUFFER_FILE = "replay_buffer.pkl"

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
}
#: What validation selects the best model by: the mean ISEC (averaged over a mixture's
#: families), or the mean over the families of the ratio of mean ISECs to the tuned observer-PI's
#: on the same seeds (so that no family's scale dominates a mixture).
VALIDATION_SCORES = ("isec", "ratio")


class TrainingError(ValueError):
    """A bad request to the training script (unknown algorithm or scenario, not a run, ...)."""


# --- hyperparameters ---------------------------------------------------------------------------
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
    if not _is_number(hp["noise_std"]) or not hp["noise_std"] >= 0:
        raise TrainingError(f"`noise_std` must be a number >= 0, got {hp['noise_std']!r}")
    if not isinstance(hp["policy"], str):
        raise TrainingError(f"`policy` must be a policy name (MlpPolicy), got {hp['policy']!r}")
    if not isinstance(hp["env_kwargs"] or {}, dict):
        raise TrainingError(f"`env_kwargs` must be a mapping, got {hp['env_kwargs']!r}")
    if hp["validation_score"] not in VALIDATION_SCORES:
        raise TrainingError(
            f"`validation_score` must be one of {VALIDATION_SCORES}, got {hp['validation_score']!r}"
        )
    if hp["design"] not in DESIGNS:
        close = difflib.get_close_matches(str(hp["design"]), DESIGNS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise TrainingError(f"unknown design {hp['design']!r}{hint}; known: {', '.join(DESIGNS)}")
    if not isinstance(hp["design_kwargs"] or {}, dict):
        raise TrainingError(f"`design_kwargs` must be a mapping, got {hp['design_kwargs']!r}")
    for key, v in hp["normalize"].items():
        if key in ("norm_obs", "norm_reward") and not isinstance(v, bool):
            raise TrainingError(f"`normalize.{key}` must be true or false, got {v!r}")


def check_algo(algo: str) -> None:
    try:
        _check_algo(algo)
    except ValueError as exc:
        raise TrainingError(str(exc)) from exc


def check_scenario(scenario: str) -> None:
    parts = split_scenarios(scenario)
    if not parts:
        raise TrainingError(f"no scenario in {scenario!r}")
    for part in parts:
        try:
            resolve_scenario(part, "train")
        except (ValueError, FileNotFoundError, TypeError) as exc:
            raise TrainingError(str(exc)) from exc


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


# --- environment -------------------------------------------------------------------------------
def design_spec(hp: dict[str, Any]) -> dict[str, Any]:
    """The design that ``hp`` asks for, as :func:`agents.designs.make_design` reads it."""
    return {"name": hp["design"], "history": int(hp["history"]), **dict(hp["design_kwargs"] or {})}


def make_vec_env(scenario: str, hp: dict[str, Any]) -> VecNormalize | VecMonitor:
    env: Any = VecMonitor(
        AlkylationSB3VecEnv(
            int(hp["n_envs"]), scenario, split="train", design=design_spec(hp),
            **dict(hp["env_kwargs"] or {}),
        )
    )  # fmt: skip
    norm = hp["normalize"]
    if norm["norm_obs"] or norm["norm_reward"]:
        kw = {k: v for k, v in norm.items() if k not in ("norm_obs", "norm_reward")}
        gamma = hp.get("gamma", 0.99)
        env = VecNormalize(
            env, norm_obs=norm["norm_obs"], norm_reward=norm["norm_reward"], gamma=gamma, **kw
        )
    return env


def validation_seeds(n: int) -> list[int]:
    return episode_seeds("train", n, start=VALIDATION_SEED_START)


def policy_of(model: BaseAlgorithm, design: Design, name: str = "agent") -> AgentPolicy:
    """The model with a frozen copy of its env's VecNormalize statistics, as the leaderboard
    will see it."""
    vn = model.get_vec_normalize_env()
    frozen = pickle.loads(pickle.dumps(vn)) if vn is not None and vn.norm_obs else None
    return AgentPolicy(model, design, frozen, name=name)


def episode_costs(policy: Any, scenario: str, seeds: Sequence[int], split: str = "train") -> dict:
    """Mean ISEC (with the termination penalty) and related numbers over one episode per seed."""
    r = rollout(policy, scenario, split, seeds)
    isec = np.nansum(r.traces["isec"], axis=1) + np.nansum(r.traces["penalty"], axis=1)
    return {
        "mean_isec": float(np.mean(isec)),
        "median_isec": float(np.median(isec)),
        "max_isec": float(np.max(isec)),
        "terminated": int(r.terminated.sum()),
        "isec": isec,
    }


def reference_costs(scenarios: Sequence[Any], seeds: Sequence[int]) -> list[np.ndarray]:
    """The tuned observer-PI's episode ISECs on each scenario's train split, for the ratios."""
    from baselines.registry import make_policy

    return [episode_costs(make_policy("observer_pi"), sc, seeds)["isec"] for sc in scenarios]


class ValidationCallback(BaseCallback):
    """Scores the policy on held-out seeds every ``eval_freq`` steps and keeps the best model.

    Each validation writes a row of ``logs/validation.csv``: the mean ISEC (averaged over a
    mixture's families), its median and max, the terminations, and ``mean_ratio``, the mean over
    the families of the policy's mean ISEC over the tuned observer-PI's on the same seeds. The
    best model is the lowest ``hp["validation_score"]`` (``isec`` or ``ratio``).

    Attributes:
        last_score: The score of the latest validation (``inf`` before the first).
        n_validations: How many validations have run in this ``learn`` call.
        best: The best score so far (carried over a ``--resume``).
    """

    def __init__(
        self,
        run: Path,
        scenario: str,
        hp: dict[str, Any],
        best: float = np.inf,
        design: Design | None = None,
    ) -> None:
        super().__init__()
        self.run = run
        self.scenario = scenario
        self.design = design if design is not None else make_design(design_spec(hp))
        self.eval_freq = int(hp["eval_freq"])
        self.seeds = validation_seeds(int(hp["eval_episodes"]))
        self.score_by = str(hp.get("validation_score", "isec"))
        self.best = best
        self.last_score = np.inf
        self.n_validations = 0
        self.path = run / "logs" / "validation.csv"
        self._last = 0
        self._reference: list[np.ndarray] | None = None
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps
        self._t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.num_timesteps - self._last >= self.eval_freq:
            self._last = self.num_timesteps
            self.evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps != self._last or self.best == np.inf:
            self.evaluate()

    def evaluate(self) -> float:
        t0 = time.perf_counter()
        wall = t0 - self._t0  # training wall time so far, validations included
        policy = policy_of(self.model, self.design)
        scenarios = split_scenarios(self.scenario)
        if self._reference is None:
            self._reference = reference_costs(scenarios, self.seeds)
        # a mixture is scored by the mean over its scenarios, each on the same held-out seeds
        results = [episode_costs(policy, sc, self.seeds) for sc in scenarios]
        ratio = float(
            np.mean(
                [r["mean_isec"] / float(np.mean(ref)) for r, ref in zip(results, self._reference)]
            )
        )
        res = {
            "mean_isec": float(np.mean([r["mean_isec"] for r in results])),
            "median_isec": float(np.mean([r["median_isec"] for r in results])),
            "max_isec": float(np.max([r["max_isec"] for r in results])),
            "terminated": int(sum(r["terminated"] for r in results)),
        }
        mean = res["mean_isec"]
        score = ratio if self.score_by == "ratio" else mean
        self.last_score = score
        self.n_validations += 1
        improved = score < self.best
        if improved:
            self.best = score
            save_model(self.model, self.run / BEST_DIR)
        self.logger.record("eval/mean_isec", mean)
        self.logger.record("eval/mean_ratio", ratio)
        self.logger.record("eval/best", self.best)
        self.logger.record("eval/terminated", res["terminated"])
        new = not self.path.exists()
        with self.path.open("a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(
                    ["timesteps", "mean_isec", "median_isec", "max_isec", "terminated", "best",
                     "mean_ratio", "wall_s"]
                )  # fmt: skip
            w.writerow(
                [self.num_timesteps, f"{mean:.6g}", f"{res['median_isec']:.6g}",
                 f"{res['max_isec']:.6g}", res["terminated"], int(improved), f"{ratio:.6g}",
                 f"{wall:.1f}"]
            )  # fmt: skip
        if self.verbose:
            print(
                f"validation @ {self.num_timesteps}: mean ISEC {mean:.1f}, ratio to the "
                f"observer-PI {ratio:.3f} ({time.perf_counter() - t0:.1f} s)"
            )
        return score


def save_model(model: BaseAlgorithm, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / MODEL_FILE)
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.save(str(folder / VECNORMALIZE_FILE))


# --- runs --------------------------------------------------------------------------------------
def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in (
        "alkyl_gym",
        "stable_baselines3",
        "sb3_contrib",
        "torch",
        "gymnasium",
        "numpy",
        "numba",
    ):
        try:
            out[pkg] = importlib.metadata.version(pkg.replace("_", "-"))
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    # the same code and versions need not repeat a run on another machine: torch picks its CPU
    # kernels by the instruction set (sac_mixed's command, rerun here at its own commit, gives
    # 923.194 at the first validation point against its recorded 927.898; agents/README.md)
    out["machine"] = platform.machine()
    try:
        import torch

        out["torch_cpu_capability"] = str(torch.backends.cpu.get_cpu_capability())
    except Exception:
        out["torch_cpu_capability"] = "unknown"
    try:
        import subprocess

        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()  # fmt: skip
        out["commit"] = commit
        # the files that differed from that commit when the run started (others edit this tree)
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
            text=True, check=True, cwd=Path(__file__).resolve().parent,
        ).stdout.split("\n")  # fmt: skip
        out["modified"] = ", ".join(line[3:] for line in dirty if line.strip()) or "none"
    except Exception:
        out["commit"] = "unknown"
    return out


def _new_run_folder(out: Path, name: str) -> Path:
    run = out / name
    k = 2
    while run.exists():
        run = out / f"{name}_{k}"
        k += 1
    run.mkdir(parents=True)
    return run


def _set_threads(hp: dict[str, Any]) -> None:
    import numba
    import torch

    from alkyl_gym import _kernels

    _kernels.prepare_parallel()  # before numba loads its OpenMP runtime

    torch.set_num_threads(int(hp["torch_threads"]))
    # one numba thread: on a shared two-core machine the batched engine's OpenMP region waits
    # on a busy core and runs several times slower than a single thread
    # numba.config sets NUMBA_NUM_THREADS at import (from the environment); its stubs lack it
    max_threads: int = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
    numba.set_num_threads(min(int(hp["numba_threads"]), max_threads))


def _jsonable(hp: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(hp, default=str))


def train(
    algo: str,
    scenario: str = "nominal",
    seed: int = 0,
    timesteps: int | None = None,
    out: str | Path = "runs",
    n_envs: int | None = None,
    history: int | None = None,
    hyperparams: dict[str, Any] | None = None,
    name: str | None = None,
    progress_bar: bool = True,
    verbose: int = 1,
    command: str | None = None,
    callbacks: Sequence[BaseCallback] | None = None,
    design: str | None = None,
) -> Path:
    """Train ``algo`` on ``scenario`` (train split) and write a run folder; returns its path.

    ``callbacks`` are further SB3 callbacks, run after the validation callback (which is
    ``callbacks[0]`` of the list SB3 sees: its ``last_score`` and ``n_validations`` say how
    validation stands). ``design`` names the agent's design (:mod:`agents.designs`; also the
    ``design`` hyperparameter, with its settings in ``design_kwargs``).
    """
    check_algo(algo)
    check_scenario(scenario)
    overrides = dict(hyperparams or {})
    for key, value in (
        ("n_timesteps", timesteps), ("n_envs", n_envs), ("history", history), ("design", design),
    ):  # fmt: skip
        if value is not None:
            overrides[key] = value
    hp = load_hyperparams(algo, overrides)
    check_hyperparams(hp)
    if isinstance(seed, bool) or not 0 <= seed < VALIDATION_SEED_START // SEED_STRIDE:
        raise TrainingError(
            f"`seed` must be an integer in 0..{VALIDATION_SEED_START // SEED_STRIDE - 1}, "
            f"got {seed!r}"
        )
    label = "-".join(Path(str(sc)).stem for sc in split_scenarios(scenario))
    run_name = name or f"{algo}_{label}_s{seed}"
    if Path(run_name).name != run_name or run_name in ("", ".", ".."):
        raise TrainingError(f"`--name` must be a folder name without '/', got {run_name!r}")
    if Path(out).exists() and not Path(out).is_dir():
        raise TrainingError(f"--out {str(out)!r} is a file, not a folder")
    # the env and the model are built before the run folder exists: a bad hyperparameter
    # leaves nothing behind
    env, model = _setup(algo, int(seed), scenario, hp)
    run = _new_run_folder(Path(out), run_name)
    config = {
        "name": run.name,
        "algo": algo,
        "env_id": ENV_ID,
        "scenario": scenario,
        "split": "train",
        "seed": int(seed),
        "training_seeds": f"{seed * SEED_STRIDE}..{seed * SEED_STRIDE + int(hp['n_envs']) - 1} (one per sub-env)",
        "validation_seeds": f"train split {VALIDATION_SEED_START}..{VALIDATION_SEED_START + int(hp['eval_episodes']) - 1}",
        "history": int(hp["history"]),
        "design": _design_record(env),
        "validation_score": hp["validation_score"],
        "normalize": hp["normalize"],
        "hyperparams": _jsonable(hp),
        "command": command or "",
        "versions": versions(),
    }
    _write_config(run, config)
    _append_command(run, command)
    return _learn(run, config, hp, env, model, True, progress_bar, verbose, callbacks)


def resume(
    run: str | Path,
    timesteps: int,
    progress_bar: bool = True,
    verbose: int = 1,
    command: str | None = None,
    callbacks: Sequence[BaseCallback] | None = None,
) -> Path:
    """Continue a run for ``timesteps`` more steps (the step count carries on); ``callbacks`` as
    in :func:`train`."""
    run = Path(run)
    try:
        config = read_run_config(run)
    except ValueError as exc:
        raise TrainingError(f"cannot resume: {exc}") from exc
    if not (run / MODEL_FILE).is_file():
        raise TrainingError(f"cannot resume {str(run)!r}: it has no {MODEL_FILE}")
    check_algo(config["algo"])
    hp = dict(config["hyperparams"])
    hp["n_timesteps"] = timesteps
    check_hyperparams(hp)
    algo, seed = config["algo"], int(config["seed"])
    env, model = _setup(algo, seed, config["scenario"], hp, run)
    _append_command(run, command)
    config.setdefault("resumes", []).append({"command": command or "", "timesteps": int(timesteps)})
    return _learn(run, config, hp, env, model, False, progress_bar, verbose, callbacks)


def _setup(
    algo: str, seed: int, scenario: str, hp: dict[str, Any], resume: Path | None = None
) -> tuple[VecNormalize | VecMonitor, BaseAlgorithm]:
    """The training env and the model (new, or loaded from the run ``resume``); writes nothing.

    Raises:
        TrainingError: whatever the env or the algorithm refuses, as one line.
    """
    cls = ALGOS[algo]
    _set_threads(hp)
    try:
        env = make_vec_env(scenario, hp)
    except (TypeError, ValueError) as exc:
        raise TrainingError(f"cannot build the env: {exc}") from exc
    if resume is not None:
        if isinstance(env, VecNormalize):
            stats = VecNormalize.load(str(resume / VECNORMALIZE_FILE), env.venv)
            env = stats
        try:
            model = cls.load(resume / MODEL_FILE, env=env, device="cpu")
        except Exception as exc:
            raise TrainingError(
                f"cannot resume: corrupt model file {str(resume / MODEL_FILE)!r}: {exc}"
            ) from exc
        if (resume / REPLAY_BUFFER_FILE).is_file() and hasattr(model, "replay_buffer"):
            cast(OffPolicyAlgorithm, model).load_replay_buffer(resume / REPLAY_BUFFER_FILE)
        # a fresh, reproducible episode stream for the continuation
        model.set_random_seed(seed + model.num_timesteps)
        env.seed(seed * SEED_STRIDE + model.num_timesteps)
        return env, model
    try:
        model = cls(
            hp["policy"], env, seed=seed, device="cpu", verbose=0,
            **algo_kwargs(algo, hp, cast("tuple[int, ...]", env.action_space.shape)[0]),
        )  # fmt: skip
    except TrainingError:
        raise
    except Exception as exc:  # SB3 raises TypeError, ValueError, AssertionError, KeyError ...
        env.close()
        raise TrainingError(
            f"{algo} does not accept these hyperparameters: {type(exc).__name__}: {exc}"
        ) from exc
    env.seed(seed * SEED_STRIDE)
    return env, model


def _learn(
    run: Path,
    config: dict[str, Any],
    hp: dict[str, Any],
    env: VecNormalize | VecMonitor,
    model: BaseAlgorithm,
    reset: bool,
    progress_bar: bool,
    verbose: int,
    extra_callbacks: Sequence[BaseCallback] | None = None,
) -> Path:
    scenario = config["scenario"]
    formats = ["csv", "tensorboard"] if _has_tensorboard() else ["csv"]
    if verbose >= 2:
        formats.append("stdout")
    logger = configure(str(run / "logs"), formats)
    model.set_logger(logger)
    score_key = _best_key(hp)
    best = float(config.get(score_key, np.inf))
    validation = ValidationCallback(run, scenario, hp, best=best, design=_design_of_env(env))
    validation.verbose = verbose
    callbacks: list[BaseCallback] = [validation]
    if int(hp["checkpoint_freq"]) > 0:
        callbacks.append(
            CheckpointCallback(
                max(int(hp["checkpoint_freq"]) // int(hp["n_envs"]), 1),
                str(run / "checkpoints"), name_prefix="model", save_vecnormalize=True,
            )
        )  # fmt: skip
    callbacks += list(extra_callbacks or ())
    t0 = time.perf_counter()
    interrupted = False
    try:
        model.learn(
            total_timesteps=int(hp["n_timesteps"]),
            callback=CallbackList(callbacks),
            reset_num_timesteps=reset,
            progress_bar=progress_bar,
        )
    except KeyboardInterrupt:
        # keep what was learnt: save below, so that --resume can continue from here
        interrupted = True
    finally:
        logger.close()
    wall = time.perf_counter() - t0
    save_model(model, run)
    if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
        cast(OffPolicyAlgorithm, model).save_replay_buffer(run / REPLAY_BUFFER_FILE)
    config["num_timesteps"] = int(model.num_timesteps)
    config["wall_time_s"] = round(float(config.get("wall_time_s", 0.0)) + wall, 1)
    config[score_key] = float(validation.best)
    _write_config(run, config)
    env.close()
    if interrupted:
        print(
            f"{run}: interrupted at {model.num_timesteps} steps; model saved, continue with "
            f"`python train.py --resume {run}`",
            file=sys.stderr,
        )
        raise KeyboardInterrupt
    if verbose:
        print(
            f"{run}: {model.num_timesteps} steps in {wall:.0f} s; best validation "
            f"{validation.score_by} {validation.best:.4g}"
        )
    return run


def _best_key(hp: dict[str, Any]) -> str:
    """``best_validation_isec`` or ``best_validation_ratio``: the config field of the best score."""
    return f"best_validation_{hp.get('validation_score', 'isec')}"


def _design_of_env(env: Any) -> Design:
    """The design of the training env under its VecNormalize/VecMonitor wrappers."""
    while not isinstance(env, AlkylationSB3VecEnv):
        env = env.venv
    return env.design


def _design_record(env: Any) -> dict[str, Any]:
    return _jsonable(_design_of_env(env).describe())


def _has_tensorboard() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def _write_config(run: Path, config: dict[str, Any]) -> None:
    tmp = run / (CONFIG_FILE + ".tmp")
    tmp.write_text(yaml.safe_dump(config, sort_keys=False))
    tmp.replace(run / CONFIG_FILE)


def _append_command(run: Path, command: str | None) -> None:
    if command:
        with (run / "command.txt").open("a") as f:
            f.write(command + "\n")


def export(run: str | Path, dest: str | Path, best: bool = True) -> Path:
    """Copy a run's model (the best one by default), its statistics and config into ``dest``."""
    run, dest = Path(run), Path(dest)
    config = read_run_config(run)
    src = run / BEST_DIR if best and (run / BEST_DIR / MODEL_FILE).is_file() else run
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src / MODEL_FILE, dest / MODEL_FILE)
    if (src / VECNORMALIZE_FILE).is_file():
        shutil.copy2(src / VECNORMALIZE_FILE, dest / VECNORMALIZE_FILE)
    config["shipped_model"] = "best (lowest validation ISEC)" if src != run else "final"
    log = run / "logs" / "validation.csv"
    if src != run and log.is_file():
        rows = [r for r in csv.DictReader(log.open()) if r["best"] == "1"]
        if rows:
            config["shipped_model_timesteps"] = int(rows[-1]["timesteps"])
    (dest / CONFIG_FILE).write_text(yaml.safe_dump(config, sort_keys=False))
    if (run / "logs" / "validation.csv").is_file():
        shutil.copy2(run / "logs" / "validation.csv", dest / "validation.csv")
    return dest


# --- command line ------------------------------------------------------------------------------
def _yaml_defaults(key: str) -> str:
    """``"ppo 1000000, sac 200000, td3 200000"``: each algorithm's YAML value of ``key``."""
    parts = []
    for algo in ALGOS:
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
        "--algo", default="sac", help=f"one of {', '.join(ALGOS)} (default: %(default)s)"
    )
    p.add_argument(
        "--scenario", default="nominal",
        help=f"a scenario family ({', '.join(SCENARIO_FAMILIES)}), a scenario file, or a comma-separated mixture (nominal,load); the train split is used (default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--seed", type=int, default=0,
        help=f"0..{VALIDATION_SEED_START // SEED_STRIDE - 1}; picks the training episodes and the network's initialisation (default: %(default)s)",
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
        help=f"the agent's design: {', '.join(DESIGNS)} (agents/designs.py; settings via --hyperparams 'design_kwargs={{scale: 2}}'; default: the YAML's, else window)",
    )  # fmt: skip
    p.add_argument(
        "--hyperparams", nargs="+", default=None, metavar="KEY=VALUE",
        help="override hyperparameters (values in YAML: gamma=0.98 'policy_kwargs={net_arch: [64, 64]}'); the defaults are in agents/hyperparams/<algo>.yml",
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


def main(argv: Sequence[str] | None = None) -> int:
    """train.py: SIGTERM (``kill``, ``timeout``) is handled like Ctrl-C (the model is saved)."""
    from alkyl_gym.signals import sigterm_as_interrupt

    with sigterm_as_interrupt():
        return _main(argv)


def _main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    command = "python train.py " + " ".join(shlex.quote(a) for a in argv)
    try:
        if args.resume is not None:
            if args.timesteps is None:
                raise TrainingError("--resume needs --timesteps (how many more steps)")
            resume(args.resume, args.timesteps, not args.no_progress, args.verbose, command)
        else:
            train(
                args.algo, args.scenario, args.seed, args.timesteps, args.out, args.n_envs,
                args.history, parse_overrides(args.hyperparams), args.name,
                not args.no_progress, args.verbose, command, design=args.design,
            )  # fmt: skip
    except TrainingError as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0
