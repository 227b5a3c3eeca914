"""Offline agents: trained from logged datasets alone, with no env step during training.

``python train.py --algo iql --dataset alkyl_gym/load/historian-v0 --design residual``
trains on the Minari datasets named (:mod:`agents.offline.datasets`), validates on the train split's
validation seeds (the only env steps of a run; training never steps the env) and writes a run
folder as the online agents do::

    runs/iql_load_s0/
        config.yml, command.txt     the resolved settings, datasets, command, versions, wall time
        actor.pt                    the final actor: a torch state_dict (tensors only)
        policy.json                 its layout and the input normalisation, as numbers
        best/                       the actor with the best validation score
        logs/progress.csv           training losses   logs/validation.csv  validation scores

Loading runs no code: ``torch.load(actor.pt, weights_only=True)`` and JSON
(:mod:`agents.files.offline_policy`, which :func:`agents.load_policy` calls for these runs).

The algorithms (:data:`OFFLINE_ALGOS`):

``bc``
    Behaviour cloning: the actor regresses the logged action (in the design's action space)
    by mean squared error.
``iql``
    Implicit Q-learning (Kostrikov et al. 2022) by TorchRL's ``IQLLoss``: an expectile
    value function, twin Q functions, and the actor extracted by advantage-weighted
    regression, so it stays on the logged actions and improves only where the data shows
    that another action did better.

The design (:mod:`agents.env.designs`) sets what the actor sees and does, as for the online
agents. A logged episode is run through the design to give the actor's inputs, and each
logged action is inverted into the design's action (:func:`~agents.env.designs.design_action`): for ``residual``
the residual on the observer-PI, ``(u_logged - u_PI) / scale``, with the design's PI fed its
own share of the coolant, so that the deployed design replays the logged coolant exactly.
On ``historian`` data that residual is zero at every step (the logger is that PI): an offline
agent can then only return the logger; the ``step-tests`` data is where the residual varies.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.env.designs import design_action, make_design  # noqa: F401  (design_action: also by this name)
from agents.files.logs import append_row
from agents.files.offline_policy import (
    Actor,
    OfflinePolicy,
    mlp,
    save_actor,
)
from agents.offline.transitions import (
    OfflineError,
    Transitions,
    expand_datasets,
    load_transitions,
)
from agents.registry import names
from alkyl_gym.util import jsonable

#: The offline algorithms, from the registry (:mod:`agents.registry`).
OFFLINE_ALGOS = tuple(names("offline"))

#: Default settings (``--hyperparams key=value`` overrides any of them).
DEFAULTS: dict[str, Any] = {
    # 10k updates of [128, 128] networks: IQL's update costs 10 ms of CPU (18 ms at [256, 256]),
    # so that a run on the shipped datasets fits 20 minutes on a shared two-core machine
    "n_updates": 10_000,  # gradient steps
    "batch_size": 256,
    "hidden": [128, 128],
    "lr": 3e-4,
    "gamma": 0.99,
    "tau": 0.005,  # target Q update rate (iql)
    "expectile": 0.7,  # iql's value expectile
    "temperature": 3.0,  # iql's inverse temperature of the advantage weights
    "reward_balance": True,  # each family's rewards on the same scale (see fit)
    "eval_freq": 2_500,  # gradient steps between validations; 0: none (the final is best)
    "eval_episodes": 16,
    "validation_score": "ratio",  # ratio (mean family ratio) or worst (largest family ratio)
    "torch_threads": 1,
    "numba_threads": 1,
}


class Learner:
    """One algorithm's networks and update step over :class:`Transitions` (no env)."""

    def __init__(self, algo: str, data: Transitions, hp: dict[str, Any], seed: int) -> None:
        torch.manual_seed(seed)
        self.algo = algo
        self.hp = hp
        self.rng = np.random.default_rng(seed)
        self.data = data
        mean = data.obs.mean(axis=0)
        std = data.obs.std(axis=0)
        # a feature constant over the data (the setpoint of a family) is centred, not scaled
        std = np.where(std > 1e-6, std, 1.0)
        self.mean, self.std = mean, std
        n_in, hidden = data.obs.shape[1], list(hp["hidden"])
        self.tensors = {
            k: torch.as_tensor(getattr(data, k))
            for k in ("obs", "action", "reward", "next_obs", "terminated")
        }
        if algo == "bc":
            self.actor = Actor(n_in, hidden, mean, std)
            self.opt = torch.optim.Adam(self.actor.parameters(), lr=float(hp["lr"]))
        elif algo == "iql":
            self._build_iql(n_in, hidden)
        else:
            raise OfflineError(f"unknown offline algorithm {algo!r}; known: {OFFLINE_ALGOS}")

    def _build_iql(self, n_in: int, hidden: list[int]) -> None:
        from tensordict.nn import NormalParamExtractor, TensorDictModule
        from torchrl.data import Bounded
        from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
        from torchrl.objectives import IQLLoss, SoftUpdate

        mean = torch.as_tensor(self.mean)
        std = torch.as_tensor(self.std)

        class Normalised(nn.Module):
            def __init__(self, net: nn.Module) -> None:
                super().__init__()
                self.net = net

            def forward(self, *xs: torch.Tensor) -> torch.Tensor:
                x = torch.cat([(xs[0] - mean) / std, *xs[1:]], dim=-1)
                return self.net(x)

        self.actor_net = mlp(n_in, hidden, 2)
        module = TensorDictModule(
            nn.Sequential(Normalised(self.actor_net), NormalParamExtractor()),
            in_keys=["observation"],
            out_keys=["loc", "scale"],
        )
        spec = Bounded(-torch.ones(1), torch.ones(1), (1,))
        actor = ProbabilisticActor(
            module,
            in_keys=["loc", "scale"],
            spec=spec,
            distribution_class=TanhNormal,
            return_log_prob=False,
        )
        qvalue = ValueOperator(
            Normalised(mlp(n_in + 1, hidden, 1)), in_keys=["observation", "action"]
        )
        value = ValueOperator(Normalised(mlp(n_in, hidden, 1)), in_keys=["observation"])
        self.loss = IQLLoss(
            actor,
            qvalue,
            value,
            num_qvalue_nets=2,
            expectile=float(self.hp["expectile"]),
            temperature=float(self.hp["temperature"]),
            loss_function="l2",
        )
        self.loss.make_value_estimator(gamma=float(self.hp["gamma"]))
        self.target = SoftUpdate(self.loss, tau=float(self.hp["tau"]))
        self.opt = torch.optim.Adam(self.loss.parameters(), lr=float(self.hp["lr"]))

    def update(self) -> dict[str, float]:
        """One gradient step on a minibatch; returns the losses."""
        idx = torch.as_tensor(
            self.rng.integers(0, len(self.data), int(self.hp["batch_size"])), dtype=torch.long
        )
        t = {k: v[idx] for k, v in self.tensors.items()}
        if self.algo == "bc":
            loss = torch.mean((self.actor(t["obs"]) - t["action"]) ** 2)
            self.opt.zero_grad()
            loss.backward()
            self.opt.step()
            return {"loss_actor": float(loss.detach())}
        from tensordict import TensorDict

        # the logged actions lie in [-1, 1]; TanhNormal's log-density is infinite at the ends
        action = t["action"].clamp(-1 + 1e-4, 1 - 1e-4)
        td = TensorDict(
            {
                "observation": t["obs"],
                "action": action,
                "next": {
                    "observation": t["next_obs"],
                    "reward": t["reward"],
                    "terminated": t["terminated"],
                    "done": t["terminated"],
                },
            },
            batch_size=[len(idx)],
        )
        losses = self.loss(td)
        total = losses["loss_actor"] + losses["loss_qvalue"] + losses["loss_value"]
        self.opt.zero_grad()
        total.backward()
        self.opt.step()
        self.target.step()
        return {k: float(losses[k].detach()) for k in ("loss_actor", "loss_qvalue", "loss_value")}

    def deployed_actor(self) -> Actor:
        """The actor as it is deployed: for IQL the TanhNormal's median, ``tanh(loc)``."""
        if self.algo == "bc":
            return self.actor
        hidden = list(self.hp["hidden"])
        actor = Actor(self.data.obs.shape[1], hidden, self.mean, self.std)
        src = self.actor_net.state_dict()
        last = len(self.actor_net) - 1
        state = {
            k: (v[:1] if k.startswith(f"{last}.") else v).clone().detach() for k, v in src.items()
        }
        actor.net.load_state_dict(state)
        return actor


