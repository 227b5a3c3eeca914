"""The parametric uncertainty of a scenario's true plant (:class:`Uncertainty`), and the field
check that every part of a scenario file shares (unknown keys named, with a "did you mean")."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from alkyl_gym.physics.kinetics import N_REACTIONS
from alkyl_gym.scenarios.distributions import ONE, ZERO, Dist, as_dist, check_support
from alkyl_gym.util import did_you_mean

#: The largest uncertainty factor and E shift [J/mol]: times a file's largest parameter
#: (``spec.MAX_PARAM_FACTOR`` of nominal) they stay within ReactorParams' MAX_FACTOR. The
#: smallest factor is its inverse (5e-324 underflowed a rate to 0: every reset failed).
MAX_UNCERTAINTY_FACTOR = 1e3
MAX_E_SHIFT = 1e6


def suggest(word: str, options: Sequence[str]) -> str:
    """The hint for a misspelt scenario key (a prefix counts: ``unc`` -> ``uncertainty``)."""
    return did_you_mean(word, options, prefix=True)


def check_keys(path: str, spec: Mapping[str, Any], allowed: Sequence[str]) -> None:
    for key in spec:
        if key not in allowed:
            where = f"`{path}.{key}`" if path else f"`{key}`"
            raise ValueError(
                f"{where} is not a scenario field{suggest(str(key), allowed)}; "
                f"fields: {', '.join(allowed)}"
            )


def _per_reaction(spec: object, path: str) -> Dist | tuple[Dist, ...]:
    if isinstance(spec, (list, tuple)):
        if len(spec) != N_REACTIONS:
            raise ValueError(
                f"`{path}` per reaction must have {N_REACTIONS} entries, got {len(spec)}"
            )
        return tuple(as_dist(s, f"{path}[{j}]") for j, s in enumerate(spec))
    return as_dist(spec, path)


def _each(dist: Dist | tuple[Dist, ...]) -> tuple[Dist, ...]:
    return dist if isinstance(dist, tuple) else (dist,) * N_REACTIONS


def _spec(dist: Dist | tuple[Dist, ...]) -> Any:
    return [d.to_spec() for d in dist] if isinstance(dist, tuple) else dist.to_spec()


@dataclass(frozen=True)
class Uncertainty:
    """Parametric uncertainty of the true plant, drawn once per episode.

    ``A_factor`` multiplies each ``A_j`` and ``E_shift`` [J/mol] is added to each ``E_j``: one
    distribution (drawn independently for each of the 17 reactions) or a list of 17, in Table A.1's
    order. Shifted activation energies are floored at 0 (the hydride transfers have ``E = 0``).
    ``beta_factor``, ``gamma_factor`` (fouling: < 1) and ``kLaV_factor`` multiply those parameters.
    Below ``kLaV`` ≈ 4.79e-4 1/s (at the defaults) the chain starves and the reactor falls to low conversion.
    """

    A_factor: Dist | tuple[Dist, ...] = ONE
    E_shift: Dist | tuple[Dist, ...] = ZERO  # [J/mol]
    beta_factor: Dist = ONE
    gamma_factor: Dist = ONE
    kLaV_factor: Dist = ONE

    def __post_init__(self) -> None:
        self.validate("uncertainty")

    def validate(self, path: str) -> None:
        set_ = object.__setattr__
        set_(self, "A_factor", _per_reaction(self.A_factor, f"{path}.A_factor"))
        set_(self, "E_shift", _per_reaction(self.E_shift, f"{path}.E_shift"))
        # bounded so that a file's parameters times its factors stay within ReactorParams'
        # bounds (MAX_FACTOR): every draw is legal, none fails at reset or turns into NaN
        for j, d in enumerate(_each(self.A_factor)):
            where = f"{path}.A_factor" + (f"[{j}]" if isinstance(self.A_factor, tuple) else "")
            check_support(where, d, ge=1.0 / MAX_UNCERTAINTY_FACTOR, le=MAX_UNCERTAINTY_FACTOR)
        for j, d in enumerate(_each(self.E_shift)):
            where = f"{path}.E_shift" + (f"[{j}]" if isinstance(self.E_shift, tuple) else "")
            check_support(where, d, ge=-MAX_E_SHIFT, le=MAX_E_SHIFT)
        for name in ("beta_factor", "gamma_factor", "kLaV_factor"):
            set_(self, name, as_dist(getattr(self, name), f"{path}.{name}"))
            check_support(
                f"{path}.{name}",
                getattr(self, name),
                ge=1.0 / MAX_UNCERTAINTY_FACTOR,
                le=MAX_UNCERTAINTY_FACTOR,
            )

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        return {
            "A_factor": [d.sample(rng) for d in _each(self.A_factor)],
            "E_shift": [d.sample(rng) for d in _each(self.E_shift)],
            "beta_factor": self.beta_factor.sample(rng),
            "gamma_factor": self.gamma_factor.sample(rng),
            "kLaV_factor": self.kLaV_factor.sample(rng),
        }

    def to_dict(self) -> dict[str, Any]:
        return {f.name: _spec(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any] | None, path: str = "uncertainty") -> Uncertainty:
        if spec is not None and not isinstance(spec, Mapping):
            raise ValueError(
                f"`{path}` must be a mapping of factors ({{kLaV_factor: {{uniform: [0.8, 1.2]}}}}), "
                f"got {spec!r}"
            )
        spec = dict(spec or {})
        check_keys(path, spec, [f.name for f in fields(cls)])
        try:
            return cls(**spec)
        except ValueError as err:
            raise ValueError(str(err).replace("`uncertainty", f"`{path}", 1)) from None


NO_UNCERTAINTY = Uncertainty()
