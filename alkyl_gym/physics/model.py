"""The alkylation CSTR of docs/model.md: right-hand side, analytic Jacobian, steady states.

All functions take a state ``x`` of shape (21,) (20 concentrations [mol/m³], then T [K]), a
coolant temperature ``u`` [K] and a :class:`~alkyl_gym.physics.params.ReactorParams`. The heavy lifting
is done by the compiled kernels in :mod:`alkyl_gym.physics.kernels`.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from functools import lru_cache
from typing import Any

import numpy as np

from alkyl_gym.physics import kernels as _k
from alkyl_gym.physics.kinetics import N_STATES, T_INDEX
from alkyl_gym.physics.params import DEFAULT_PARAMS, ReactorParams


class SteadyStateError(RuntimeError):
    """No steady state could be found (Newton and the time-integration fallback both failed)."""


def _state(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (N_STATES,):
        raise ValueError(f"state must have shape ({N_STATES},), got {x.shape}")
    return x


def _coolant(u: float) -> float:
    u = float(u)
    if not np.isfinite(u):
        raise ValueError(f"coolant temperature must be finite, got {u!r}")
    return u


def rhs(t: float, x: np.ndarray, u: float, params: ReactorParams = DEFAULT_PARAMS) -> np.ndarray:
    """dx/dt (21,) of Eqs. 2, 3.a, 3.b.

    Args:
        t: time [s]; unused (the model is autonomous), kept for ``solve_ivp``.
        x: the state (21,): the 20 concentrations [mol/m³], then the reactor temperature T [K].
        u: the coolant temperature delivered to the jacket [K].
        params: the plant's physical parameters.
    """
    return _k.rhs_kernel(_state(x), _coolant(u), params.packed)


def jacobian(
    t: float, x: np.ndarray, u: float, params: ReactorParams = DEFAULT_PARAMS
) -> np.ndarray:
    """The analytic Jacobian d(rhs)/dx (21, 21), mass-transfer law included.

    Args:
        t: time [s]; unused, as for :func:`rhs`.
        x: the state (21,): the 20 concentrations [mol/m³], then T [K].
        u: the coolant temperature [K].
        params: the plant's physical parameters.
    """
    return _k.jac_kernel(_state(x), _coolant(u), params.packed)


def reaction_rates(x: np.ndarray, params: ReactorParams = DEFAULT_PARAMS) -> np.ndarray:
    """The 17 reaction rates r_j [mol/(m³ s)] in Table A.1's order."""
    return _k.rates_kernel(_state(x), params.packed)


def heat_generation(x: np.ndarray, params: ReactorParams = DEFAULT_PARAMS) -> float:
    """η = β Σ_j r_j [K/s], the heat generation that the paper's observer estimates."""
    k = np.empty(_k.NR)
    r = np.empty(_k.NR)
    return float(_k.heat_generation(_state(x), params.packed, k, r))


def isobutane_feed(x: np.ndarray, params: ReactorParams = DEFAULT_PARAMS) -> float:
    """Eq. 2: the mass-transfer-limited isobutane feed x1_in[iC4] = Kd x_h / (1 + z Ha / kLaV) [mol/m³]."""
    x = _state(x)
    k = np.empty(_k.NR)
    _k.rate_constants(x[T_INDEX], params.packed, k)
    feed, _ = _k.isobutane_feed(x, params.packed, k)
    return float(feed)


def _newton(
    residual, jac, z0: np.ndarray, *, max_iter: int = 40, rtol: float = 1e-11
) -> np.ndarray | None:
    """Damped Newton; converged when every step is below ``rtol`` of its variable (ions included)."""
    z = z0.copy()
    f = residual(z)
    fn = np.linalg.norm(f)
    for _ in range(max_iter):
        try:
            dz = np.linalg.solve(jac(z), -f)
        except np.linalg.LinAlgError:
            return None
        lam = 1.0
        while lam > 1e-6:
            zt = z + lam * dz
            if np.all(np.isfinite(zt)):
                ft = residual(zt)
                ftn = np.linalg.norm(ft)
                if np.isfinite(ftn) and (ftn < fn or lam < 1e-3):
                    break
            lam *= 0.5
        else:
            return None
        z, f, fn = zt, ft, ftn
        if np.all(np.abs(lam * dz) <= rtol * np.abs(z) + 1e-30):
            return z
    return None