# --- the run ---------------------------------------------------------------------------------


def resolve_hyperparams(overrides: dict[str, Any] | None) -> dict[str, Any]:
    hp = dict(DEFAULTS)
    for key, value in (overrides or {}).items():
        if key not in DEFAULTS:
            from alkyl_gym.util import did_you_mean

            hint = did_you_mean(key, DEFAULTS)
            raise OfflineError(
                f"unknown offline hyperparameter {key!r}{hint}; known: {', '.join(DEFAULTS)}"
            )
        hp[key] = value
    for key in ("n_updates", "batch_size", "eval_episodes"):
        if isinstance(hp[key], bool) or not isinstance(hp[key], int) or hp[key] < 1:
            raise OfflineError(f"`{key}` must be a positive integer, got {hp[key]!r}")
    if (
        isinstance(hp["eval_freq"], bool)
        or not isinstance(hp["eval_freq"], int)
        or hp["eval_freq"] < 0
    ):
        raise OfflineError(f"`eval_freq` must be a non-negative integer, got {hp['eval_freq']!r}")
    if hp["validation_score"] not in ("ratio", "worst"):
        raise OfflineError(
            f"`validation_score` must be ratio or worst, got {hp['validation_score']!r}"
        )
    for key in ("lr", "tau", "temperature"):
        if not isinstance(hp[key], (int, float)) or not hp[key] > 0:
            raise OfflineError(f"`{key}` must be a positive number, got {hp[key]!r}")
    if not 0 < float(hp["expectile"]) < 1 or not 0 < float(hp["gamma"]) <= 1:
        raise OfflineError("`expectile` must lie in (0, 1) and `gamma` in (0, 1]")
    return hp


