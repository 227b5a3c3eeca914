"""DAgger: a student that sees only the observation, taught by a teacher that reads the plant.

``python train.py --algo dagger --teacher nmpc_oracle --labels 20000 --design estimator
--scenario nominal,load`` runs the dataset-aggregation loop of Ross, Gordon and Bagnell
(2011) on the train split:

1. **rollouts**: every sub-env runs one episode; the action applied at each step is the
   teacher's with probability ``beta_i`` and the student's otherwise (``beta_0 = beta``,
   ``beta_i = beta * beta_decay**i``: by default the teacher drives the first iteration, the
   student every later one);
2. **labels**: at every visited state the teacher, given the env's ``info`` (the true state,
   the interval's plant parameters, the true heat generation), says what it would do; its
   coolant is turned into the design's action (:func:`agents.offline.transitions.design_action`: for the
   residual designs ``(u_teacher - u_PI) / scale``, clipped to [-1, 1]);
3. **regression**: the student's action mean regresses the labels of *all* iterations so far
   (mean squared error, Adam), its inputs normalised by the aggregate's statistics.

The run stops when the label budget ``labels`` is spent (a teacher call on one env for one
step is one label, whether or not its row is kept). The student is the actor of an SB3 PPO
policy (``agents/hyperparams/ppo.yml``'s network), saved as every run's model is
(``policy.pt`` + ``policy.json``, and SB3's ``model.zip`` with its ``vecnormalize.pkl``), so
:func:`agents.load_policy` loads it and PPO can fine-tune it. The run's ``config.yml`` records
``algo: dagger``, ``student: ppo``, the teacher, the label budget and the labels used, and the
teacher's share of the wall time. Validation is the online agents' (:mod:`agents.env.callbacks`):
train-split seeds from 900000 on, after every ``eval_every`` iterations.

The student reads what its design computes from the observation alone; the teacher's ``info``
never reaches it.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize

from agents.env.callbacks import ValidationCallback, save_model
from agents.env.designs import Design, make_design
from agents.env.mixture import split_scenarios
from agents.env.vec_env import AlkylationSB3VecEnv
from agents.files.runs import append_command, new_run_folder, run_config, write_config
from agents.offline.transitions import design_action
from agents.online.hyperparams import (
    SEED_STRIDE,
    TrainingError,
    best_key,
    check_run_seed,
    load_hyperparams,
)
from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.util import jsonable, pin_threads

#: Defaults of a DAgger run (``--hyperparams key=value`` overrides any of them).
DEFAULTS: dict[str, Any] = {
    "teacher": "nmpc_oracle",  # a baselines.registry name; a privileged one reads `info`
    "labels": 20_000,  # the label budget: teacher calls (one env, one step)
    "n_envs": 9,  # sub-envs per iteration, shared out over the mixture's families
    "beta": 1.0,  # the teacher's share of the applied actions in the first iteration
    "beta_decay": 0.0,  # beta_i = beta * beta_decay**i
    "n_updates": 500,  # gradient steps after each iteration
    "batch_size": 256,
    "learning_rate": 1e-3,
    "design": "estimator",
    "design_kwargs": {},
    "history": 0,
    "eval_every": 1,  # iterations between validations
    "eval_episodes": 16,
    "validation_score": "ratio",
    "torch_threads": 1,
    "numba_threads": 1,
}
#: VecNormalize's defaults, used for the student's input normalisation.
EPSILON, CLIP_OBS = 1e-8, 10.0


def check_settings(hp: dict[str, Any]) -> None:
    """Raises TrainingError for a setting out of range (before anything is built or written)."""
    unknown = sorted(set(hp) - set(DEFAULTS))
    if unknown:
        raise TrainingError(f"dagger does not take {unknown}; its settings: {', '.join(DEFAULTS)}")
    for key in ("labels", "n_envs", "n_updates", "batch_size", "eval_every", "eval_episodes"):
        v = hp[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < (0 if key == "eval_every" else 1):
            raise TrainingError(f"`{key}` must be a positive integer, got {v!r}")
    for key in ("beta", "beta_decay"):
        v = hp[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
            raise TrainingError(f"`{key}` must be a number in [0, 1], got {v!r}")
    lr = hp["learning_rate"]
    if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not 0 < lr < math.inf:
        raise TrainingError(f"`learning_rate` must be a positive number, got {lr!r}")
    if hp["validation_score"] not in ("isec", "ratio", "worst"):
        raise TrainingError(
            f"`validation_score` must be isec, ratio or worst, got {hp['validation_score']!r}"
        )


class TaughtPart:
    """One family's sub-envs: the env (with its info), the design's and the teacher's state."""

    def __init__(self, scenario: Any, n: int, design: Design, teacher: str) -> None:
        from baselines.registry import POLICIES, make_policy

        self.env = AlkylationVectorEnv(num_envs=n, scenario=scenario, split="train")
        self.n = n
        self.design = design
        self.teacher = make_policy(teacher, self.env)
        self.privileged = POLICIES[teacher].privileged
        self.teacher_state: np.ndarray | None = None

    def executed(self, tstate: np.ndarray, action: np.ndarray) -> None:
        """Tell the teacher what was requested in its stead. The NMPC learns the rate limit
        by comparing its last request with the applied coolant: after a student's step it
        would take the student's smaller move for a cut of its own and learn a limit far
        below the plant's. Its last request becomes the executed one."""
        col = getattr(self.teacher, "U_REQ", None)
        if col is not None:
            tstate[:, col] = self.env.config.action_to_coolant(action).ravel()


