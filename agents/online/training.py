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

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from agents import registry
from agents.common.callbacks import ValidationCallback, save_model
from agents.common.hyperparams import (
    SEED_STRIDE,
    TrainingError,
    algo_kwargs,
    best_key,
    check_algo,
    check_hyperparams,
    check_privileged_critic,
    check_run_seed,
    check_scenario,
    design_spec,
    load_hyperparams,
)
from agents.env.designs import Design
from agents.env.mixture import Mixture, as_mixture
from agents.env.signals import SIGNALS
from agents.env.vec_env import AlkylationSB3VecEnv
from agents.files.policy import MODEL_FILE, VECNORMALIZE_FILE, read_run_config
from agents.files.privileged import PrivilegedCriticPolicy
from agents.files.runs import (
    REPLAY_BUFFER_FILE,
    append_command,
    export,
    new_run_folder,
    run_config,
    versions,
    write_config,
)
from agents.online.request import LEGACY_ARGS, RUN_OPTIONS, TrainRequest
from agents.registry import ALGOS
from alkyl_gym.scenarios import seed_block
from alkyl_gym.util import jsonable, pin_threads

__all__ = [
    "ALGOS",
    "TrainRequest",
    "TrainingError",
    "ValidationCallback",
    "export",
    "load_hyperparams",
    "resume",
    "train",
    "versions",
]


#: Train-split seeds on which ``reward_balance`` measures each family's observer-PI cost: the
#: seed plan's ``reward_balance`` block, which no training run or validation draws.
BALANCE_SEED_START, BALANCE_EPISODES = seed_block("reward_balance").start, 16


def reward_scales(scenario: Mixture, hp: dict[str, Any]) -> list[float] | None:
    """One ``reward_scale`` per family of the mixture when ``hp["reward_balance"]`` is set.

    Each family's reward is divided by the tuned observer-PI's mean episode ISEC on that family
    (train-split seeds :data:`BALANCE_SEED_START` on), relative to the mean over the families,
    so the return an agent maximises is, up to one constant, the mean over the families of its
    cost ratio to the observer-PI, the validation's ``ratio`` score: a loud family (``startup``,
    ``stress``) then no longer outweighs a quiet one (``delayed``) in the gradient.
    """
    if not hp.get("reward_balance"):
        return None
    from agents.common.callbacks import ratio_base_costs
    from alkyl_gym.env import EnvConfig
    from alkyl_gym.scenarios import episode_seeds

    seeds = episode_seeds("train", BALANCE_EPISODES, start=BALANCE_SEED_START)
    costs = np.array(
        [float(np.mean(c)) for c in ratio_base_costs(list(as_mixture(scenario)), seeds)]
    )
    base = float(dict(hp["env_kwargs"] or {}).get("reward_scale", EnvConfig().reward_scale))
    return [base * c / float(np.mean(costs)) for c in costs]


def make_vec_env(scenario: Mixture, hp: dict[str, Any]) -> VecNormalize | VecMonitor:
    env: Any = VecMonitor(
        AlkylationSB3VecEnv(
            int(hp["n_envs"]),
            scenario,
            split="train",
            design=design_spec(hp),
            reward_scales=reward_scales(scenario, hp),
            privileged=bool(hp.get("privileged_critic", False)),
            **dict(hp["env_kwargs"] or {}),
        )
    )
    norm = hp["normalize"]
    if norm["norm_obs"] or norm["norm_reward"]:
        kw = {k: v for k, v in norm.items() if k not in ("norm_obs", "norm_reward")}
        gamma = hp.get("gamma", 0.99)
        env = VecNormalize(
            env, norm_obs=norm["norm_obs"], norm_reward=norm["norm_reward"], gamma=gamma, **kw
        )
    return env


def _run_name(run_name: str, out: str | Path) -> str:
    """``run_name``, checked to be one folder's name inside the folder ``out``."""
    if Path(run_name).name != run_name or run_name in ("", ".", ".."):
        raise TrainingError(f"`--name` must be a folder name without '/', got {run_name!r}")
    if Path(out).exists() and not Path(out).is_dir():
        raise TrainingError(f"--out {str(out)!r} is a file, not a folder")
    return run_name


