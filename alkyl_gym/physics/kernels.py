"""Compiled (numba) kernels: reaction rates, right-hand side, analytic Jacobian, Rodas3.

Everything here works on raw arrays: a state ``x`` (21,), a coolant ``u`` [K] and the packed
parameter vector ``p`` (``params.N_PARAMS``,). The public, validated API is in
:mod:`alkyl_gym.physics.model` and :mod:`alkyl_gym.physics.integrator`. Kernels are cached on disk
(``cache=True``) so that compilation is paid once per machine, not once per process.

The rate law, the rhs, its Jacobian and the Rodas3 step that calls both live in one file on
purpose: numba inlines and caches kernels per module, and a cached caller is not recompiled when a
callee in another module changes, so splitting them would risk stale kernels on disk.
"""

from __future__ import annotations

import os
from typing import TypedDict

import numba as nb
import numpy as np

from alkyl_gym.physics.kinetics import (
    HX_ORDER,
    IC4,
    N_REACTIONS,
    N_SPECIES,
    N_STATES,
    R_GAS,
    REACTANTS,
    STOICH,
)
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

NS = N_SPECIES
NX = N_STATES
NR = N_REACTIONS
TI = NS  # index of the temperature


def _product_table() -> np.ndarray:
    prod = np.full((NR, 2), -1, dtype=np.int64)
    for j in range(NR):
        idx = np.nonzero(STOICH[:, j] > 0)[0]
        prod[j, : len(idx)] = idx
    return prod


_REACT = REACTANTS.copy()
_PROD = _product_table()
_HXO = HX_ORDER.copy()
# For the hydride transfers (the reactions that consume iC4) the index of the other reactant.
_ZOTHER = np.full(NR, -1, dtype=np.int64)
for _j in range(NR):
    if STOICH[IC4, _j] < 0:
        _ZOTHER[_j] = _REACT[_j, 0] if _REACT[_j, 1] == IC4 else _REACT[_j, 1]


class _JitOptions(TypedDict):
    cache: bool
    nogil: bool


# typed, so that ``nb.njit(**_JIT)`` matches numba's keyword-only overload
_JIT: _JitOptions = {"cache": True, "nogil": True}


@nb.njit(**_JIT)
def rate_constants(T, p, k):
    """k_j(T) with the acid factor folded in for the steps that consume HX."""
    for j in range(NR):
        kj = p[P_A + j] * np.exp(-p[P_E + j] / (R_GAS * T))
        if _HXO[j] == 1:
            kj *= p[P_HX]
        k[j] = kj


@nb.njit(**_JIT)
def rates(x, p, k, r):
    """Reaction rates r_j [mol/(m³ s)]; fills ``k`` (rate constants, HX folded in) too."""
    rate_constants(x[TI], p, k)
    for j in range(NR):
        rj = k[j] * x[_REACT[j, 0]]
        if _REACT[j, 1] >= 0:
            rj *= x[_REACT[j, 1]]
        r[j] = rj


@nb.njit(**_JIT)
def isobutane_feed(x, p, k):
    """Eq. 2: the mass-transfer-limited isobutane feed and z (the iC4 consumption rate, 1/s)."""
    z = 0.0
    for j in range(NR):
        if _ZOTHER[j] >= 0:
            z += k[j] * x[_ZOTHER[j]]
    return p[P_KD] * p[P_XH] / (1.0 + z * p[P_HA] / p[P_KLAV]), z


@nb.njit(**_JIT)
def rhs_into(x, u, p, k, r, f):
    rates(x, p, k, r)
    theta = p[P_THETA]
    for i in range(NS):
        f[i] = -theta * x[i]
    feed, _ = isobutane_feed(x, p, k)
    f[IC4] += theta * feed
    f[1] += theta * p[P_X12IN]
    total = 0.0
    for j in range(NR):
        rj = r[j]
        total += rj
        f[_REACT[j, 0]] -= rj
        if _REACT[j, 1] >= 0:
            f[_REACT[j, 1]] -= rj
        if _PROD[j, 0] >= 0:
            f[_PROD[j, 0]] += rj
        if _PROD[j, 1] >= 0:
            f[_PROD[j, 1]] += rj
    T = x[TI]
    f[TI] = theta * (p[P_TIN] - T) + p[P_BETA] * total - p[P_GAMMA] * (T - u)