def student_model(scenario: str, design: Design, seed: int, n_envs: int) -> PPO:
    """A PPO model with ppo.yml's network on the design's spaces: the student's policy, in the
    form that ``train.py --algo ppo`` would fine-tune (a VecNormalize holds its statistics)."""
    hp = load_hyperparams("ppo", {})
    venv = VecNormalize(
        AlkylationSB3VecEnv(max(n_envs, len(split_scenarios(scenario))), scenario, design=design),
        norm_obs=True,
        norm_reward=False,
        epsilon=EPSILON,
        clip_obs=CLIP_OBS,
    )
    return PPO(
        "MlpPolicy",
        venv,
        seed=seed,
        device="cpu",
        verbose=0,
        policy_kwargs=dict(hp["policy_kwargs"]),
    )


def _action_mean(model: PPO, features: torch.Tensor) -> torch.Tensor:
    """The student's action mean (the deterministic action before clipping)."""
    policy = model.policy
    extracted = policy.extract_features(features, policy.pi_features_extractor)
    latent = policy.mlp_extractor.forward_actor(cast(torch.Tensor, extracted))
    return policy.action_net(latent)


def dagger_rollout(
    parts: list[TaughtPart],
    model: PPO,
    vn: VecNormalize,
    beta: float,
    rng: np.random.Generator,
    seeds: list[list[int]],
) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """One episode per sub-env; (raw features, labels, counts) of the steps before each ends."""
    X, Y = [], []
    stats = {"labels": 0, "teacher_s": 0.0, "clipped": 0, "kept": 0, "terminated": 0}
    for k, part in enumerate(parts):
        obs, info = part.env.reset(seed=seeds[k])
        dstate = part.design.init_state(part.n)
        tstate = None
        alive = np.ones(part.n, dtype=bool)
        for t in range(part.env.config.n_steps):
            fresh = np.full(part.n, t == 0)
            feats = part.design.observe(dstate, obs, fresh)
            with torch.no_grad():
                norm = torch.as_tensor(np.asarray(vn.normalize_obs(feats)), dtype=torch.float32)
                a_student = np.clip(_action_mean(model, norm).numpy(), -1.0, 1.0)
            t0 = time.perf_counter()
            if part.privileged:
                u, tstate = part.teacher.predict(obs, tstate, fresh, True, info=info)
            else:
                u, tstate = part.teacher.predict(obs, tstate, fresh, True)
            stats["teacher_s"] += time.perf_counter() - t0
            stats["labels"] += part.n
            raw = design_action(part.design, dstate, np.asarray(u).reshape(part.n, 1))
            label = np.clip(raw, -1.0, 1.0)
            stats["clipped"] += int(np.sum((np.abs(raw) > 1.0)[alive]))
            stats["kept"] += int(alive.sum())
            X.append(feats[alive])
            Y.append(label[alive])
            mix = rng.random(part.n) < beta
            applied = np.where(mix[:, None], label, a_student)
            action = part.design.act(dstate, applied)
            part.executed(tstate, action)
            obs, _, term, trunc, info = part.env.step(action)
            stats["terminated"] += int(np.sum(term & alive))
            alive &= ~(term | trunc)
            if not alive.any():
                break
        part.teacher_state = tstate
    return np.concatenate(X), np.concatenate(Y).astype(np.float32), stats


