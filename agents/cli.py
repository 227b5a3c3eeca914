"""The command line of ``train.py``: its parser, and :func:`main`, which checks the request at
this boundary and hands it to the trainer of the algorithm's kind (:data:`TRAINERS`, read with
the registry, :mod:`agents.registry`)."""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Callable, Sequence
from typing import Any

from agents import registry
from agents.common.hyperparams import (
    HYPERPARAMS_DIR,
    SCRIPT_KEYS,
    SEED_STRIDE,
    TrainingError,
    check_scenario,
    parse_overrides,
)
from agents.env.designs import DESIGNS
from agents.env.mixture import Mixture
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
        "--algo",
        default="sac",
        help=f"one of {', '.join(registry.names('online'))}, offline from --dataset: {', '.join(OFFLINE_ALGOS)}, or distilled from a teacher: {', '.join(DISTILL_ALGOS)} (default: %(default)s)",
    )
    p.add_argument(
        "--dataset",
        nargs="+",
        default=None,
        metavar="ID",
        help="offline algorithms: the Minari datasets to learn from: ids (alkyl_gym/<family>/<kind>-v0) or kinds (historian step-tests: one per --scenario family, or all nine with --scenario all); python -m agents.datasets builds them (docs/offline.md)",
    )
    p.add_argument(
        "--dataset-root",
        default="datasets",
        help="the folder holding the datasets (Minari's MINARI_DATASETS_PATH; default: %(default)s)",
    )
    p.add_argument(
        "--teacher",
        default=None,
        help="dagger: the teacher, a baseline name (default: nmpc_oracle; a privileged one reads the env's info)",
    )
    p.add_argument(
        "--labels",
        type=int,
        default=None,
        help="dagger: the label budget, teacher calls of one env for one step (default: 20000)",
    )
    p.add_argument(
        "--scenario",
        default="nominal",
        help=f"a scenario family ({', '.join(SCENARIO_FAMILIES)}), a scenario file, or a comma-separated mixture (nominal,load); the train split is used (default: %(default)s)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help=f"{RUN_SEEDS.start}..{RUN_SEEDS.stop - 1}; picks the training episodes (the seed plan's training block: seed * {SEED_STRIDE} + sub-env) and the network's initialisation (default: %(default)s)",
    )
    p.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help=f"env steps (default: the YAML's n_timesteps: {_yaml_defaults('n_timesteps')})",
    )
    p.add_argument("--out", default="runs", help="folder for the run folder (default: %(default)s)")
    p.add_argument(
        "--name", default=None, help="run folder name (default: <algo>_<scenario>_s<seed>)"
    )
    p.add_argument(
        "--n-envs",
        type=int,
        default=None,
        help=f"reactors stepped together, 1..{SEED_STRIDE} (default: the YAML's n_envs: {_yaml_defaults('n_envs')})",
    )
    p.add_argument(
        "--history",
        type=int,
        default=None,
        help=f"past frames in the observation window (default: the YAML's history: {_yaml_defaults('history')})",
    )
    p.add_argument(
        "--design",
        default=None,
        help=f"the agent's design: {', '.join(DESIGNS)} (agents/env/designs.py; settings via --hyperparams 'design_kwargs={{scale: 2}}'; default: the YAML's, else window)",
    )
    p.add_argument(
        "--hyperparams",
        nargs="+",
        default=None,
        metavar="KEY=VALUE",
        help="override hyperparameters (values in YAML: gamma=0.98 'policy_kwargs={net_arch: [64, 64]}'); the defaults are in agents/hyperparams/<algo>.yml",
    )
    p.add_argument(
        "--init",
        default=None,
        metavar="RUN",
        help="ppo: start from this run's policy (a dagger student or a ppo run; its design and history are used) and fine-tune it; critic_warmup=N holds the actor still for the first N steps (agents/online/finetune.py)",
    )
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
    """train.py: SIGTERM (``kill``, ``timeout``) is handled like Ctrl-C (the model is saved);
    either ends with one line saying what was kept, and exit status 130."""
    from alkyl_gym.signals import sigterm_as_interrupt

    with sigterm_as_interrupt():
        try:
            return _main(argv)
        except KeyboardInterrupt as exc:
            # a trainer's interrupt carries its line (what was kept); one before any trainer
            # ran (Ctrl-C while the modules load or the request is checked) has none
            line = (
                str(exc.args[0]) if exc.args else "train.py: interrupted before any model was saved"
            )
            print(line, file=sys.stderr)
            return 130