@nb.njit(**_JIT)
def jac_into(x, u, p, k, r, J):
    rates(x, p, k, r)
    theta = p[P_THETA]
    beta = p[P_BETA]
    T = x[TI]
    for a in range(NX):
        for b in range(NX):
            J[a, b] = 0.0
    for i in range(NS):
        J[i, i] = -theta
    for j in range(NR):
        a = _REACT[j, 0]
        b = _REACT[j, 1]
        drdT = r[j] * p[P_E + j] / (R_GAS * T * T)
        if b >= 0:
            drda = k[j] * x[b]
            drdb = k[j] * x[a]
        else:
            drda = k[j]
            drdb = 0.0
        for n in range(2):
            s = _REACT[j, n]
            if s >= 0:
                J[s, a] -= drda
                J[s, TI] -= drdT
                if b >= 0:
                    J[s, b] -= drdb
        for n in range(2):
            s = _PROD[j, n]
            if s >= 0:
                J[s, a] += drda
                J[s, TI] += drdT
                if b >= 0:
                    J[s, b] += drdb
        J[TI, a] += beta * drda
        if b >= 0:
            J[TI, b] += beta * drdb
        J[TI, TI] += beta * drdT
    # Eq. 2: the isobutane feed falls as the ions that consume iC4 grow.
    ratio = p[P_HA] / p[P_KLAV]
    feed, z = isobutane_feed(x, p, k)
    dfeed_dz = -feed * ratio / (1.0 + z * ratio)
    dzdT = 0.0
    for j in range(NR):
        o = _ZOTHER[j]
        if o >= 0:
            J[IC4, o] += theta * dfeed_dz * k[j]
            dzdT += k[j] * x[o] * p[P_E + j] / (R_GAS * T * T)
    J[IC4, TI] += theta * dfeed_dz * dzdT
    J[TI, TI] += -theta - p[P_GAMMA]


@nb.njit(**_JIT)
def rhs_kernel(x, u, p):
    k = np.empty(NR)
    r = np.empty(NR)
    f = np.empty(NX)
    rhs_into(x, u, p, k, r, f)
    return f


@nb.njit(**_JIT)
def jac_kernel(x, u, p):
    k = np.empty(NR)
    r = np.empty(NR)
    J = np.empty((NX, NX))
    jac_into(x, u, p, k, r, J)
    return J


@nb.njit(**_JIT)
def rates_kernel(x, p):
    k = np.empty(NR)
    r = np.empty(NR)
    rates(x, p, k, r)
    return r


# --- dense LU with partial pivoting for the 21x21 iteration matrix -------------------------


@nb.njit(**_JIT)
def lu_factor(M, piv):
    n = M.shape[0]
    for c in range(n):
        best = c
        big = abs(M[c, c])
        for i in range(c + 1, n):
            v = abs(M[i, c])
            if v > big:
                big = v
                best = i
        piv[c] = best
        if big == 0.0 or not np.isfinite(big):
            return False
        if best != c:
            for m in range(n):
                tmp = M[c, m]
                M[c, m] = M[best, m]
                M[best, m] = tmp
        inv = 1.0 / M[c, c]
        for i in range(c + 1, n):
            M[i, c] *= inv
            f = M[i, c]
            if f != 0.0:
                for m in range(c + 1, n):
                    M[i, m] -= f * M[c, m]
    return True


@nb.njit(**_JIT)
def lu_solve(M, piv, b):
    n = M.shape[0]
    for c in range(n):
        pc = piv[c]
        if pc != c:
            tmp = b[c]
            b[c] = b[pc]
            b[pc] = tmp
    for i in range(n):
        s = b[i]
        for m in range(i):
            s -= M[i, m] * b[m]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for m in range(i + 1, n):
            s -= M[i, m] * b[m]
        b[i] = s / M[i, i]


# --- Rodas3 (Sandu et al. 1997, as in KPP): 4 stages, 3 new f, order 3(2), L-stable --------