def train(
    request: TrainRequest | str,
    *legacy: Any,
    progress_bar: bool = True,
    verbose: int = 1,
    callbacks: Sequence[BaseCallback] | None = None,
    **legacy_kw: Any,
) -> Path:
    """Train the run that ``request`` describes (train split) and write its folder; returns it.

    ``request.init`` names a run whose policy the model starts from (PPO: a DAgger student or a
    PPO run, :mod:`agents.online.finetune`); its design and history are the run's.

    ``callbacks`` are further SB3 callbacks, run after the validation callback (which is
    ``callbacks[0]`` of the list SB3 sees: its ``last_score`` and ``n_validations`` say how
    validation stands). The design (``request.design``, :mod:`agents.env.designs`) is also the
    ``design`` hyperparameter, with its settings in ``design_kwargs``.

    The former call ``train(algo, scenario, seed, ...)`` still works, with a warning.
    """
    if isinstance(request, str):
        request, options = _legacy_request(request, legacy, legacy_kw)
        progress_bar = options.get("progress_bar", progress_bar)
        verbose = options.get("verbose", verbose)
        callbacks = options.get("callbacks", callbacks)
    algo, seed, out, name, init, command = (
        request.algo,
        request.seed,
        request.out,
        request.name,
        request.init,
        request.command,
    )
    check_algo(algo)
    scenario = check_scenario(request.scenario)  # a Mixture: parsed once, here or at the CLI
    overrides = request.overrides()
    student = _init_overrides(algo, init, overrides)
    hp = load_hyperparams(algo, overrides)
    check_hyperparams(hp)
    check_privileged_critic(algo, hp)
    check_run_seed(seed)
    run_name = _run_name(name or f"{algo}_{scenario.label}_s{seed}", out)
    # the env and the model are built before the run folder exists: a bad hyperparameter
    # leaves nothing behind
    env, model = _setup(algo, int(seed), scenario, hp)
    loaded = None
    if init is not None:
        from agents.online.finetune import warm_start
        from agents.online.regularised import attach_prior

        try:
            loaded = warm_start(model, env, init)
            attach_prior(model, init)
        except TrainingError:
            env.close()
            raise
    run = new_run_folder(Path(out), run_name)
    config = run_config(
        run,
        algo,
        str(scenario),
        seed,
        int(hp["eval_episodes"]),
        command,
        training_seeds=f"{seed * SEED_STRIDE}..{seed * SEED_STRIDE + int(hp['n_envs']) - 1} (one per sub-env)",
        history=int(hp["history"]),
        design=_design_record(env),
        validation_score=hp["validation_score"],
        reward_scales=_reward_scales_record(env),
        **_privileged_record(env),
        normalize=hp["normalize"],
        hyperparams=jsonable(hp),
    )
    if loaded is not None and student is not None:
        config["init"] = {**loaded, **_student_record(student)}
    write_config(run, config)
    append_command(run, command)
    return _learn(run, config, hp, env, model, True, progress_bar, verbose, callbacks)


def _legacy_request(
    algo: str, args: tuple[Any, ...], kwargs: dict[str, Any]
) -> tuple[TrainRequest, dict[str, Any]]:
    """``train(algo, scenario, seed, ...)`` of the flat layout as a request and run options."""
    import warnings

    warnings.warn(
        "train(algo, scenario, ...) takes one TrainRequest now: "
        "train(TrainRequest(algo, scenario, ...), progress_bar=..., verbose=...)",
        DeprecationWarning,
        stacklevel=3,
    )
    if len(args) > len(LEGACY_ARGS):
        raise TypeError(f"train() takes at most {len(LEGACY_ARGS) + 1} positional arguments")
    values = {**dict(zip(LEGACY_ARGS, args)), **kwargs}
    unknown = set(values) - set(LEGACY_ARGS)
    if unknown:
        raise TypeError(f"train() got unexpected arguments {sorted(unknown)}")
    options = {k: values.pop(k) for k in RUN_OPTIONS if k in values}
    values["hyperparams"] = dict(values.get("hyperparams") or {})
    return TrainRequest(algo, **values), options


def _init_overrides(algo: str, init: str | Path | None, overrides: dict[str, Any]) -> dict | None:
    """The student's run config for ``--init`` (None without it), its design and history put
    into ``overrides``; a conflicting ``--design``/``--history`` is refused."""
    if init is None:
        for key in ("critic_warmup", "prior_coef", "actor_ramp"):
            if overrides.get(key):
                raise TrainingError(f"`{key}` is for a run started from a policy (--init RUN)")
        return None
    if not registry.get(algo).finetune:
        can = ", ".join(a.name for a in registry.ALGORITHMS.values() if a.finetune)
        raise TrainingError(f"--init fine-tunes with {can}, not {algo}")
    if overrides.get("privileged_critic"):
        raise TrainingError(
            "--init starts from a student's actor-critic; `privileged_critic` (a critic with "
            "more inputs) cannot be combined with it"
        )
    from agents.online.finetune import init_settings

    settings = init_settings(init)
    for key in ("design", "history", "design_kwargs"):
        given = overrides.get(key)
        if given is not None and given != settings[key]:
            raise TrainingError(
                f"--init {str(init)!r} fixes `{key}` to {settings[key]!r}; got {given!r}"
            )
        overrides[key] = settings[key]
    return cast("dict[str, Any]", settings["init_config"])