def _integrate_to_steady(
    x0: np.ndarray, u: float, params: ReactorParams, residence_times: float = 100.0
) -> np.ndarray:
    """The robust fallback: march (L-stable Rodas3, large steps) for many residence times."""
    out = np.empty(N_STATES + 1)
    horizon = residence_times / params.theta
    status, *_ = _k.integrate(x0, u, params.packed, horizon, 0.0, 1e-8, 1e-14, 1.0, 10**6, out)
    if status != _k.OK:
        raise SteadyStateError(
            f"time integration to the steady state failed ({_k.STATUS_NAMES[status]}) at u={u!r} K"
        )
    return out[:N_STATES].copy()


class _Results:
    """A bounded cache of steady-state results keyed by a number and a 16-byte digest of the
    packed parameters, not by the ``ReactorParams`` object.

    ``lru_cache(maxsize=4096)`` keyed by the parameters kept every episode's ``ReactorParams``
    (its tuples and packed vector, about 3 KB): a single env grew 12 MB over 1 M steps of
    random episodes. An entry here is about 0.6 KB, and :data:`CACHE_SIZE` of them hold a
    leaderboard family's episodes (the runner takes the jobs of a family one after another),
    so that every policy after the first finds its episodes' starting states solved.
    """

    def __init__(self, maxsize: int) -> None:
        self.maxsize = maxsize
        self._d: OrderedDict[tuple[float, bytes], Any] = OrderedDict()

    @staticmethod
    def key(x: float, params: ReactorParams) -> tuple[float, bytes]:
        return (x, hashlib.blake2b(params.packed.tobytes(), digest_size=16).digest())

    def get(self, key: tuple[float, bytes]) -> Any:
        value = self._d.get(key)
        if value is not None:
            self._d.move_to_end(key)
        return value

    def put(self, key: tuple[float, bytes], value: Any) -> None:
        self._d[key] = value
        if len(self._d) > self.maxsize:
            self._d.popitem(last=False)

    def solve(self, x: float, params: ReactorParams, solver: Any) -> Any:
        """The cached ``solver(x, params)``, computed and kept on a miss."""
        key = self.key(x, params)
        hit = self.get(key)
        if hit is None:
            hit = solver(x, params)
            self.put(key, hit)
        return hit

    def __len__(self) -> int:
        return len(self._d)


#: Cached steady states per cache (each entry ~0.6 KB: the two caches stay under 1.5 MB).
CACHE_SIZE = 1024
_STEADY = _Results(CACHE_SIZE)
_COOLANT = _Results(CACHE_SIZE)


def _steady_state_cached(u: float, params: ReactorParams) -> np.ndarray:
    return _STEADY.solve(u, params, _solve_steady_state)


def _solve_steady_state(u: float, params: ReactorParams) -> np.ndarray:
    guess = _default_guess(params)
    res = lambda z: _k.rhs_kernel(z, u, params.packed)  # noqa: E731
    jac = lambda z: _k.jac_kernel(z, u, params.packed)  # noqa: E731
    x = _newton(res, jac, guess)
    if x is None or not _is_physical(x):
        marched = _integrate_to_steady(guess, u, params)
        x = _newton(res, jac, marched)
        if x is None or not _is_physical(x):
            # near a fold the approach is slow and Newton ill-conditioned: march much longer
            marched = _integrate_to_steady(marched, u, params, residence_times=2000.0)
            x = _newton(res, jac, marched)
            if x is None or not _is_physical(x):
                x = marched
            if not _is_physical(x) or abs(res(x)[T_INDEX]) > 1e-8:
                raise SteadyStateError(f"no physical steady state found at u={u!r} K")
    x.flags.writeable = False
    return x


def _is_physical(x: np.ndarray) -> bool:
    return bool(np.all(x[:T_INDEX] >= -1e-12 * np.abs(x[:T_INDEX]).max()) and x[T_INDEX] > 0)


@lru_cache(maxsize=64)
def _default_guess(params: ReactorParams) -> np.ndarray:
    """A starting point for Newton: the reactor after 100 residence times at the nominal coolant."""
    x0 = np.zeros(N_STATES)
    x0[0] = params.Kd * params.x_h
    x0[T_INDEX] = params.T_in
    return _integrate_to_steady(x0, NOMINAL_COOLANT, params)


NOMINAL_COOLANT = 273.7  # [K] near the coolant that holds 283 K at the defaults (docs/model.md)


def steady_state(u: float, params: ReactorParams = DEFAULT_PARAMS) -> np.ndarray:
    """The steady state (21,) of the reactor with the coolant held at ``u`` [K].

    Newton on the analytic Jacobian from a cached start; if that fails, a long L-stable time
    integration brings the reactor close and Newton polishes. Results are cached per (u, params).
    Raises :class:`SteadyStateError` if neither finds a physical (non-negative) state.
    """
    return _steady_state_cached(_coolant(u), params).copy()