def fit_student(
    model: PPO,
    optimizer: torch.optim.Optimizer,
    X: np.ndarray,
    Y: np.ndarray,
    hp: dict[str, Any],
    rng: np.random.Generator,
) -> float:
    """``n_updates`` Adam steps of the action mean on (X, Y) (already normalised); last loss."""
    x, y = torch.as_tensor(X), torch.as_tensor(Y)
    loss = torch.zeros(())
    for _ in range(int(hp["n_updates"])):
        idx = torch.as_tensor(rng.integers(0, len(x), size=min(int(hp["batch_size"]), len(x))))
        loss = torch.mean((_action_mean(model, x[idx]) - y[idx]) ** 2)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return float(loss.detach())


def student_snapshot(model: PPO) -> dict[str, Any]:
    """The student as it stands (weights and input statistics): what an interrupt keeps."""
    import copy

    rms = cast(RunningMeanStd, cast(VecNormalize, model.get_vec_normalize_env()).obs_rms)
    return {
        "policy": copy.deepcopy(model.policy.state_dict()),
        "rms": (np.copy(rms.mean), np.copy(rms.var), float(rms.count)),
    }


def save_interrupted(
    model: PPO,
    run: Path,
    config: dict[str, Any],
    snapshot: dict[str, Any] | None,
    done: int,
    iterations: int,
    validated: bool,
    hint: str = "",
) -> KeyboardInterrupt:
    """The interrupt of a DAgger run (:func:`agents.files.runs.interrupted_run`): the student
    of ``snapshot`` (after ``done`` completed iterations) saved as the run's model, and as
    ``best/`` if no validation kept one; with no iteration done, nothing and no folder."""
    from agents.files.runs import interrupted_run

    if snapshot is None or done == 0:
        return interrupted_run(run, config, None)
    model.policy.load_state_dict(snapshot["policy"])
    rms = cast(RunningMeanStd, cast(VecNormalize, model.get_vec_normalize_env()).obs_rms)
    rms.mean, rms.var, rms.count = snapshot["rms"]
    save_model(model, run)
    if not validated:
        save_model(model, run / "best")
    config["iterations"] = done
    kept = f"the student after {done} of {iterations} iterations"
    if validated:
        kept += " (best/: the best validated so far)"
    return interrupted_run(run, config, kept, hint)


