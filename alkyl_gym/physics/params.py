"""Physical parameters of the reactor as a frozen, validated dataclass.

Each field's unit and source (the paper, or chosen here and why): docs/model.md, "Parameters".
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from alkyl_gym.physics.kinetics import A_SI, E_SI, N_REACTIONS, REACTION_NAMES

# Layout of the packed parameter vector that the compiled kernels read.
P_THETA, P_TIN, P_X12IN, P_HX, P_BETA, P_GAMMA, P_KD, P_XH, P_HA, P_KLAV = range(10)
P_A = 10
P_E = P_A + N_REACTIONS
N_PARAMS = P_E + N_REACTIONS

_POSITIVE = ("theta", "beta", "gamma", "Kd", "Ha", "kLaV", "T_in")
_NONNEGATIVE = ("x12_in", "HX", "x_h")
#: The scalars that may be 0 (concentrations: a shut feed is a legal plant); the others are > 0.
NONNEGATIVE = _NONNEGATIVE
#: The largest scalar parameter and pre-exponential factor, as a multiple of its nominal value:
#: far past any plant, room for the solver's own isothermal trick (gamma = 1e6), and small
#: enough that the model's arithmetic stays finite (each scalar at 1e8 times nominal runs an
#: episode without NaN; the jacket coefficient at 1e298 times gave NaN at the first step, and
#: kLaV = 1e300 was accepted).
MAX_FACTOR = 1e8
MAX_T_IN = 1000.0  # [K]
MAX_E = 1e7  # [J/mol]


@dataclass(frozen=True)
class ReactorParams:
    """Every physical parameter of the alkylation CSTR, in SI units.

    Vary with :func:`dataclasses.replace` (or :meth:`scaled_kinetics`); instances are immutable
    and validated on construction: a bad value raises ``ValueError`` naming the field.
    """

    theta: float = 8.33e-4  # [1/s] inverse residence time (20 min)
    T_in: float = 283.0  # [K] feed temperature
    x12_in: float = 145.4  # [mol/m³] propylene feed (dissolves fast)
    HX: float = 1776.0  # [mol/m³] sulfuric acid, held constant
    beta: float = 0.3266  # [K m³/mol] lumped reaction enthalpy / (rho cp)
    gamma: float = 0.01  # [1/s] jacket heat-transfer coefficient / (rho cp V)
    Kd: float = 1.0  # [-] isobutane distribution coefficient
    x_h: float = 862.5  # [mol/m³] isobutane in the hydrocarbon phase
    Ha: float = 1.0  # [-] acid/hydrocarbon ratio
    kLaV: float = 1.0e-3  # [1/s] isobutane volumetric mass-transfer coefficient
    A: tuple[float, ...] = field(default=tuple(A_SI.tolist()))  # [m³/(mol s) or 1/s] per reaction
    E: tuple[float, ...] = field(default=tuple(E_SI.tolist()))  # [J/mol] per reaction

    def __post_init__(self) -> None:
        for name in (*_POSITIVE, *_NONNEGATIVE):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                raise ValueError(f"`{name}` must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"`{name}` must be finite, got {value!r}")
            if name in _POSITIVE and value <= 0:
                raise ValueError(f"`{name}` must be > 0, got {value!r}")
            if name in _NONNEGATIVE and value < 0:
                raise ValueError(f"`{name}` must be >= 0 (a concentration), got {value!r}")
            top = MAX_T_IN if name == "T_in" else MAX_FACTOR * _NOMINAL[name]
            if float(value) > top:
                raise ValueError(f"`{name}` must be <= {top:.4g}, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("A", "E"):
            try:
                values = tuple(float(v) for v in getattr(self, name))
            except (TypeError, ValueError):
                raise ValueError(
                    f"`{name}` must be {N_REACTIONS} real numbers, got {getattr(self, name)!r}"
                ) from None
            if len(values) != N_REACTIONS:
                raise ValueError(f"`{name}` must have {N_REACTIONS} entries, got {len(values)}")
            for j, (rx, v) in enumerate(zip(REACTION_NAMES, values)):
                if not math.isfinite(v):
                    raise ValueError(f"`{name}` of reaction {rx} must be finite, got {v!r}")
                if name == "A" and v <= 0:
                    raise ValueError(f"`A` of reaction {rx} must be > 0, got {v!r}")
                if name == "E" and v < 0:
                    raise ValueError(f"`E` of reaction {rx} must be >= 0, got {v!r}")
                top = MAX_FACTOR * A_SI[j] if name == "A" else MAX_E
                if v > top:
                    raise ValueError(f"`{name}` of reaction {rx} must be <= {top:.4g}, got {v!r}")
            object.__setattr__(self, name, values)

    @cached_property
    def packed(self) -> np.ndarray:
        """The parameters as the float64 vector (``N_PARAMS``,) that the compiled kernels read."""
        p = np.empty(N_PARAMS)
        p[:P_A] = (
            self.theta,
            self.T_in,
            self.x12_in,
            self.HX,
            self.beta,
            self.gamma,
            self.Kd,
            self.x_h,
            self.Ha,
            self.kLaV,
        )
        p[P_A:P_E] = self.A
        p[P_E:] = self.E
        p.flags.writeable = False
        return p

    def replace(self, **changes: Any) -> ReactorParams:
        """Shorthand for :func:`dataclasses.replace`."""
        return dataclasses.replace(self, **changes)

    def scaled_kinetics(
        self, a_factor: float | np.ndarray = 1.0, e_shift: float | np.ndarray = 0.0
    ) -> ReactorParams:
        """A copy with every ``A_j`` multiplied by ``a_factor`` and ``e_shift`` [J/mol] added to ``E_j``."""
        a = np.asarray(self.A) * np.broadcast_to(a_factor, (N_REACTIONS,))
        e = np.asarray(self.E) + np.broadcast_to(e_shift, (N_REACTIONS,))
        return dataclasses.replace(self, A=tuple(a.tolist()), E=tuple(e.tolist()))

    @classmethod
    def from_packed(cls, p: np.ndarray) -> ReactorParams:
        """Inverse of :attr:`packed`."""
        p = np.asarray(p, dtype=np.float64)
        if p.shape != (N_PARAMS,):
            raise ValueError(f"packed parameters must have shape ({N_PARAMS},), got {p.shape}")
        names = ("theta", "T_in", "x12_in", "HX", "beta", "gamma", "Kd", "x_h", "Ha", "kLaV")
        return cls(
            **{n: float(p[i]) for i, n in enumerate(names)},
            A=tuple(p[P_A:P_E].tolist()),
            E=tuple(p[P_E:].tolist()),
        )


#: The nominal value of each scalar parameter (the field defaults), which MAX_FACTOR multiplies.
_NOMINAL: dict[str, float] = {
    f.name: float(f.default)  # type: ignore[arg-type]
    for f in dataclasses.fields(ReactorParams)
    if f.name in _POSITIVE + _NONNEGATIVE
}
DEFAULT_PARAMS = ReactorParams()
