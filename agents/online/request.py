"""One training run as a value: what ``train.py``'s command line (or a sweep's trial) asks for.

:func:`agents.online.training.train` takes a :class:`TrainRequest`; the command line builds one
(:meth:`TrainRequest.from_args`) after parsing the mixture at its boundary, so the run is
described by one object instead of a dozen positional arguments.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.env.mixture import Mixture

#: The order of the former positional arguments of ``train(algo, scenario, seed, ...)``.
LEGACY_ARGS = (
    "scenario",
    "seed",
    "timesteps",
    "out",
    "n_envs",
    "history",
    "hyperparams",
    "name",
    "progress_bar",
    "verbose",
    "command",
    "callbacks",
    "design",
    "init",
)
#: Of those, the ones that say how to run rather than what to train.
RUN_OPTIONS = ("progress_bar", "verbose", "callbacks")


@dataclass(frozen=True)
class TrainRequest:
    """A new run of an online algorithm.

    Attributes:
        algo: a registered online algorithm (:mod:`agents.registry`).
        scenario: the mixture (a :class:`~agents.env.mixture.Mixture`, or its text).
        seed: the run seed (the seed plan's training block: ``seed * 1000 + sub-env``).
        timesteps, n_envs, history, design: the YAML's values if None.
        out: the folder the run folder goes in; name: the run folder's name (default
            ``<algo>_<mixture>_s<seed>``).
        hyperparams: overrides of the YAML table (``--hyperparams key=value``).
        init: a run whose policy the model starts from (fine-tuning).
        command: the command line, recorded in ``config.yml`` and ``command.txt``.
    """

    algo: str
    scenario: Mixture | str = "nominal"
    seed: int = 0
    timesteps: int | None = None
    out: str | Path = "runs"
    n_envs: int | None = None
    history: int | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    name: str | None = None
    design: str | None = None
    init: str | Path | None = None
    command: str | None = None

    @classmethod
    def from_args(cls, args: Any, hyperparams: dict[str, Any], command: str | None) -> TrainRequest:
        """The request of ``train.py``'s parsed arguments (``hyperparams`` already parsed)."""
        return cls(
            algo=args.algo,
            scenario=args.scenario,
            seed=args.seed,
            timesteps=args.timesteps,
            out=args.out,
            n_envs=args.n_envs,
            history=args.history,
            hyperparams=hyperparams,
            name=args.name,
            design=args.design,
            init=getattr(args, "init", None),
            command=command,
        )

    def overrides(self) -> dict[str, Any]:
        """The hyperparameter overrides, the command line's flags among them."""
        out = dict(self.hyperparams or {})
        flags = {
            "n_timesteps": self.timesteps,
            "n_envs": self.n_envs,
            "history": self.history,
            "design": self.design,
        }
        out.update({k: v for k, v in flags.items() if v is not None})
        return out