class Validator:
    """The actor on validation seeds of each family's train split, against the observer-PI."""

    def __init__(self, families: Sequence[str], episodes: int) -> None:
        from agents.common.callbacks import ratio_base_costs, validation_seeds

        self.families = list(families)
        self.seeds = validation_seeds(episodes)
        self.base_costs = [float(np.mean(c)) for c in ratio_base_costs(self.families, self.seeds)]

    def __call__(self, policy: OfflinePolicy) -> dict[str, Any]:
        from agents.common.callbacks import episode_costs

        costs = [episode_costs(policy, f, self.seeds)["mean_isec"] for f in self.families]
        ratios = [c / r for c, r in zip(costs, self.base_costs)]
        return {
            "mean_isec": float(np.mean(costs)),
            "ratio": float(np.mean(ratios)),
            "worst": float(np.max(ratios)),
            "family_ratios": " ".join(f"{f}:{q:.4g}" for f, q in zip(self.families, ratios)),
        }


def train_offline(
    algo: str,
    datasets: Sequence[str],
    root: str | Path = "datasets",
    families: Sequence[str] | None = None,
    seed: int = 0,
    out: str | Path = "runs",
    name: str | None = None,
    design: str | None = None,
    history: int | None = None,
    hyperparams: dict[str, Any] | None = None,
    verbose: int = 1,
    command: str | None = None,
) -> Path:
    """Train ``algo`` (:data:`OFFLINE_ALGOS`) on the named datasets; returns the run folder.

    A dataset named by its kind (``historian``) is taken for each of ``families`` (None:
    every family). No env is stepped during the gradient updates; validation (every ``eval_freq`` updates,
    on ``eval_episodes`` train-split validation seeds of every family in the data) does step
    one, as the online agents' does.

    Raises:
        OfflineError: a bad argument or dataset.
    """
    from agents.files.runs import append_command, new_run_folder, write_config
    from alkyl_gym.util import pin_threads

    if algo not in OFFLINE_ALGOS:
        raise OfflineError(f"unknown offline algorithm {algo!r}; known: {', '.join(OFFLINE_ALGOS)}")
    if not datasets:
        raise OfflineError(f"--algo {algo} needs --dataset (one or more Minari dataset ids)")
    datasets = expand_datasets(datasets, families)
    hp = resolve_hyperparams(hyperparams)
    pin_threads(int(hp["numba_threads"]), int(hp["torch_threads"]))
    des, data, record, load_s = _load(datasets, root, design, history, hp)
    label = "-".join(sorted({d.split("/")[1] for d in datasets}))
    if len(label) > 40:
        label = f"{len(data.families)}families"
    run = new_run_folder(Path(out), name or f"{algo}_{label}_s{seed}")
    config = _offline_config(run, algo, datasets, root, seed, des, data, record, hp, command)
    write_config(run, config)
    append_command(run, command)
    try:
        learner = Learner(algo, data, hp, int(seed))
    except KeyboardInterrupt:
        from agents.files.runs import interrupted_run

        raise interrupted_run(run, config, None) from None
    best, train_s, wall = _updates(run, config, learner, des, data, hp, verbose)
    score_key = str(hp["validation_score"])
    config["num_updates"] = int(hp["n_updates"])
    config["num_timesteps"] = 0  # env steps in training: none
    config["dataset_load_s"] = round(load_s, 1)
    config["update_time_s"] = round(train_s, 1)
    config["wall_time_s"] = round(wall + load_s, 1)
    if np.isfinite(best):
        config[f"best_validation_{score_key}"] = float(best)
    write_config(run, config)
    if verbose:
        scored = f"best validation {score_key} {best:.4g}" if np.isfinite(best) else "no validation"
        print(
            f"{run}: {hp['n_updates']} updates on {len(data)} logged steps in "
            f"{config['wall_time_s']:.0f} s (updates {train_s:.0f} s); {scored}"
        )
    return run


