"""Scenarios: disturbances, model uncertainty, initial conditions, noise, delay and lag.

A :class:`Scenario` is a frozen, validated description that loads from and saves to YAML or JSON;
``Scenario.sample(rng, n_steps=..., dt=...)`` draws one :class:`~alkyl_gym.episode.Episode`, which
is all the env reads. :func:`resolve_scenario` is the env's front door::

    resolve_scenario(None)                  # nominal/train
    resolve_scenario("load", split="test")  # a built-in family
    resolve_scenario("load/test")           # the same, by its reported name
    resolve_scenario("my_plant.yaml")       # a file
    resolve_scenario(Scenario(...))         # an object, as it is

See ``docs/scenarios.md`` for the families and the file format.
"""

from __future__ import annotations

from pathlib import Path

from alkyl_gym.scenarios.builtin import FAMILY_SPLITS, SCENARIO_FAMILIES
from alkyl_gym.scenarios.distributions import (
    Dist,
    Fixed,
    LogUniform,
    Mixture,
    RandInt,
    Uniform,
    as_dist,
)
from alkyl_gym.scenarios.episodes import episode_from_values
from alkyl_gym.scenarios.profiles import TARGETS, Ramp, RandomWalk, Sinusoid, Step, step_interval
from alkyl_gym.scenarios.seeds import (
    RUN_SEED_STRIDE,
    RUN_SEEDS,
    SEED_PLAN,
    TEST_SEEDS,
    TRAIN_SEEDS,
    SeedBlock,
    episode_seeds,
    run_seeds,
    seed_block,
    split_of_seed,
)
from alkyl_gym.scenarios.spec import FILE_SUFFIXES, Scenario
from alkyl_gym.scenarios.uncertainty import Uncertainty
from alkyl_gym.util import close_match
from alkyl_gym.yaml_io import short_repr

DEFAULT_SCENARIO = "nominal"

__all__ = [
    "DEFAULT_SCENARIO",
    "RUN_SEEDS",
    "RUN_SEED_STRIDE",
    "SCENARIO_FAMILIES",
    "SEED_PLAN",
    "TARGETS",
    "TEST_SEEDS",
    "TRAIN_SEEDS",
    "Dist",
    "Fixed",
    "LogUniform",
    "Mixture",
    "Ramp",
    "RandInt",
    "RandomWalk",
    "Scenario",
    "SeedBlock",
    "Sinusoid",
    "Step",
    "Uncertainty",
    "Uniform",
    "as_dist",
    "episode_from_values",
    "episode_seeds",
    "resolve_scenario",
    "run_seeds",
    "seed_block",
    "split_of_seed",
    "step_interval",
]


def resolve_scenario(spec: str | Path | Scenario | None = None, split: str = "train") -> Scenario:
    """The scenario that ``spec`` names.

    Args:
        spec: ``None`` (the nominal family), a family name (``"load"``, or ``"load/test"`` with
            its split), a :class:`Scenario` (returned as it is, with its own split), or a path to
            a ``.yaml``/``.yml``/``.json`` file.
        split: ``"train"`` or ``"test"``, for a family or a file with ``splits``; a file
            without ``splits`` keeps its own ``split`` field (default ``"custom"``).

    Raises:
        ValueError: an unknown family or split (with the known ones and a close match), or an
            invalid field in a file (naming the field and the bound it broke).
        FileNotFoundError: a path that does not exist.
    """
    if isinstance(spec, Scenario):
        return spec
    if spec is None:
        spec = DEFAULT_SCENARIO
    if isinstance(spec, Path) or (isinstance(spec, str) and spec.lower().endswith(FILE_SUFFIXES)):
        path = Path(spec)
        if not path.is_file():
            raise FileNotFoundError(f"no scenario file at {str(path)!r}")
        return Scenario.load(path, split=split)
    if not isinstance(spec, str):
        # a wrong value, not a wrong keyword: ValueError, as every bad input of the env
        raise ValueError(
            f"a scenario is None, a name, a Scenario or a path, got {type(spec).__name__}"
        )
    name = spec
    if "/" in name:
        name, split = name.split("/", 1)
    if name not in SCENARIO_FAMILIES:
        known = list(SCENARIO_FAMILIES)
        close = close_match(name, known)
        hint = f"did you mean {close!r}? " if close else ""
        raise ValueError(
            f"unknown scenario {short_repr(spec)}; {hint}known: {', '.join(known)} "
            f"(or a Scenario, or a path ending {'/'.join(FILE_SUFFIXES)})"
        )
    if split not in FAMILY_SPLITS:
        close = close_match(split, FAMILY_SPLITS)
        hint = f"did you mean {close!r}? " if close else ""
        raise ValueError(f"unknown split {split!r}; {hint}known: {', '.join(FAMILY_SPLITS)}")
    return SCENARIO_FAMILIES[name][split]