def coolant_for_temperature(
    T: float, params: ReactorParams = DEFAULT_PARAMS
) -> tuple[float, np.ndarray]:
    """The inverse problem: the coolant ``u`` [K] that holds the reactor at ``T`` [K], and that state.

    Newton on (20 concentrations, u) with T fixed; at the steady state
    ``u = T - (θ (T_in - T) + η) / γ``.
    """
    T = float(T)
    if not np.isfinite(T) or T <= 0:
        raise ValueError(f"temperature must be finite and positive, got {T!r}")
    u, x = _coolant_cached(T, params)
    return u, x.copy()


def _solve_coolant(
    T: float, params: ReactorParams, guess: np.ndarray
) -> tuple[float, np.ndarray] | None:
    """Newton on (20 concentrations, u) at fixed T from ``guess`` (a state); None if it fails."""
    p = params.packed

    def split(z: np.ndarray) -> tuple[np.ndarray, float]:
        x = z.copy()
        u = z[T_INDEX]
        x[T_INDEX] = T
        return x, u

    def res(z: np.ndarray) -> np.ndarray:
        x, u = split(z)
        return _k.rhs_kernel(x, u, p)

    def jac(z: np.ndarray) -> np.ndarray:
        x, u = split(z)
        J = _k.jac_kernel(x, u, p)
        J[:, T_INDEX] = 0.0
        J[T_INDEX, T_INDEX] = params.gamma  # d(dT/dt)/du
        return J

    x0 = guess.copy()
    x0[T_INDEX] = T
    eta0 = params.beta * _k.rates_kernel(x0, p).sum()
    z0 = x0.copy()
    z0[T_INDEX] = T - (params.theta * (params.T_in - T) + eta0) / params.gamma
    z = _newton(res, jac, z0)
    if z is None or not _is_physical(split(z)[0]):
        return None
    x, u = split(z)
    return float(u), x


_GRID = np.arange(260.0, 311.0, 2.0)  # [K] temperatures of the cached nominal guesses


@lru_cache(maxsize=1)
def _nominal_grid() -> np.ndarray:
    """Nominal steady states on ``_GRID``: close starting points make Newton take 2–4 iterations."""
    states = []
    guess = _default_guess(DEFAULT_PARAMS)
    for T in _GRID:
        sol = _solve_coolant(float(T), DEFAULT_PARAMS, guess)
        states.append(sol[1] if sol is not None else guess)
    return np.array(states)


def _isothermal_state(T: float, params: ReactorParams, guess: np.ndarray) -> np.ndarray:
    """Species at steady state with the reactor held at T: march with a jacket so strong (γ = 1e6)
    that T stays within ~1e-7 K of the coolant. Robust where Newton is not (near the starvation
    fold the species subsystem is strongly nonlinear); Newton then polishes the result."""
    iso = params.replace(gamma=1.0e6)
    x0 = guess.copy()
    x0[T_INDEX] = T
    out = np.empty(N_STATES + 1)
    horizon = 200.0 / params.theta
    status, *_ = _k.integrate(x0, T, iso.packed, horizon, 0.0, 1e-8, 1e-14, 1.0, 10**6, out)
    if status != _k.OK:
        raise SteadyStateError(
            f"isothermal integration at T={T!r} K failed ({_k.STATUS_NAMES[status]})"
        )
    x = out[:N_STATES].copy()
    x[T_INDEX] = T
    return x


def _coolant_cached(T: float, params: ReactorParams) -> tuple[float, np.ndarray]:
    return _COOLANT.solve(T, params, _solve_coolant_for)


def _solve_coolant_for(T: float, params: ReactorParams) -> tuple[float, np.ndarray]:
    # Newton from the nearest nominal state first: cheap, and it converges for most of the
    # scenarios' parameter ranges; then from an isothermal march, which always gets close.
    near = _nominal_grid()[int(np.argmin(np.abs(_GRID - T)))]
    sol = _solve_coolant(T, params, near)
    if sol is None:
        # march from this plant's own operating state (the converting branch where the species
        # subsystem is bistable, as it is near the kLaV starvation fold)
        x_iso = _isothermal_state(T, params, _default_guess(params))
        sol = _solve_coolant(T, params, x_iso)
        if sol is None:
            # Newton cannot polish (ill-conditioned near a fold): the march is the answer,
            # to its own tolerance, with the coolant from the energy balance
            eta = params.beta * _k.rates_kernel(x_iso, params.packed).sum()
            sol = (T - (params.theta * (params.T_in - T) + eta) / params.gamma, x_iso)
    u, x = sol
    if not _is_physical(x):
        raise SteadyStateError(f"no physical steady state holds T={T!r} K")
    x.flags.writeable = False
    return float(u), x
