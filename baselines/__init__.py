"""Classical baselines for Alkylation-v0: the paper's observer-PI and its rivals, by name.

>>> import baselines
>>> policy = baselines.make_policy("observer_pi", env)     # tuned defaults (tuned.json)
>>> baselines.available()
"""

from baselines.controllers import (
    BaselinePolicy,
    ConstantCoolant,
    LinearizingController,
    ObserverPI,
    PIController,
    identify_fopdt,
    nominal_heat_generation,
    simc_gains,
)

__all__ = [
    "BaselinePolicy",
    "ConstantCoolant",
    "LinearizingController",
    "ObserverPI",
    "PIController",
    "identify_fopdt",
    "nominal_heat_generation",
    "simc_gains",
]