_GAMMA1 = 0.5
_A = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 0.0, 1.0]])  # A[i-1, j] for stage i>0
_C = np.array([[4.0, 0.0, 0.0], [1.0, -1.0, 0.0], [1.0, -1.0, -8.0 / 3.0]])
_M = np.array([2.0, 0.0, 1.0, 1.0])
_NEWF = np.array([True, False, True, True])
_ELO = 3.0
_FAC_MIN = 0.2
_FAC_MAX = 6.0
_FAC_SAFE = 0.9
_FAC_REJ = 0.1

#: status codes of :func:`integrate`
OK, MAX_STEPS, STEP_TOO_SMALL, NON_FINITE = 0, 1, 2, 3


_GAUSS_T = np.array([0.5 - np.sqrt(15.0) / 10.0, 0.5, 0.5 + np.sqrt(15.0) / 10.0])
_GAUSS_W = np.array([5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0])


@nb.njit(**_JIT)
def _hermite_square_integral(T0, d0, T1, d1, h, t_ref):
    """∫ (T(s) - t_ref)² ds over one step, T the cubic Hermite interpolant of the end values and slopes.

    Gauss–Legendre with 3 nodes is exact for degree 5; the squared cubic is degree 6, so the
    quadrature error is O(h⁷) on top of the interpolant's O(h⁴) (the step is order 3 anyway).
    """
    acc = 0.0
    for g in range(3):
        s = _GAUSS_T[g]
        s2 = s * s
        s3 = s2 * s
        Ts = (
            (2.0 * s3 - 3.0 * s2 + 1.0) * T0
            + (s3 - 2.0 * s2 + s) * h * d0
            + (-2.0 * s3 + 3.0 * s2) * T1
            + (s3 - s2) * h * d1
        )
        e = Ts - t_ref
        acc += _GAUSS_W[g] * e * e
    return acc * h


@nb.njit(**_JIT)
def integrate(x, u, p, dt, t_ref, rtol, atol, h0, max_steps, out):
    """Advance ``x`` over ``dt`` seconds with the coolant ``u`` held (Rodas3, adaptive steps).

    Writes the end state to ``out[:NX]`` and the integral of ``(T - t_ref)**2`` over the interval
    to ``out[NX]`` (from the Hermite interpolant of T on each accepted step).
    Returns (status, steps, rejected, h_next); status is one of OK, MAX_STEPS, STEP_TOO_SMALL,
    NON_FINITE, and on failure ``out`` holds the last good state.
    """
    y = np.empty(NX)
    ynew = np.empty(NX)
    f0 = np.empty(NX)
    fs = np.empty(NX)
    K = np.empty((4, NX))
    J = np.empty((NX, NX))
    M = np.empty((NX, NX))
    piv = np.empty(NX, dtype=np.int64)
    kk = np.empty(NR)
    rr = np.empty(NR)
    for i in range(NX):
        y[i] = x[i]
    q = 0.0
    t = 0.0
    h = min(h0, dt) if h0 > 0.0 else dt
    hmin = 1e-18  # [s]; ions live nanoseconds, so only a truly stuck step gets here
    steps = 0
    rejected = 0
    reject_last = False
    reject_more = False
    status = OK
    rhs_into(y, u, p, kk, rr, f0)
    while t < dt:
        if steps >= max_steps:
            status = MAX_STEPS
            break
        last = False
        if t + h >= dt * (1.0 - 1e-13):
            h = dt - t
            last = True
        jac_into(y, u, p, kk, rr, J)
        while True:
            ghinv = 1.0 / (h * _GAMMA1)
            for a in range(NX):
                for b in range(NX):
                    M[a, b] = -J[a, b]
                M[a, a] += ghinv
            finite = lu_factor(M, piv)
            err = 1e10
            if finite:
                for s in range(4):
                    if s == 0:
                        for i in range(NX):
                            fs[i] = f0[i]
                    elif _NEWF[s]:
                        for i in range(NX):
                            acc = y[i]
                            for m in range(s):
                                acc += _A[s - 1, m] * K[m, i]
                            ynew[i] = acc
                        rhs_into(ynew, u, p, kk, rr, fs)
                    for i in range(NX):
                        acc = fs[i]
                        for m in range(s):
                            acc += (_C[s - 1, m] / h) * K[m, i]
                        K[s, i] = acc
                    lu_solve(M, piv, K[s])
                err = 0.0
                for i in range(NX):
                    acc = y[i]
                    for s in range(4):
                        acc += _M[s] * K[s, i]
                    ynew[i] = acc
                    sc = atol + rtol * max(abs(y[i]), abs(acc))
                    e = K[3, i] / sc
                    err += e * e
                err = np.sqrt(err / NX)
                if not np.isfinite(err):
                    finite = False
                    err = 1e10
            # err == 0 exactly (a zero feed at the coolant temperature: nothing moves) is the
            # best possible step, not a division by zero
            if err > 0.0:
                fac = min(_FAC_MAX, max(_FAC_MIN, _FAC_SAFE / err ** (1.0 / _ELO)))
            else:
                fac = _FAC_MAX
            hnew = h * fac
            if err <= 1.0:
                rhs_into(ynew, u, p, kk, rr, fs)
                q += _hermite_square_integral(y[TI], f0[TI], ynew[TI], fs[TI], h, t_ref)
                for i in range(NX):
                    y[i] = ynew[i]
                    f0[i] = fs[i]
                t = dt if last else t + h
                if reject_last:
                    hnew = min(hnew, h)
                reject_last = False
                reject_more = False
                steps += 1
                h = hnew
                break
            rejected += 1
            if reject_more:
                hnew = h * _FAC_REJ
            reject_more = reject_last
            reject_last = True
            h = hnew
            last = False
            if h < hmin:
                status = STEP_TOO_SMALL if finite else NON_FINITE
                break
            if t + h >= dt * (1.0 - 1e-13):
                h = dt - t
                last = True
        if status != OK:
            break
    for i in range(NX):
        out[i] = y[i]
    out[NX] = q
    return status, steps, rejected, h