def _main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    command = "python train.py " + " ".join(shlex.quote(a) for a in argv)
    try:
        kind = registry.get(args.algo).kind if args.algo in registry.ALGORITHMS else "online"
        if args.dataset:
            kind = "offline"
        if kind == "online" or (kind == "distill" and not _is_distribution(args.scenario)):
            # the mixture is parsed once, here, and passed down as a typed value
            args.scenario = check_scenario(args.scenario)
        if kind != "online":
            return TRAINERS[kind](args, command)
        if args.teacher is not None or args.labels is not None:
            raise TrainingError(f"--teacher and --labels are for {', '.join(DISTILL_ALGOS)}")
        if args.resume is not None and args.init is not None:
            raise TrainingError("--resume continues a run as it is; --init is for a new run")
        if args.resume is not None:
            if args.timesteps is None:
                raise TrainingError("--resume needs --timesteps (how many more steps)")
            from agents.online.training import resume

            resume(args.resume, args.timesteps, not args.no_progress, args.verbose, command)
        else:
            from agents.online.request import TrainRequest
            from agents.online.training import train

            request = TrainRequest.from_args(args, parse_overrides(args.hyperparams), command)
            train(request, progress_bar=not args.no_progress, verbose=args.verbose)
    except TrainingError as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _is_distribution(scenario: str) -> bool:
    """``--scenario`` names a plant distribution (DAgger over plants), not a mixture."""
    from agents.imitation.physical import is_distribution

    return is_distribution(scenario)


def _main_dagger(args: Any, command: str) -> int:
    """train.py for DAgger: a privileged teacher labels the student's states (agents/imitation/dagger.py)."""
    from agents.imitation.dagger import train_dagger

    if args.resume is not None or args.timesteps is not None or args.init is not None:
        raise TrainingError(
            "--algo dagger runs until its label budget is spent: it takes --labels, not "
            "--timesteps, --resume or --init (fine-tune the student with "
            "`--algo ppo --init RUN` instead)"
        )
    hp = parse_overrides(args.hyperparams)
    for key, value in (
        ("teacher", args.teacher),
        ("labels", args.labels),
        ("n_envs", args.n_envs),
        ("history", args.history),
        ("design", args.design),
    ):
        if value is not None:
            hp[key] = value
    from agents.imitation.physical import is_distribution, train_physical

    if is_distribution(args.scenario):
        # a plant distribution (agents/data/physical_distribution.yaml): fresh plants each
        # iteration, the teacher and the design built for each plant's env
        train_physical(args.scenario, args.seed, args.out, args.name, hp, args.verbose, command)
        return 0
    try:
        mixture = Mixture.parse(args.scenario)
    except ValueError as exc:
        raise TrainingError(f"cannot build the run: {exc}") from exc
    train_dagger(mixture, args.seed, args.out, args.name, hp, args.verbose, command)
    return 0


def _main_offline(args: Any, command: str) -> int:
    """train.py for an offline algorithm: learn from ``--dataset`` alone (agents/offline/learn.py)."""
    from agents.offline.learn import OfflineError, train_offline

    if (
        args.resume is not None
        or args.timesteps is not None
        or args.n_envs is not None
        or args.init is not None
    ):
        raise TrainingError(
            f"--algo {args.algo} learns from --dataset: it takes no --resume, --init, --timesteps "
            "or --n-envs (set n_updates with --hyperparams)"
        )
    if args.algo not in OFFLINE_ALGOS:
        raise TrainingError(
            f"--dataset is for the offline algorithms ({', '.join(OFFLINE_ALGOS)}), not {args.algo!r}"
        )
    try:
        # the families whose datasets a kind (`historian`) names: `all`, or the mixture's parts
        families = None if args.scenario == "all" else list(Mixture.parse(args.scenario))
    except ValueError as exc:
        raise TrainingError(str(exc)) from exc
    try:
        train_offline(
            args.algo,
            args.dataset or [],
            args.dataset_root,
            families,
            args.seed,
            args.out,
            args.name,
            args.design,
            args.history,
            parse_overrides(args.hyperparams),
            args.verbose,
            command,
        )
    except OfflineError as exc:
        raise TrainingError(str(exc)) from exc
    return 0


#: The trainer of each kind of algorithm (:data:`agents.registry.KINDS`); online runs go to
#: :func:`agents.online.training.train` and ``resume`` above.
TRAINERS: dict[str, Callable[[Any, str], int]] = {
    "offline": _main_offline,
    "distill": _main_dagger,
}