def _load(
    datasets: Sequence[str],
    root: str | Path,
    design: str | None,
    history: int | None,
    hp: dict[str, Any],
) -> tuple[Any, Transitions, Any, float]:
    """The design, the datasets' transitions through it, their record and the load time [s].

    Raises:
        OfflineError: a design or a dataset that cannot be read (or a missing extra).
    """
    try:
        des = make_design(design or "residual", history=8 if history is None else int(history))
        t0 = time.perf_counter()
        data, record = load_transitions(datasets, root, des, bool(hp["reward_balance"]))
    except ImportError as exc:
        raise OfflineError(str(exc)) from exc
    except ValueError as exc:
        raise OfflineError(str(exc)) from exc
    return des, data, record, time.perf_counter() - t0


def _offline_config(
    run: Path,
    algo: str,
    datasets: Sequence[str],
    root: str | Path,
    seed: int,
    des: Any,
    data: Transitions,
    record: Any,
    hp: dict[str, Any],
    command: str | None,
) -> dict[str, Any]:
    """The run's ``config.yml`` before the updates (the totals are added after them)."""
    from agents.files.runs import run_config

    return run_config(
        run,
        algo,
        ",".join(data.families),
        seed,
        int(hp["eval_episodes"]),
        command,
        offline=True,
        datasets=list(datasets),
        dataset_root=str(root),
        dataset_record=record,
        transitions=len(data),
        history=des.history,
        design=jsonable(des.describe()),
        validation_score=hp["validation_score"],
        normalize={"norm_obs": False, "norm_reward": False},
        hyperparams=jsonable(hp),
    )


