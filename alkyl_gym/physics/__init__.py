"""The physics of the reactor: pure functions over a frozen parameter object, no Gymnasium.

The bottom layer of the library (docs/architecture.md); everything above it (the plant, the env,
the scoring) calls it, and it calls nothing above it. The model it implements is described in
docs/model.md.

- :mod:`~alkyl_gym.physics.kinetics`: the reactions as one data table, the species, the
  stoichiometry derived from it.
- :mod:`~alkyl_gym.physics.params`: :class:`ReactorParams` (frozen, a unit on every field) and
  its packed vector.
- :mod:`~alkyl_gym.physics.kernels`: the compiled (numba) kernels: the right-hand side, its
  Jacobian, the heat generation, the Rodas3 step.
- :mod:`~alkyl_gym.physics.model`: :func:`rhs`, :func:`jacobian`, steady states, the coolant that
  holds a temperature.
- :mod:`~alkyl_gym.physics.integrator`: the L-stable Rosenbrock integrator and its failure
  contract.
- :mod:`~alkyl_gym.physics.numpy_model`: the plain NumPy right-hand side, the independent
  reference the kernels are checked against.
"""

from __future__ import annotations

from alkyl_gym.physics.integrator import (
    IntegrationError,
    SolverOptions,
    advance,
    advance_batch,
)
from alkyl_gym.physics.kinetics import (
    REACTION_NAMES,
    REACTIONS,
    SPECIES,
    SPECIES_NAMES,
    STATE_NAMES,
)
from alkyl_gym.physics.model import (
    SteadyStateError,
    coolant_for_temperature,
    heat_generation,
    isobutane_feed,
    jacobian,
    reaction_rates,
    rhs,
    steady_state,
)
from alkyl_gym.physics.params import DEFAULT_PARAMS, ReactorParams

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
