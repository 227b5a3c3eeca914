"""alkyl_gym: a Gymnasium benchmark for the temperature control of a H2SO4 alkylation reactor."""

from __future__ import annotations

# the physics' public names, re-exported so that ``from alkyl_gym import rhs`` keeps working
from alkyl_gym.physics import (
    DEFAULT_PARAMS,
    REACTION_NAMES,
    REACTIONS,
    SPECIES,
    SPECIES_NAMES,
    STATE_NAMES,
    IntegrationError,
    ReactorParams,
    SolverOptions,
    SteadyStateError,
    advance,
    advance_batch,
    coolant_for_temperature,
    heat_generation,
    isobutane_feed,
    jacobian,
    reaction_rates,
    rhs,
    steady_state,
)

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_PARAMS",
    "REACTIONS",
    "REACTION_NAMES",
    "SPECIES",
    "SPECIES_NAMES",
    "STATE_NAMES",
    "IntegrationError",
    "ReactorParams",
    "SolverOptions",
    "SteadyStateError",
    "advance",
    "advance_batch",
    "coolant_for_temperature",
    "heat_generation",
    "isobutane_feed",
    "jacobian",
    "reaction_rates",
    "rhs",
    "steady_state",
]

# Registration happens on import (Gymnasium 1.x has no plugin entry points), which also makes
# ``gymnasium.make("alkyl_gym:Alkylation-v1")`` work without an explicit import.
import gymnasium as _gym

from alkyl_gym.env import AlkylationEnv, AlkylationVectorEnv, EnvConfig, decode_observation

# ENV_ID_V0 is the previous version, kept so that results and agents made on it reproduce: the
# same env with v0's termination penalty (``penalty="edge"``; see the env's Version History).
from alkyl_gym.util import ENV_ID, ENV_ID_V0

for _id, _kwargs in ((ENV_ID, {}), (ENV_ID_V0, {"penalty": "edge"})):
    if _id not in _gym.registry:
        _gym.register(
            id=_id,
            entry_point="alkyl_gym.env:AlkylationEnv",
            vector_entry_point="alkyl_gym.vector:AlkylationVectorEnv",
            kwargs=_kwargs,
            # no max_episode_steps: the env truncates at its own episode_length / dt (360 steps
            # by default), which a fixed TimeLimit would contradict for any other dt or length
        )
__all__ += [
    "ENV_ID",
    "ENV_ID_V0",
    "AlkylationEnv",
    "AlkylationVectorEnv",
    "EnvConfig",
    "decode_observation",
]