_parallel_ready = False


def prepare_parallel() -> None:
    """Call before the first parallel kernel: OpenMP threads that wait passively.

    libgomp's default lets a waiting thread spin on its core; on a busy machine the spinning
    thread takes the core from the one still working, and a batched step at 128 reactors ran
    10× slower with 2 threads than with 1 (BENCHMARKS.md, "Threads under load"). With
    ``OMP_WAIT_POLICY=PASSIVE`` it costs ~1×. libgomp reads the variable when numba first
    loads it (at the first parallel launch, or ``numba.set_num_threads``), so this must run
    before that: the envs and ``advance_batch`` call it, train.py and the leaderboard's workers
    before they set the thread count. A value the user set is kept, and so is a threading layer
    the user chose. It is not set on import, which would change every later OpenMP runtime of a
    process that merely imports alkyl_gym.
    """
    global _parallel_ready
    if not _parallel_ready:
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
        _parallel_ready = True


@nb.njit(parallel=True, cache=True, nogil=True)
def integrate_batch(X, U, P, dt, t_ref, rtol, atol, H, max_steps, OUT, STATUS, STEPS):
    """:func:`integrate` for N reactors in parallel; ``H`` (N,) is read and updated in place."""
    n = X.shape[0]
    for i in nb.prange(n):
        status, steps, _, h = integrate(
            X[i], U[i], P[i], dt, t_ref[i], rtol, atol, H[i], max_steps, OUT[i]
        )
        STATUS[i] = status
        STEPS[i] = steps
        H[i] = h


STATUS_NAMES = {
    OK: "ok",
    MAX_STEPS: "too many steps",
    STEP_TOO_SMALL: "step size underflow",
    NON_FINITE: "non-finite state",
}


@nb.njit(**_JIT)
def heat_generation(x, p, k, r):
    """η = β Σ r_j [K/s] at state ``x``; ``k`` and ``r`` (NR,) are scratch."""
    rates(x, p, k, r)
    return p[P_BETA] * r.sum()


@nb.njit(**_JIT)
def heat_generation_batch(X, P, out):
    """η = β Σ r_j [K/s] for each row of ``X`` (N, 21) with parameters ``P`` (N, N_PARAMS)."""
    k = np.empty(NR)
    r = np.empty(NR)
    for i in range(X.shape[0]):
        out[i] = heat_generation(X[i], P[i], k, r)
