"""The search space of a sweep (agents/hyperparams/sweep.yml): reading and checking it, and
turning one sample of it into a ``train.py`` command line (``agents.sweep.tune`` runs them)."""

from __future__ import annotations

import json
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agents.common.hyperparams import (
    HYPERPARAMS_DIR,
    TrainingError,
    check_algo,
    check_scenario,
)
from alkyl_gym import yaml_io
from alkyl_gym.util import jsonable  # numpy scalars from the samplers as Python numbers

#: The default search space.
SPACE_FILE = HYPERPARAMS_DIR / "sweep.yml"

#: The keys of a space file.
SPACE_KEYS = (
    "algo",
    "scenario",
    "seed",
    "history",
    "n_envs",
    "timesteps",
    "hyperparams",
    "per_algo",
    "samples",
    "scheduler",
)
#: Samplers of a space file: name -> how many bounds/values it takes (None: a list).
SAMPLERS = {"choice": None, "grid": None, "uniform": 2, "loguniform": 2, "randint": 2}


class SweepError(ValueError):
    """A bad search space or sweep request (naming the key and what is expected)."""


# --- the search space --------------------------------------------------------------------------
def _is_sampler(value: Any) -> bool:
    return isinstance(value, dict) and len(value) == 1 and next(iter(value)) in SAMPLERS


def _check_sampler(where: str, value: Any) -> None:
    ((kind, arg),) = value.items()
    n = SAMPLERS[kind]
    if not isinstance(arg, list) or not arg or (n is not None and len(arg) != n):
        want = "a non-empty list" if n is None else "[low, high]"
        raise SweepError(f"`{where}`: {kind} takes {want}, got {arg!r}")
    if n is not None and not all(isinstance(a, (int, float)) for a in arg):
        raise SweepError(f"`{where}`: {kind} bounds must be numbers, got {arg!r}")
    if n is not None and not arg[0] < arg[1]:
        raise SweepError(f"`{where}`: {kind} needs low < high, got {arg!r}")
    if kind == "loguniform" and arg[0] <= 0:
        raise SweepError(f"`{where}`: loguniform needs low > 0, got {arg!r}")


def _walk(space: Any, where: str) -> None:
    """Check every sampler of ``space`` (nested dicts)."""
    if _is_sampler(space):
        _check_sampler(where, space)
    elif isinstance(space, dict):
        for key, value in space.items():
            _walk(value, f"{where}.{key}" if where else str(key))


def load_space(path: str | Path = SPACE_FILE) -> dict[str, Any]:
    """The search space in ``path``, checked (unknown keys, samplers, fixed budgets).

    Raises:
        SweepError: naming the key and what is expected.
        FileNotFoundError: no such file.
    """
    path = Path(path)
    space = yaml_io.load(path.read_text(), str(path)) or {}
    if not isinstance(space, dict):
        raise SweepError(f"{path}: a search space is a mapping, got {type(space).__name__}")
    unknown = sorted(set(space) - set(SPACE_KEYS))
    if unknown:
        raise SweepError(f"{path}: unknown keys {unknown}; known: {', '.join(SPACE_KEYS)}")
    for key in ("algo", "timesteps"):
        if key not in space:
            raise SweepError(f"{path}: `{key}` is required")
    for key in ("hyperparams", "per_algo", "scheduler"):
        if not isinstance(space.get(key) or {}, dict):
            raise SweepError(f"{path}: `{key}` must be a mapping, got {space[key]!r}")
    _walk({k: v for k, v in space.items() if k != "scheduler"}, "")
    eval_freq = (space.get("hyperparams") or {}).get("eval_freq")
    for key, value in (("timesteps", space["timesteps"]), ("hyperparams.eval_freq", eval_freq)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise SweepError(
                f"{path}: `{key}` must be a fixed positive integer (ASHA compares trials at the "
                f"same validation points), got {value!r}"
            )
    samples = space.get("samples", 1)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SweepError(f"{path}: `samples` must be a positive integer, got {samples!r}")
    algos = _values(space["algo"])
    for algo in algos:
        try:
            check_algo(str(algo))
        except TrainingError as err:
            raise SweepError(f"{path}: `algo`: {err}") from None
    for algo in space.get("per_algo") or {}:
        if algo not in algos:
            raise SweepError(f"{path}: `per_algo.{algo}`: not among the algorithms {algos}")
    for scenario in _values(space.get("scenario", "nominal")):
        try:
            check_scenario(str(scenario))
        except TrainingError as err:
            raise SweepError(f"{path}: `scenario`: {err}") from None
    sched = dict(space.get("scheduler") or {})
    unknown = sorted(set(sched) - {"grace_period", "reduction_factor"})
    if unknown:
        raise SweepError(f"{path}: unknown scheduler keys {unknown}")
    return space


def _values(value: Any) -> list[Any]:
    """The values a fixed value or a choice/grid may take (for the checks)."""
    if _is_sampler(value) and next(iter(value)) in ("choice", "grid"):
        return list(next(iter(value.values())))
    return [value]


def to_tune(space: Any) -> Any:
    """The space as Tune's ``param_space`` (samplers -> ``tune.choice`` ...)."""
    from ray import tune

    if _is_sampler(space):
        ((kind, arg),) = space.items()
        if kind == "choice":
            return tune.choice(arg)
        if kind == "grid":
            return tune.grid_search(arg)
        return getattr(tune, kind)(*arg)
    if isinstance(space, dict):
        return {k: to_tune(v) for k, v in space.items()}
    return space


# --- one trial ---------------------------------------------------------------------------------
def trial_hyperparams(config: dict[str, Any]) -> dict[str, Any]:
    """The ``--hyperparams`` of a trial: the common ones, then its algorithm's."""
    per_algo = (config.get("per_algo") or {}).get(config["algo"]) or {}
    return jsonable({**(config.get("hyperparams") or {}), **per_algo})


def trial_argv(config: dict[str, Any], out: str | Path, name: str) -> list[str]:
    """The ``train.py`` arguments of the trial ``config`` (a sample of the space)."""
    c = jsonable(config)
    argv = ["--algo", str(c["algo"]), "--scenario", str(c.get("scenario", "nominal"))]
    argv += ["--seed", str(int(c.get("seed", 0))), "--timesteps", str(int(c["timesteps"]))]
    argv += ["--out", str(out), "--name", name]
    for key, flag in (("n_envs", "--n-envs"), ("history", "--history")):
        if c.get(key) is not None:
            argv += [flag, str(int(c[key]))]
    hp = trial_hyperparams(c)
    if hp:
        # JSON is YAML 1.2: every value reads back as what was sampled (floats by their repr)
        argv += ["--hyperparams", *(f"{k}={json.dumps(v)}" for k, v in hp.items())]
    return [*argv, "--no-progress", "--verbose", "0"]


def trial_cpus(config: dict[str, Any]) -> int:
    """The CPUs a trial declares: its torch or numba threads, whichever is more (train.py's
    default: one each), so that Ray never puts more threads on a node than it has cores."""
    hp = trial_hyperparams(config)
    return max(1, int(hp.get("torch_threads", 1)), int(hp.get("numba_threads", 1)))


def command_line(argv: Sequence[str]) -> str:
    """``python train.py ...``, as train.py records it in ``command.txt``."""
    return "python train.py " + " ".join(shlex.quote(a) for a in argv)