def _student_record(config: dict[str, Any]) -> dict[str, Any]:
    """What a fine-tuning run's config.yml says of the run it started from."""
    keys = (
        "name",
        "algo",
        "student",
        "teacher",
        "label_budget",
        "labels_used",
        "seed",
        "num_timesteps",
        "command",
        "wall_time_s",
        "teacher_wall_s",
    )
    return {f"from_{k}": config[k] for k in keys if k in config}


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
    env, model = _setup(algo, seed, check_scenario(config["scenario"]), hp, run)
    if "init" in config:
        from agents.online.regularised import attach_prior

        try:
            attach_prior(model, config["init"]["path"])
        except TrainingError:
            env.close()
            raise
    append_command(run, command)
    config.setdefault("resumes", []).append({"command": command or "", "timesteps": int(timesteps)})
    return _learn(run, config, hp, env, model, False, progress_bar, verbose, callbacks)


def _setup(
    algo: str, seed: int, scenario: Mixture, hp: dict[str, Any], resume: Path | None = None
) -> tuple[VecNormalize | VecMonitor, BaseAlgorithm]:
    """The training env and the model (new, or loaded from the run ``resume``); writes nothing.

    Raises:
        TrainingError: whatever the env or the algorithm refuses, as one line.
    """
    cls = ALGOS[algo]
    prior_kwargs: dict[str, Any] = {}
    if algo == "ppo":
        from agents.online.regularised import PRIOR_KEYS, PriorRegularisedPPO, uses_prior

        if uses_prior(hp):
            cls = PriorRegularisedPPO
            prior_kwargs = {k: hp[k] for k in (*PRIOR_KEYS, "critic_warmup")}
    pin_threads(int(hp["numba_threads"]), int(hp["torch_threads"]))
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
    kwargs = algo_kwargs(algo, hp, cast("tuple[int, ...]", env.action_space.shape)[0])
    policy: Any = hp["policy"]
    if hp.get("privileged_critic"):
        # the actor reads the design's columns, the critic also the privileged ones after them
        policy = PrivilegedCriticPolicy
        n_actor = _design_of_env(env).obs_size
        kwargs["policy_kwargs"] = {**dict(kwargs.get("policy_kwargs") or {}), "n_actor": n_actor}
    try:
        model = cls(policy, env, seed=seed, device="cpu", verbose=0, **kwargs, **prior_kwargs)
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
    scenario = check_scenario(config["scenario"])
    formats = ["csv", "tensorboard"] if _has_tensorboard() else ["csv"]
    if verbose >= 2:
        formats.append("stdout")
    logger = configure(str(run / "logs"), formats)
    model.set_logger(logger)
    score_key = best_key(hp)
    best = float(config.get(score_key, np.inf))
    validation = ValidationCallback(
        run,
        scenario,
        hp,
        best=best,
        design=_design_of_env(env),
        at_start=reset and "init" in config,
    )
    validation.verbose = verbose
    callbacks: list[BaseCallback] = [validation]
    if int(hp.get("critic_warmup", 0)) > 0:
        from agents.online.finetune import CriticWarmup

        callbacks.append(CriticWarmup(int(hp["critic_warmup"])))
    if int(hp["checkpoint_freq"]) > 0:
        callbacks.append(
            CheckpointCallback(
                max(int(hp["checkpoint_freq"]) // int(hp["n_envs"]), 1),
                str(run / "checkpoints"),
                name_prefix="model",
                save_vecnormalize=True,
            )
        )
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
    write_config(run, config)
    env.close()
    if interrupted:
        # the line train.py prints (agents/cli.py)
        raise KeyboardInterrupt(
            f"{run}: interrupted at {model.num_timesteps} steps; model saved, continue with "
            f"`python train.py --resume {run}`"
        )
    if verbose:
        print(
            f"{run}: {model.num_timesteps} steps in {wall:.0f} s; best validation "
            f"{validation.score_by} {validation.best:.4g}"
        )
    return run


def _design_of_env(env: Any) -> Design:
    """The design of the training env under its VecNormalize/VecMonitor wrappers."""
    while not isinstance(env, AlkylationSB3VecEnv):
        env = env.venv
    return env.design


def _reward_scales_record(env: Any) -> dict[str, float] | None:
    """Each family's ``reward_scale`` (None: all the config's)."""
    venv = env
    while not isinstance(venv, AlkylationSB3VecEnv):
        venv = venv.venv
    scales = {str(sc): float(p.config.reward_scale) for sc, p in zip(venv.scenarios, venv.parts)}
    return scales if len(set(scales.values())) > 1 else None


def _privileged_record(env: Any) -> dict[str, Any]:
    """``privileged_signals``: the columns only the critic reads (none without them)."""
    venv = env
    while not isinstance(venv, AlkylationSB3VecEnv):
        venv = venv.venv
    return {} if venv.signals is None else {"privileged_signals": list(SIGNALS)}


def _design_record(env: Any) -> dict[str, Any]:
    return jsonable(_design_of_env(env).describe())


def _has_tensorboard() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True
