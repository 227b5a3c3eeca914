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
   coolant is turned into the design's action (:func:`agents.env.designs.design_action`: for the
   residual designs ``(u_teacher - u_PI) / scale``, clipped to [-1, 1]);
3. **regression**: the student's action mean regresses the labels of *all* iterations so far
   (mean squared error, Adam), its inputs normalised by the aggregate's statistics.

The run stops when the label budget ``labels`` is spent (a teacher call on one env for one
step is one label, whether or not its row is kept). The student is the actor of an SB3 PPO
policy (``agents/hyperparams/ppo.yml``'s network), saved as every run's model is
(``policy.pt`` + ``policy.json``, and SB3's ``model.zip`` with its ``vecnormalize.pkl``), so
:func:`agents.load_policy` loads it and PPO can fine-tune it. The run's ``config.yml`` records
``algo: dagger``, ``student: ppo``, the teacher, the label budget and the labels used, and the
teacher's share of the wall time. Validation is the online agents' (:mod:`agents.common.callbacks`):
train-split seeds from 900000 on, after every ``eval_every`` iterations.

The student reads what its design computes from the observation alone; the teacher's ``info``
never reaches it.

The loop is :func:`agents.imitation.loop.run_dagger`, written once: it takes its plants from a
source, the mixture's families here (:class:`FamilyPlants`), fresh plants from a declared
physical distribution in :mod:`agents.imitation.physical`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.common.hyperparams import (
    SEED_STRIDE,
    TrainingError,
    check_run_seed,
)
from agents.env.designs import Design, make_design
from agents.env.mixture import Mixture, as_mixture
from agents.files.runs import append_command, new_run_folder, run_config, write_config
from agents.imitation.loop import (  # noqa: F401  (TaughtPart, dagger_rollout, fit_student: also by these names)
    TaughtPart,
    count_iterations,
    dagger_rollout,
    fit_student,
    run_dagger,
    student_model,
)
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


class FamilyPlants:
    """The mixture's families: the same sub-envs every iteration (``n_envs`` shared out over
    the families), iteration ``it``'s episodes seeded from ``seed * SEED_STRIDE + it * n_envs``
    (an unseeded reset would draw its episodes from the OS's entropy, and the run would not
    repeat); one generator, from the run seed, for the whole run."""

    def __init__(
        self, scenarios: Sequence[Any], n_envs: int, design: Design, teacher: str, seed: int
    ) -> None:
        self.sizes = [len(a) for a in np.array_split(np.arange(n_envs), len(scenarios))]
        self._parts = [
            TaughtPart(sc, k, make_design(design.describe()), teacher)
            for sc, k in zip(scenarios, self.sizes)
        ]
        self.n_envs, self.seed = n_envs, seed
        self.rng = np.random.default_rng(seed)

    def parts(self, it: int) -> tuple[list[TaughtPart], list[list[int]]]:
        start = self.seed * SEED_STRIDE + it * self.n_envs
        seeds = [
            [start + sum(self.sizes[:k]) + j for j in range(n)] for k, n in enumerate(self.sizes)
        ]
        return self._parts, seeds

    def done(self, parts: list[TaughtPart]) -> None:
        """The sub-envs serve the next iteration too."""

    def rngs(self, it: int) -> tuple[np.random.Generator, np.random.Generator]:
        return self.rng, self.rng

    def close(self) -> None:
        for part in self._parts:
            part.env.close()


def train_dagger(
    scenario: Mixture,
    seed: int = 0,
    out: str | Path = "runs",
    name: str | None = None,
    hyperparams: dict[str, Any] | None = None,
    verbose: int = 1,
    command: str | None = None,
) -> Path:
    """Run DAgger on the mixture ``scenario``'s train split and write a run folder; returns its
    path."""
    scenario = as_mixture(scenario)
    hp = {**DEFAULTS, **dict(hyperparams or {})}
    check_settings(hp)
    check_run_seed(seed)
    n_envs = int(hp["n_envs"])
    if n_envs < len(scenario):
        raise TrainingError(
            f"need at least one sub-env per family: n_envs={n_envs} for {len(scenario)}"
        )
    pin_threads(int(hp["numba_threads"]), int(hp["torch_threads"]))
    torch.manual_seed(seed)
    try:
        design = make_design(
            {"name": hp["design"], **dict(hp["design_kwargs"] or {})}, history=int(hp["history"])
        )
        source = FamilyPlants(list(scenario), n_envs, design, str(hp["teacher"]), seed)
    except (TypeError, ValueError) as exc:
        raise TrainingError(f"cannot build the run: {exc}") from exc
    iterations = count_iterations(hp, source.parts(0)[0][0].env.config.n_steps)
    model = student_model(scenario, design, seed, n_envs)
    run = new_run_folder(Path(out), name or f"dagger_{scenario.label}_s{seed}")
    first, last = seed * SEED_STRIDE, seed * SEED_STRIDE + iterations * n_envs - 1
    config = run_config(
        run,
        "dagger",
        scenario,
        seed,
        int(hp["eval_episodes"]),
        command,
        training_seeds=f"{first}..{last} (iteration i: {n_envs} episodes from {first} + {n_envs} i)",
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
    return run_dagger(source, run, config, model, design, hp, iterations, scenario, verbose)


__all__ = ["DEFAULTS", "FamilyPlants", "check_settings", "train_dagger"]
