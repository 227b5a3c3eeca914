"""PPO fine-tuning of a distilled student: ``train.py --algo ppo --init RUN``.

A DAgger student (:mod:`agents.imitation.dagger`) imitates its teacher as well as its inputs allow; RL
on the env's own reward can then improve it where imitation leaves a gap (the teacher reads
the plant, the student does not, so the teacher's action is not always the best one from what
the student sees). Three things keep the first PPO updates from undoing the distillation:

1. **the student's input statistics are frozen**: the fine-tuning env normalises the
   observation with the student's numbers (:class:`FrozenRunningMeanStd`), so the actor reads
   what it was trained on; updating them would shift every input under the trained weights;
2. **the critic is warmed up first**: for ``critic_warmup`` env steps the actor's weights
   (``mlp_extractor.policy_net``, ``action_net``, ``log_std``) do not move and PPO fits the
   value function alone (:class:`CriticWarmup`), so that the first policy-gradient steps see
   advantages from a critic of *this* policy rather than of a random initialisation;
3. **the exploration noise starts small**: ``log_std`` is the new run's ``log_std_init``
   (``policy_kwargs``), not the student's, which regression never trained.

The student's weights are read from its ``policy.pt`` + ``policy.json`` (no pickle); its run's
``config.yml`` must have the same design, history and network as the fine-tuning run (the
design and history are taken from it). The validation of the student itself is the run's
first row (at step 0), so the model kept as ``best/`` is never worse on the validation seeds
than the student it started from.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize

from agents.common.hyperparams import TrainingError
from agents.files.policy import read_run_config
from agents.files.safe_io import has_safe, load_safe

#: The actor's parameters in SB3's ``ActorCriticPolicy`` (separate pi and vf networks).
ACTOR_PREFIXES = ("mlp_extractor.policy_net.", "action_net.", "log_std")


class FrozenRunningMeanStd(RunningMeanStd):
    """Running statistics that no longer update: the student's input normalisation, kept."""

    def update(self, arr: np.ndarray) -> None:
        return None


def init_settings(init: str | Path) -> dict[str, Any]:
    """What a fine-tuning run takes from the student's run: its design and history.

    Raises:
        TrainingError: not a run folder, no safe policy files, or not a PPO-shaped student.
    """
    run = Path(init)
    try:
        config = read_run_config(run)
    except ValueError as exc:
        raise TrainingError(f"--init: {exc}") from exc
    student = config.get("student", config.get("algo"))
    if student != "ppo":
        raise TrainingError(
            f"--init {str(run)!r}: a PPO-shaped policy is needed (a dagger run or a ppo run), "
            f"it holds {student!r}"
        )
    if not has_safe(student_folder(run)):
        raise TrainingError(
            f"--init {str(run)!r}: no policy.pt + policy.json in {student_folder(run)}"
        )
    design = dict(config.get("design") or {})
    if not design.get("name"):
        raise TrainingError(f"--init {str(run)!r}: its config.yml records no design")
    return {
        "design": design["name"],
        "design_kwargs": {k: v for k, v in design.items() if k not in ("name", "history")},
        "history": int(config.get("history") or design.get("history") or 0),
        "init_config": config,
    }


def student_folder(run: Path) -> Path:
    """The student's model: its ``best/`` (the model validation kept) if there is one."""
    best = run / "best"
    return best if has_safe(best) else run


def warm_start(model: BaseAlgorithm, env: Any, init: str | Path) -> dict[str, Any]:
    """Load the student's weights into ``model``'s policy (all but ``log_std``) and its input
    statistics, frozen, into ``env``'s VecNormalize; returns what was loaded, for config.yml.

    Raises:
        TrainingError: the student's network or input does not fit the fine-tuning run's.
    """
    folder = student_folder(Path(init))
    try:
        _, policy, normalizer = load_safe(folder)
    except ValueError as exc:
        raise TrainingError(f"--init: {exc}") from exc
    state = {k: v for k, v in policy.state_dict().items() if k != "log_std"}
    target = model.policy.state_dict()
    wrong = sorted(
        k for k, v in state.items() if k not in target or tuple(target[k].shape) != tuple(v.shape)
    )
    missing = sorted(k for k in target if k not in state and k != "log_std")
    if wrong or missing:
        raise TrainingError(
            f"--init {folder}: the student's network does not fit this run's "
            f"(mismatched {wrong[:4]}, missing {missing[:4]}); use the student's policy_kwargs"
        )
    model.policy.load_state_dict({**target, **state})
    if not isinstance(env, VecNormalize) or not env.norm_obs:
        raise TrainingError(
            "--init needs normalize.norm_obs: true (the student's inputs are normalised)"
        )
    if normalizer is None or not normalizer.norm_obs:
        raise TrainingError(f"--init {folder}: the student has no input normalisation")
    if normalizer.mean.shape != cast(RunningMeanStd, env.obs_rms).mean.shape:
        raise TrainingError(f"--init {folder}: its input has another size than this run's design")
    rms = FrozenRunningMeanStd(shape=normalizer.mean.shape)
    rms.mean, rms.var, rms.count = normalizer.mean.copy(), normalizer.var.copy(), 1e12
    cast(Any, env).obs_rms = rms  # VecNormalize types it as a dict for dict spaces too
    env.epsilon, env.clip_obs = normalizer.epsilon, normalizer.clip_obs
    return {"path": str(init), "model": str(folder)}


class CriticWarmup(BaseCallback):
    """Holds the actor's weights still for the first ``steps`` env steps (the critic learns)."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = int(steps)
        self.frozen = False

    def _actor(self) -> list[torch.nn.Parameter]:
        return [p for n, p in self.model.policy.named_parameters() if n.startswith(ACTOR_PREFIXES)]

    def _set(self, frozen: bool) -> None:
        for p in self._actor():
            p.requires_grad_(not frozen)
            if frozen:
                p.grad = None  # Adam skips a parameter without a gradient
        self.frozen = frozen

    def _on_training_start(self) -> None:
        if self.steps > 0 and self.num_timesteps < self.steps:
            self._set(True)

    def _on_rollout_start(self) -> None:
        # the update after a rollout uses the flag as it stands when the rollout begins
        if self.frozen and self.num_timesteps >= self.steps:
            self._set(False)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self.frozen:
            self._set(False)


__all__ = [
    "ACTOR_PREFIXES",
    "CriticWarmup",
    "FrozenRunningMeanStd",
    "init_settings",
    "student_folder",
    "warm_start",
]