def _updates(
    run: Path,
    config: dict[str, Any],
    learner: Learner,
    des: Any,
    data: Transitions,
    hp: dict[str, Any],
    verbose: int,
) -> tuple[float, float, float]:
    """``n_updates`` gradient steps, a row of ``logs/progress.csv`` every 500, a validation
    every ``eval_freq`` (the best actor kept in ``best/``), the final actor saved; returns the
    best validation score, the updates' time and the wall time from the first update [s].
    An interrupt keeps the actor after the completed updates (:func:`_interrupted`)."""
    best = np.inf
    train_s = 0.0
    t_run = time.perf_counter()
    done = 0  # updates completed
    try:
        validate = Validator(data.families, int(hp["eval_episodes"])) if hp["eval_freq"] else None
        (run / "logs").mkdir(exist_ok=True)
        with (run / "logs" / "progress.csv").open("w", newline="") as prog:
            writer = csv.writer(prog)
            writer.writerow(["update", "loss_actor", "loss_qvalue", "loss_value", "train_s"])
            n = int(hp["n_updates"])
            for k in range(1, n + 1):
                t1 = time.perf_counter()
                losses = learner.update()
                done = k
                train_s += time.perf_counter() - t1
                if k % 500 == 0 or k == n:
                    cols = ("loss_actor", "loss_qvalue", "loss_value")
                    row = [f"{losses.get(c, float('nan')):.6g}" for c in cols]
                    writer.writerow([k, *row, f"{train_s:.1f}"])
                    prog.flush()
                if validate is not None and (k % int(hp["eval_freq"]) == 0 or k == n):
                    actor = learner.deployed_actor()
                    res = validate(OfflinePolicy(actor, des))
                    improved = res[str(hp["validation_score"])] < best
                    if improved:
                        best = res[str(hp["validation_score"])]
                        save_actor(actor, run / "best", hp["hidden"])
                    _log_validation(run, k, res, improved, time.perf_counter() - t_run)
                    if verbose:
                        print(
                            f"validation @ {k} updates: ratio to the observer-PI "
                            f"{res['ratio']:.4f}, worst {res['worst']:.4f} ({res['family_ratios']})"
                        )
    except KeyboardInterrupt:
        raise _interrupted(run, config, learner, hp, done, best) from None
    final = learner.deployed_actor()
    save_actor(final, run, hp["hidden"])
    if validate is None:
        save_actor(final, run / "best", hp["hidden"])
    return best, train_s, time.perf_counter() - t_run


def _interrupted(
    run: Path, config: dict[str, Any], learner: Learner, hp: dict[str, Any], done: int, best: float
) -> KeyboardInterrupt:
    """What an interrupt of the updates keeps: the actor after the ``done`` updates completed
    (and as ``best/`` where validation kept none), or, before the first, nothing and no folder."""
    from agents.files.runs import interrupted_run

    if done == 0:
        return interrupted_run(run, config, None)
    final = learner.deployed_actor()
    save_actor(final, run, hp["hidden"])
    if not np.isfinite(best):
        save_actor(final, run / "best", hp["hidden"])
    config["num_updates"] = done
    config["num_timesteps"] = 0
    kept = f"the actor after {done} of {hp['n_updates']} updates"
    if np.isfinite(best):
        config[f"best_validation_{hp['validation_score']}"] = float(best)
        kept += " (best/: the best validated so far)"
    return interrupted_run(run, config, kept)


def _log_validation(run: Path, k: int, res: dict[str, Any], improved: bool, wall: float) -> None:
    append_row(
        run / "logs" / "validation.csv",
        ("updates", "mean_isec", "best", "mean_ratio", "wall_s", "worst_ratio", "family_ratios"),
        [
            k,
            f"{res['mean_isec']:.6g}",
            int(improved),
            f"{res['ratio']:.6g}",
            f"{wall:.1f}",
            f"{res['worst']:.6g}",
            res["family_ratios"],
        ],
    )