def train_dagger(
    scenario: str = "nominal",
    seed: int = 0,
    out: str | Path = "runs",
    name: str | None = None,
    hyperparams: dict[str, Any] | None = None,
    verbose: int = 1,
    command: str | None = None,
) -> Path:
    """Run DAgger on ``scenario``'s train split and write a run folder; returns its path."""
    hp = {**DEFAULTS, **dict(hyperparams or {})}
    check_settings(hp)
    check_run_seed(seed)
    scenarios = split_scenarios(scenario)
    n_envs = int(hp["n_envs"])
    if n_envs < len(scenarios):
        raise TrainingError(
            f"need at least one sub-env per family: n_envs={n_envs} for {len(scenarios)}"
        )
    pin_threads(int(hp["numba_threads"]), int(hp["torch_threads"]))
    torch.manual_seed(seed)
    try:
        design = make_design(
            {"name": hp["design"], **dict(hp["design_kwargs"] or {})}, history=int(hp["history"])
        )
        sizes = [len(a) for a in np.array_split(np.arange(n_envs), len(scenarios))]
        parts = [
            TaughtPart(sc, k, make_design(design.describe()), str(hp["teacher"]))
            for sc, k in zip(scenarios, sizes)
        ]
    except (TypeError, ValueError) as exc:
        raise TrainingError(f"cannot build the run: {exc}") from exc
    iterations = math.ceil(int(hp["labels"]) / (n_envs * parts[0].env.config.n_steps))
    if iterations * n_envs > SEED_STRIDE:
        raise TrainingError(
            f"{iterations} iterations x {n_envs} envs pass the {SEED_STRIDE} training seeds of a run"
        )
    model = student_model(scenario, design, seed, n_envs)
    vn = model.get_vec_normalize_env()
    assert vn is not None
    label = "-".join(Path(str(sc)).stem for sc in scenarios)
    run = new_run_folder(Path(out), name or f"dagger_{label}_s{seed}")
    config = run_config(
        run,
        "dagger",
        scenario,
        seed,
        int(hp["eval_episodes"]),
        command,
        training_seeds=f"{seed * SEED_STRIDE}..{seed * SEED_STRIDE + iterations * n_envs - 1} (iteration i: {n_envs} episodes from {seed * SEED_STRIDE} + {n_envs} i)",
        student="ppo",
        history=int(hp["history"]),
        design=jsonable(design.describe()),
        teacher=hp["teacher"],
        label_budget=int(hp["labels"]),
        validation_score=hp["validation_score"],
        normalize={"norm_obs": True, "norm_reward": False},
        hyperparams=jsonable(hp),
    )
    write_config(run, config)
    append_command(run, command)
    logger = configure(str(run / "logs"), ["csv"])
    model.set_logger(logger)
    # validation runs after iterations (below), not every `eval_freq` steps
    validation = ValidationCallback(run, scenario, {**hp, "eval_freq": 0}, design=design)
    validation.verbose = verbose
    validation.init_callback(model)
    rng = np.random.default_rng(seed)
    optimizer = torch.optim.Adam(model.policy.parameters(), lr=float(hp["learning_rate"]))
    X_all: list[np.ndarray] = []
    Y_all: list[np.ndarray] = []
    used = steps = clipped = 0
    teacher_s = 0.0
    t0 = time.perf_counter()

    def episode_seeds(it: int) -> list[list[int]]:
        """Iteration ``it``'s episode seeds, one per sub-env (an unseeded reset would draw
        its episodes from the OS's entropy, and the run would not repeat)."""
        start = seed * SEED_STRIDE + it * n_envs
        return [[start + sum(sizes[:k]) + j for j in range(n)] for k, n in enumerate(sizes)]

    snapshot: dict[str, Any] | None = None
    done = 0  # iterations completed
    try:
        for it in range(iterations):
            beta = float(hp["beta"]) * float(hp["beta_decay"]) ** it if it else float(hp["beta"])
            X, Y, st = dagger_rollout(parts, model, vn, beta, rng, episode_seeds(it))
            X_all.append(X)
            Y_all.append(Y)
            used += int(st["labels"])
            steps += int(st["kept"])
            clipped += int(st["clipped"])
            teacher_s += float(st["teacher_s"])
            Xa, Ya = np.concatenate(X_all), np.concatenate(Y_all)
            # the aggregate's statistics normalise the student's input (VecNormalize's numbers, so
            # that the saved model and a PPO fine-tuning read the same)
            rms = cast(RunningMeanStd, vn.obs_rms)
            rms.mean = Xa.mean(axis=0).astype(np.float64)
            rms.var = Xa.var(axis=0).astype(np.float64)
            rms.count = float(len(Xa))
            Xn = np.asarray(vn.normalize_obs(Xa), dtype=np.float32)
            loss = fit_student(model, optimizer, Xn, Ya, hp, rng)
            model.num_timesteps = steps
            for key, value in (
                ("dagger/iteration", it),
                ("dagger/beta", beta),
                ("dagger/loss", loss),
                ("dagger/labels", used),
                ("dagger/aggregate", len(Xa)),
                ("dagger/label_clipped", clipped / max(steps, 1)),
                ("dagger/teacher_s", teacher_s),
                ("time/wall_s", time.perf_counter() - t0),
                ("time/total_timesteps", steps),
            ):
                logger.record(key, value)
            logger.dump(steps)
            if verbose:
                print(
                    f"dagger {it + 1}/{iterations}: {used} labels, beta {beta:.2f}, loss {loss:.4g}"
                )
            validation.num_timesteps = steps
            if int(hp["eval_every"]) and (
                (it + 1) % int(hp["eval_every"]) == 0 or it == iterations - 1
            ):
                validation.evaluate()
            done = it + 1
            snapshot = student_snapshot(model)
    except KeyboardInterrupt:
        logger.close()
        for part in parts:
            part.env.close()
        config.update({"labels_used": used, "num_timesteps": steps})
        raise save_interrupted(
            model, run, config, snapshot, done, iterations, validation.best != np.inf
        ) from None
    logger.close()
    wall = time.perf_counter() - t0
    save_model(model, run)
    if validation.best == np.inf:
        save_model(model, run / "best")
    config.update(
        {
            "labels_used": used,
            "num_timesteps": steps,
            "iterations": iterations,
            "label_clipped_fraction": round(clipped / max(steps, 1), 4),
            "teacher_wall_s": round(teacher_s, 1),
            "wall_time_s": round(wall, 1),
            best_key(hp): float(validation.best),
        }
    )
    write_config(run, config)
    for part in parts:
        part.env.close()
    if verbose:
        print(
            f"{run}: {used} labels, {steps} steps in {wall:.0f} s (teacher {teacher_s:.0f} s); "
            f"best validation {validation.score_by} {validation.best:.4g}"
        )
    return run


__all__ = ["DEFAULTS", "check_settings", "train_dagger"]
