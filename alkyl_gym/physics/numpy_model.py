"""A plain, vectorised NumPy right-hand side of the reactor (docs/model.md), without numba.

It is built from the reaction tables of :mod:`alkyl_gym.physics.kinetics` (the stoichiometric matrix
``STOICH``, the reactant table ``REACTANTS``, the acid orders ``HX_ORDER``) and the fields of a
:class:`~alkyl_gym.physics.params.ReactorParams`, independently of the compiled kernels in
:mod:`alkyl_gym.physics.kernels`. It has two jobs:

- the reference "numpy rhs" of the integrator benchmark (``benchmarks/bench_integrator.py``),
  the cost that the engine's speed targets (30× per step, 100× per reactor-step at N = 256)
  are measured against;
- an independent cross-check of the compiled kernel (``tests/test_numpy_model.py``).

Every function accepts one state of shape (21,) or a stack of states (..., 21); the coolant
``u`` broadcasts against the leading axes.
"""

from __future__ import annotations

import numpy as np

from alkyl_gym.physics.kinetics import (
    C3E,
    HX_ORDER,
    IC4,
    N_SPECIES,
    R_GAS,
    REACTANTS,
    STOICH,
)
from alkyl_gym.physics.params import DEFAULT_PARAMS, ReactorParams

# Reactant index table with the missing second reactant of the unimolecular steps pointed at a
# column of ones (appended below), so that every rate is k_j * x[a_j] * x[b_j] without branches.
_ONE = N_SPECIES
_REACT = np.where(REACTANTS >= 0, REACTANTS, _ONE)
# Hydride transfers consume isobutane; for those, z (Eq. 2) sums k_j times the *other* reactant.
_HYDRIDE = STOICH[IC4] < 0
_OTHER = np.where(REACTANTS[:, 0] == IC4, REACTANTS[:, 1], REACTANTS[:, 0])[_HYDRIDE]


def _as_states(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.shape[-1:] != (N_SPECIES + 1,):
        raise ValueError(f"state must have shape (..., {N_SPECIES + 1}), got {x.shape}")
    return x


def rate_constants(T: np.ndarray | float, params: ReactorParams = DEFAULT_PARAMS) -> np.ndarray:
    """Arrhenius k_j(T) (..., 17) with the acid concentration folded in where a step consumes HX.

    Units: m³/(mol s) for bimolecular steps, 1/s for unimolecular ones and for HX-consuming
    steps once multiplied by [HX].
    """
    A = np.asarray(params.A)
    E = np.asarray(params.E)
    T = np.asarray(T, dtype=np.float64)[..., None]
    return A * np.exp(-E / (R_GAS * T)) * params.HX**HX_ORDER


def reaction_rates(x: np.ndarray, params: ReactorParams = DEFAULT_PARAMS) -> np.ndarray:
    """The 17 reaction rates r_j [mol/(m³ s)] (..., 17) in Table A.1's order."""
    x = _as_states(x)
    c = np.concatenate([x[..., :N_SPECIES], np.ones((*x.shape[:-1], 1))], axis=-1)
    k = rate_constants(x[..., N_SPECIES], params)
    return k * c[..., _REACT[:, 0]] * c[..., _REACT[:, 1]]


def isobutane_feed(x: np.ndarray, params: ReactorParams = DEFAULT_PARAMS) -> np.ndarray:
    """Eq. 2: x1_in[iC4] = Kd x_h / (1 + z Ha / kLaV) [mol/m³], z the iC4 consumption rate [1/s]."""
    x = _as_states(x)
    k = rate_constants(x[..., N_SPECIES], params)
    z = np.sum(k[..., _HYDRIDE] * x[..., _OTHER], axis=-1)
    return params.Kd * params.x_h / (1.0 + z * params.Ha / params.kLaV)


def heat_generation(x: np.ndarray, params: ReactorParams = DEFAULT_PARAMS) -> np.ndarray:
    """η = β Σ_j r_j [K/s]: one lumped enthalpy for all 17 steps, as in the paper."""
    return params.beta * reaction_rates(x, params).sum(axis=-1)


def rhs(
    t: float, x: np.ndarray, u: np.ndarray | float, params: ReactorParams = DEFAULT_PARAMS
) -> np.ndarray:
    """dx/dt (..., 21) of Eqs. 2, 3.a, 3.b; ``t`` is unused (autonomous), kept for solve_ivp.

    dx1/dt = θ (x1_in − x1) + S r,   dT/dt = θ (T_in − T) + β Σ r − γ (T − u).
    """
    x = _as_states(x)
    r = reaction_rates(x, params)
    x1 = x[..., :N_SPECIES]
    T = x[..., N_SPECIES]
    x1_in = np.zeros_like(x1)
    x1_in[..., IC4] = isobutane_feed(x, params)
    x1_in[..., C3E] = params.x12_in
    dx1 = params.theta * (x1_in - x1) + r @ STOICH.T
    dT = (
        params.theta * (params.T_in - T)
        + params.beta * r.sum(axis=-1)
        - params.gamma * (T - np.asarray(u, dtype=np.float64))
    )
    return np.concatenate([dx1, dT[..., None]], axis=-1)
