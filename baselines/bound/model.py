"""The reactor model in CasADi for the bound's NLP: the right-hand side from the same reaction
table as the compiled kernels, Radau IIA collocation, and the nominal scales."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from alkyl_gym import DEFAULT_PARAMS
from alkyl_gym.physics.kinetics import (
    HX_ORDER,
    HYDRIDE_TRANSFER,
    IC4,
    N_REACTIONS,
    N_SPECIES,
    R_GAS,
    REACTANTS,
    STOICH,
    T_INDEX,
)
from alkyl_gym.physics.model import coolant_for_temperature, jacobian
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import (
    P_A,
    P_BETA,
    P_E,
    P_GAMMA,
    P_HA,
    P_HX,
    P_KD,
    P_KLAV,
    P_THETA,
    P_TIN,
    P_X12IN,
    P_XH,
)

T_OFFSET = SETPOINT  # [K] the temperature is scaled as (T − T_OFFSET) / T_SCALE
T_SCALE = 10.0  # [K]


def casadi_rhs(x: Any, u: Any, p: Any) -> Any:
    """dx/dt of the 21-state model as a CasADi expression (the same equations as
    :func:`alkyl_gym.kernels.rhs_into`, from the same reaction table)."""
    import casadi as ca

    T = x[T_INDEX]
    theta = p[P_THETA]
    k = []
    r = []
    for j in range(N_REACTIONS):
        kj = p[P_A + j] * ca.exp(-p[P_E + j] / (R_GAS * T))
        if HX_ORDER[j] == 1:
            kj = kj * p[P_HX]
        a, b = int(REACTANTS[j, 0]), int(REACTANTS[j, 1])
        rj = kj * x[a]
        if b >= 0:
            rj = rj * x[b]
        k.append(kj)
        r.append(rj)
    z = 0
    for j in range(N_REACTIONS):
        if HYDRIDE_TRANSFER[j]:
            a, b = int(REACTANTS[j, 0]), int(REACTANTS[j, 1])
            other = a if b == IC4 else b
            z = z + k[j] * x[other]
    feed = p[P_KD] * p[P_XH] / (1.0 + z * p[P_HA] / p[P_KLAV])
    f = []
    for i in range(N_SPECIES):
        fi = -theta * x[i]
        if i == IC4:
            fi = fi + theta * feed
        if i == 1:
            fi = fi + theta * p[P_X12IN]
        for j in range(N_REACTIONS):
            if STOICH[i, j] != 0:
                fi = fi + float(STOICH[i, j]) * r[j]
        f.append(fi)
    total = r[0]
    for j in range(1, N_REACTIONS):
        total = total + r[j]
    f.append(theta * (p[P_TIN] - T) + p[P_BETA] * total - p[P_GAMMA] * (T - u))
    return ca.vertcat(*f)


def radau(degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radau IIA points ``tau`` (d,), the derivative matrix ``C`` (d+1, d) of the Lagrange basis
    on (0, tau) at the points, and the quadrature weights ``B`` (d,)."""
    import casadi as ca

    tau = np.asarray(ca.collocation_points(degree, "radau"), dtype=np.float64)
    nodes = np.concatenate([[0.0], tau])
    C = np.zeros((degree + 1, degree))
    B = np.zeros(degree)
    for j in range(degree + 1):
        coeff = np.array([1.0])
        for r in range(degree + 1):
            if r != j:
                coeff = np.convolve(coeff, [1.0, -nodes[r]]) / (nodes[j] - nodes[r])
        poly = np.poly1d(coeff)
        der = np.polyder(poly)
        for m in range(degree):
            C[j, m] = der(tau[m])
        if j > 0:
            B[j - 1] = np.polyint(poly)(1.0)
    return tau, C, B


@lru_cache(maxsize=1)
def nominal_scales() -> tuple[np.ndarray, np.ndarray]:
    """State scales (the nominal steady state at 283 K; 10 K for T) and each state's relaxation
    rate |J_ii| [1/s] at that point (to scale its collocation rows)."""
    u, x = coolant_for_temperature(T_OFFSET, DEFAULT_PARAMS)
    s = np.abs(x).copy()
    s[T_INDEX] = T_SCALE
    rate = np.abs(np.diag(jacobian(0.0, x, u, DEFAULT_PARAMS)))
    return s, rate
