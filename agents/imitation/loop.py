"""The DAgger loop, written once: rollouts on a source's plants, the teacher's labels, the
student fitted to the aggregate, validation, checkpoints.

A :class:`PlantSource` says which sub-envs (each with its design and teacher) an iteration
rolls out on and which generators it draws from: the mixture's families
(:class:`agents.imitation.dagger.FamilyPlants`) or fresh plants from a declared physical
distribution (:class:`agents.imitation.physical.PhysicalPlants`). :func:`run_dagger` runs the
iterations and writes the run's files; the algorithm is described in :mod:`agents.imitation.dagger`.
"""

from __future__ import annotations

import copy
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, cast

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger, configure
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize

from agents.common.callbacks import ValidationCallback, save_model
from agents.common.hyperparams import (
    SEED_STRIDE,
    TrainingError,
    best_key,
    load_hyperparams,
)
from agents.env.designs import Design, design_action
from agents.env.mixture import Mixture, as_mixture
from agents.env.vec_env import AlkylationSB3VecEnv
from agents.files.runs import write_config
from alkyl_gym.env import AlkylationVectorEnv

#: VecNormalize's defaults, used for the student's input normalisation.
EPSILON, CLIP_OBS = 1e-8, 10.0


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


def student_model(scenario: Mixture, design: Design, seed: int, n_envs: int) -> PPO:
    """A PPO model with ppo.yml's network on the design's spaces: the student's policy, in the
    form that ``train.py --algo ppo`` would fine-tune (a VecNormalize holds its statistics)."""
    hp = load_hyperparams("ppo", {})
    mixture = as_mixture(scenario)
    venv = VecNormalize(
        AlkylationSB3VecEnv(max(n_envs, len(mixture)), mixture, design=design),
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


def set_statistics(vn: VecNormalize, X: np.ndarray) -> None:
    """The aggregate's statistics into the student's input normalisation (VecNormalize's
    numbers, so that the saved model and a PPO fine-tuning read the same)."""
    rms = cast(RunningMeanStd, vn.obs_rms)
    rms.mean = X.mean(axis=0).astype(np.float64)
    rms.var = X.var(axis=0).astype(np.float64)
    rms.count = float(len(X))


class PlantSource(Protocol):
    """Where the DAgger loop's plants come from, iteration by iteration."""

    def parts(self, it: int) -> tuple[list[TaughtPart], list[list[int]]]:
        """Iteration ``it``'s sub-envs (each with its design and teacher) and episode seeds."""
        ...

    def done(self, parts: list[TaughtPart]) -> None:
        """Called after the iteration's rollouts on ``parts``."""
        ...

    def rngs(self, it: int) -> tuple[np.random.Generator, np.random.Generator]:
        """Iteration ``it``'s generators: the rollouts' (the teacher's share) and the fit's."""
        ...

    def close(self) -> None:
        """Called once, after the last iteration."""
        ...


#: The loop's counters, as a checkpoint's ``state.json`` holds them.
COUNTS = ("it", "used", "steps", "clipped", "teacher_s", "wall_s")


@dataclass
class Loop:
    """One DAgger run's moving parts: the student and its optimiser, the validation, the
    aggregate so far and the counters."""

    model: PPO
    vn: VecNormalize
    optimizer: torch.optim.Optimizer
    validation: ValidationCallback
    logger: Logger
    counts: dict[str, Any] = field(default_factory=lambda: dict.fromkeys(COUNTS, 0))
    X: np.ndarray | None = None
    Y: np.ndarray | None = None


def _start(
    run: Path, model: PPO, design: Design, validation_on: Mixture, hp: dict[str, Any], verbose: int
) -> Loop:
    """The logger, the validation (after iterations, not every ``eval_freq`` steps) and the
    optimiser of a run whose student is ``model``."""
    vn = model.get_vec_normalize_env()
    assert vn is not None
    logger = configure(str(run / "logs"), ["csv"])
    model.set_logger(logger)
    validation = ValidationCallback(run, validation_on, {**hp, "eval_freq": 0}, design=design)
    validation.verbose = verbose
    validation.init_callback(model)
    optimizer = torch.optim.Adam(model.policy.parameters(), lr=float(hp["learning_rate"]))
    return Loop(model, vn, optimizer, validation, logger)


def _iterate(loop: Loop, source: PlantSource, it: int, hp: dict[str, Any]) -> tuple[float, float]:
    """Iteration ``it``: the rollouts with the teacher's share ``beta_it``, their labels added to
    the aggregate, the student fitted to all of it; returns (beta, the last loss)."""
    beta = float(hp["beta"]) * float(hp["beta_decay"]) ** it if it else float(hp["beta"])
    parts, seeds = source.parts(it)
    rollout_rng, fit_rng = source.rngs(it)
    X, Y, st = dagger_rollout(parts, loop.model, loop.vn, beta, rollout_rng, seeds)
    source.done(parts)
    c = loop.counts
    c["used"] += int(st["labels"])
    c["steps"] += int(st["kept"])
    c["clipped"] += int(st["clipped"])
    c["teacher_s"] += float(st["teacher_s"])
    loop.X = X if loop.X is None else np.concatenate([loop.X, X])
    loop.Y = Y if loop.Y is None else np.concatenate([loop.Y, Y])
    set_statistics(loop.vn, loop.X)
    Xn = np.asarray(loop.vn.normalize_obs(loop.X), dtype=np.float32)
    loss = fit_student(loop.model, loop.optimizer, Xn, loop.Y, hp, fit_rng)
    loop.model.num_timesteps = int(c["steps"])
    return beta, loss


def _log(loop: Loop, it: int, beta: float, loss: float, wall: float) -> None:
    """Iteration ``it``'s row of ``logs/progress.csv``."""
    c, steps = loop.counts, int(loop.counts["steps"])
    assert loop.X is not None
    for key, value in (
        ("dagger/iteration", it),
        ("dagger/beta", beta),
        ("dagger/loss", loss),
        ("dagger/labels", c["used"]),
        ("dagger/aggregate", len(loop.X)),
        ("dagger/label_clipped", c["clipped"] / max(steps, 1)),
        ("dagger/teacher_s", c["teacher_s"]),
        ("time/wall_s", wall),
        ("time/total_timesteps", steps),
    ):
        loop.logger.record(key, value)
    loop.logger.dump(steps)


def save_checkpoint(loop: Loop, ckpt: Path) -> None:
    """The aggregate, the student and the optimiser after the last iteration, and the counters:
    what :func:`load_checkpoint` continues from."""
    assert loop.X is not None and loop.Y is not None
    ckpt.mkdir(exist_ok=True)
    np.savez(ckpt / "aggregate.npz", X=loop.X, Y=loop.Y)
    torch.save(loop.model.policy.state_dict(), ckpt / "policy.pt")
    torch.save(loop.optimizer.state_dict(), ckpt / "optimizer.pt")
    state = {"counts": loop.counts, "best": loop.validation.best}
    (ckpt / "state.json").write_text(json.dumps(state))


def load_checkpoint(loop: Loop, ckpt: Path) -> None:
    """The state :func:`save_checkpoint` wrote, into ``loop``."""
    state = json.loads((ckpt / "state.json").read_text())
    loop.counts.update(state["counts"])
    loop.validation.best = float(state["best"])
    data = np.load(ckpt / "aggregate.npz")
    loop.X, loop.Y = data["X"], data["Y"]
    set_statistics(loop.vn, loop.X)  # the next rollout's student reads them
    loop.model.policy.load_state_dict(torch.load(ckpt / "policy.pt", weights_only=True))
    loop.optimizer.load_state_dict(torch.load(ckpt / "optimizer.pt", weights_only=True))


def _finish(
    run: Path, config: dict[str, Any], loop: Loop, hp: dict[str, Any], iterations: int, wall: float
) -> None:
    """The final model (and as the best one if no validation ran) and the run's totals."""
    save_model(loop.model, run)
    if loop.validation.best == np.inf:
        save_model(loop.model, run / "best")
    c, steps = loop.counts, int(loop.counts["steps"])
    config.update(
        {
            "labels_used": int(c["used"]),
            "num_timesteps": steps,
            "iterations": iterations,
            "label_clipped_fraction": round(c["clipped"] / max(steps, 1), 4),
            "teacher_wall_s": round(float(c["teacher_s"]), 1),
            "wall_time_s": round(wall, 1),
            best_key(hp): float(loop.validation.best),
        }
    )
    write_config(run, config)


def student_snapshot(model: PPO) -> dict[str, Any]:
    """The student as it stands (weights and input statistics): what an interrupt keeps."""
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


def run_dagger(
    source: PlantSource,
    run: Path,
    config: dict[str, Any],
    model: PPO,
    design: Design,
    hp: dict[str, Any],
    iterations: int,
    validation_on: Mixture,
    verbose: int = 1,
    checkpoint: Path | None = None,
    resume: bool = False,
) -> Path:
    """The DAgger loop: ``iterations`` times, rollouts on the ``source``'s plants, labels, the
    student fitted to the aggregate, validation on ``validation_on`` every ``eval_every``
    iterations (and after the last); the run's files written into ``run``. With
    ``checkpoint``, the state after each iteration is kept there (``resume``: continued)."""
    loop = _start(run, model, design, validation_on, hp, verbose)
    if resume and checkpoint is not None:
        load_checkpoint(loop, checkpoint)
        if verbose:
            print(f"resuming {run} at iteration {loop.counts['it']}")
    t0 = time.perf_counter() - float(loop.counts["wall_s"])
    # what an interrupt keeps: the student after the last completed iteration (a resumed
    # run's from its checkpoint)
    snapshot = student_snapshot(model) if resume and int(loop.counts["it"]) else None
    try:
        for it in range(int(loop.counts["it"]), iterations):
            _one_iteration(loop, source, it, hp, iterations, t0, verbose)
            if checkpoint is not None:
                save_checkpoint(loop, checkpoint)
            snapshot = student_snapshot(model)
    except KeyboardInterrupt:
        loop.logger.close()
        source.close()
        c = loop.counts
        config.update({"labels_used": int(c["used"]), "num_timesteps": int(c["steps"])})
        hint = (
            "; continue with the same command and `--hyperparams resume=true`"
            if checkpoint is not None
            else ""
        )
        raise save_interrupted(
            model,
            run,
            config,
            snapshot,
            int(c["it"]) if snapshot is not None else 0,
            iterations,
            loop.validation.best != np.inf,
            hint,
        ) from None
    loop.logger.close()
    source.close()
    wall = time.perf_counter() - t0
    _finish(run, config, loop, hp, iterations, wall)
    if verbose:
        c, v = loop.counts, loop.validation
        print(
            f"{run}: {c['used']} labels, {c['steps']} steps in {wall:.0f} s (teacher "
            f"{c['teacher_s']:.0f} s); best validation {v.score_by} {v.best:.4g}"
        )
    return run


def _one_iteration(
    loop: Loop,
    source: PlantSource,
    it: int,
    hp: dict[str, Any],
    iterations: int,
    t0: float,
    verbose: int,
) -> None:
    """Iteration ``it`` of :func:`run_dagger`: rollouts and fit, its log row, validation."""
    beta, loss = _iterate(loop, source, it, hp)
    wall = time.perf_counter() - t0
    _log(loop, it, beta, loss, wall)
    if verbose:
        used = loop.counts["used"]
        print(
            f"dagger {it + 1}/{iterations}: {used} labels, beta {beta:.2f}, "
            f"loss {loss:.4g}, {wall:.0f} s",
            flush=True,
        )
    loop.validation.num_timesteps = int(loop.counts["steps"])
    every = int(hp["eval_every"])
    if every and ((it + 1) % every == 0 or it == iterations - 1):
        loop.validation.evaluate()
    loop.counts["it"] = it + 1
    loop.counts["wall_s"] = time.perf_counter() - t0


def count_iterations(hp: dict[str, Any], n_steps: int, what: str = "envs") -> int:
    """How many iterations spend the label budget; a TrainingError if they pass the run's
    training seeds."""
    n_envs = int(hp["n_envs"])
    iterations = math.ceil(int(hp["labels"]) / (n_envs * n_steps))
    if iterations * n_envs > SEED_STRIDE:
        raise TrainingError(
            f"{iterations} iterations x {n_envs} {what} pass the {SEED_STRIDE} training seeds of a run"
        )
    return iterations


__all__ = [
    "PlantSource",
    "TaughtPart",
    "count_iterations",
    "dagger_rollout",
    "fit_student",
    "run_dagger",
    "save_interrupted",
    "student_model",
    "student_snapshot",
]
