"""The reduced internal model of the NMPC and its extended Kalman filter (offset-free estimation).

The 21-state model has one slow direction that matters for temperature control: the energy
balance. The ions and propylene live milliseconds (Jacobian eigenvalues up to 1e8 1/s), and
propylene is almost fully converted, so the heat generation follows the feed and barely the
temperature: on the nominal plant η changes by 1.9e-5 K/s per K (0.02 %/K), far below
θ + γ = 0.0108 1/s, and during a coolant step the full model's η stays within 1e-7 K/s of the
steady-state value at the current temperature. The internal model is therefore the energy
balance with the quasi-steady heat generation of the nominal plant plus an unknown offset::

    dT/dt = θ (T_in − T) + η_ss(T) + d − γ (T − u_j),      d: random walk (the disturbance)

``η_ss(T)`` is a quadratic fit of the nominal steady states over 265–305 K. ``d`` absorbs every
steady error of the model (feed, kinetics, enthalpy, fouling of γ, T_in), which is what makes
the loop offset-free. A declared refrigeration lag adds the jacket coolant ``u_j`` in the
env's own discrete form; a declared measurement delay of ``D`` samples adds ``D`` past
temperatures, so that ``y_k = T_{k−D}``.

:class:`ReducedModel` is the model (a CasADi function over one interval, RK4); :class:`EKF`
filters a batch of envs with it (rows of a numpy state array, no Python objects per env).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from alkyl_gym.physics.model import coolant_for_temperature, heat_generation
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import ReactorParams

#: Temperatures of the steady states the quasi-steady heat generation is fitted on [K].
FIT_TEMPERATURES = np.arange(265.0, 306.0, 5.0)
#: Centre of the polynomial fit [K]: the nominal setpoint, where the fit matters most.
T_FIT_CENTER = SETPOINT
#: RK4 substeps per control interval (the fastest slow mode is 1/(θ + γ) ≈ 92 s).
RK4_SUBSTEPS = 2


@lru_cache(maxsize=16)
def quasi_steady_fit(params: ReactorParams) -> tuple[float, float, float]:
    """``(c0, c1, c2)`` of ``η_ss(T) ≈ c0 + c1 (T − 283) + c2 (T − 283)²`` [K/s] under ``params``."""
    T, eta = [], []
    for Ti in FIT_TEMPERATURES:
        try:
            _, x = coolant_for_temperature(float(Ti), params)
        except RuntimeError:
            continue  # no steady state there (a starving plant): fit on the others
        T.append(Ti)
        eta.append(heat_generation(x, params))
    if len(T) < 3:
        raise ValueError("fewer than 3 steady states between 265 and 305 K: cannot fit η_ss(T)")
    c2, c1, c0 = np.polyfit(np.asarray(T) - T_FIT_CENTER, np.asarray(eta), 2)
    return float(c0), float(c1), float(c2)


@dataclass(frozen=True)
class ModelInputs:
    """The per-env numbers of the internal model (nominal unless a privileged caller knows better)."""

    theta: float  # [1/s]
    T_in: float  # [K]
    gamma: float  # [1/s]

    def vector(self) -> np.ndarray:
        return np.array([self.theta, self.T_in, self.gamma])


class ReducedModel:
    """The energy balance with quasi-steady heat generation, over one control interval.

    :attr:`step` is a CasADi function ``(T, d, u_j, u, q, lag) -> (T⁺, u_j⁺)`` with
    ``q = (θ, T_in, γ)`` and ``lag = (decay, mean)``: the env's discrete lag (``u_j⁺ = u +
    (u_j − u) decay``, the interval mean ``u + (u_j − u) mean`` held over the interval; both 0
    without lag, so the command acts at once), then RK4 over ``dt`` with ``d`` held.

    Args:
        params: the nominal model (η_ss is fitted on it; θ, T_in, γ are its defaults).
        dt: control interval [s].
    """

    def __init__(self, params: ReactorParams, dt: float) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"`dt` must be finite and > 0, got {dt!r}")
        self.params = params
        self.dt = float(dt)
        self.coeffs = quasi_steady_fit(params)
        self.nominal = ModelInputs(params.theta, params.T_in, params.gamma)
        T, d, uj, u = (ca.SX.sym(n) for n in ("T", "d", "uj", "u"))
        q = ca.SX.sym("q", 3)
        lag = ca.SX.sym("lag", 2)
        u_eff = u + (uj - u) * lag[1]
        uj_next = u + (uj - u) * lag[0]
        c0, c1, c2 = self.coeffs

        def f(Tv: ca.SX) -> ca.SX:
            s = Tv - T_FIT_CENTER
            return q[0] * (q[1] - Tv) + c0 + c1 * s + c2 * s * s + d - q[2] * (Tv - u_eff)

        h = self.dt / RK4_SUBSTEPS
        Tn = T
        for _ in range(RK4_SUBSTEPS):
            k1 = f(Tn)
            k2 = f(Tn + 0.5 * h * k1)
            k3 = f(Tn + 0.5 * h * k2)
            k4 = f(Tn + h * k3)
            Tn = Tn + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.step = ca.Function(
            "reduced_step",
            [T, d, uj, u, q, lag],
            [Tn, uj_next],
            ["T", "d", "uj", "u", "q", "lag"],
            ["T_next", "uj_next"],
        )
        x = ca.vertcat(T, d, uj)
        x_next = ca.vertcat(Tn, d, uj_next)
        self.transition = ca.Function(
            "reduced_transition", [x, u, q, lag], [x_next, ca.jacobian(x_next, x)]
        )

    def eta_ss(self, T: np.ndarray | float) -> np.ndarray:
        """The quasi-steady heat generation of the nominal plant at ``T`` [K/s]."""
        c0, c1, c2 = self.coeffs
        s = np.asarray(T, dtype=np.float64) - T_FIT_CENTER
        return c0 + c1 * s + c2 * s * s


def lag_coefficients(lag_tau: float, dt: float) -> tuple[float, float]:
    """``(decay, mean)`` of the env's discrete first-order lag (both 0 without lag)."""
    if lag_tau <= 0:
        return 0.0, 0.0
    decay = math.exp(-dt / lag_tau)
    return decay, lag_tau / dt * (1.0 - decay)


class EKF:
    """Extended Kalman filter on :class:`ReducedModel` for a batch of envs.

    Augmented state ``z = (T, d, u_j, T_{k−1}, …, T_{k−D})`` (``n_z = 3 + D``); the measurement
    is ``y_k = T_{k−D}`` (``T`` itself without delay). Process noise: ``q_T`` [K] on T and
    ``q_d`` [K/s] on the random walk of ``d`` per interval; measurement noise ``r`` [K].
    Each row of a state array holds ``z`` then ``P`` (row-major): :meth:`init` and
    :meth:`update` work on such rows in place.

    Args:
        model: the internal model.
        delay: the measurement delay the filter assumes [samples].
        lag: ``(decay, mean)`` of the jacket lag it assumes.
        q_T, q_d, r: standard deviations (see above), > 0.
        sigma_d0: initial standard deviation of ``d`` [K/s].
    """

    def __init__(
        self,
        model: ReducedModel,
        delay: int = 0,
        lag: tuple[float, float] = (0.0, 0.0),
        q_T: float = 0.01,
        q_d: float = 1e-4,
        r: float = 0.1,
        sigma_d0: float = 5e-3,
    ) -> None:
        for name, v in (("q_T", q_T), ("q_d", q_d), ("r", r), ("sigma_d0", sigma_d0)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"`{name}` must be finite and > 0, got {v!r}")
        if int(delay) != delay or delay < 0:
            raise ValueError(f"`delay` must be a non-negative integer, got {delay!r}")
        self.model = model
        self.delay = int(delay)
        self.lag = (float(lag[0]), float(lag[1]))
        self.n_z = 3 + self.delay
        self.width = self.n_z + self.n_z**2
        self.Q = np.zeros((self.n_z, self.n_z))
        self.Q[0, 0], self.Q[1, 1] = q_T**2, q_d**2
        self.Q[2, 2] = 1e-12  # the jacket state is known from the commands
        self.R = float(r) ** 2
        self.sigma_d0 = float(sigma_d0)
        self.H = np.zeros(self.n_z)
        self.H[3 + self.delay - 1 if self.delay else 0] = 1.0
        #: the transition mapped over n columns, per batch size n (built on first use)
        self._maps: dict[int, ca.Function] = {}

    def init(self, row: np.ndarray, y: float, u: float, d0: float = 0.0) -> None:
        """Start a filter at ``T = y`` (the plant is at rest before t = 0), ``d = d0``, ``u_j = u``."""
        z = np.empty(self.n_z)
        z[0], z[1], z[2] = y, d0, u
        z[3:] = y
        P = np.diag([self.R + 0.01, self.sigma_d0**2, 1e-12, *([self.R + 0.01] * self.delay)])
        row[: self.n_z] = z
        row[self.n_z : self.width] = P.ravel()

    def predict(self, row: np.ndarray, u: float, q: np.ndarray) -> None:
        """Propagate ``row`` over one interval with the command ``u`` applied."""
        nz = self.n_z
        z = row[:nz]
        P = row[nz : self.width].reshape(nz, nz)
        xn, A3 = self.model.transition(z[:3], u, q, self.lag)
        F = np.eye(nz)
        F[:3, :3] = np.asarray(A3)
        zn = np.empty(nz)
        zn[:3] = np.asarray(xn).ravel()
        if self.delay:
            # the delay line shifts: T_{k-1} <- T_k, …
            F[3:, :] = 0.0
            F[3, 0] = 1.0
            for j in range(1, self.delay):
                F[3 + j, 3 + j - 1] = 1.0
            zn[3] = z[0]
            zn[4:] = z[3 : nz - 1]
        Pn = F @ P @ F.T + self.Q
        row[:nz] = zn
        row[nz : self.width] = Pn.ravel()

    def _transition_map(self, n: int) -> ca.Function:
        """The model's transition evaluated on ``n`` columns at once (one CasADi call)."""
        if n not in self._maps:
            self._maps[n] = self.model.transition.map(n)
        return self._maps[n]

    def predict_batch(self, rows: np.ndarray, u: np.ndarray, q: np.ndarray) -> None:
        """:meth:`predict` on every row of ``rows`` (N, width) at once, in place: the same
        arithmetic, one CasADi call for the N transitions and batched matrix products.

        Args:
            rows: the filters' states, one row per env.
            u: (N,) the commands applied over the interval.
            q: (3,) or (N, 3) the model inputs (θ, T_in, γ).
        """
        n, nz = rows.shape[0], self.n_z
        if n == 0:
            return
        z = rows[:, :nz]
        P = rows[:, nz : self.width].reshape(n, nz, nz)
        qm = np.broadcast_to(np.asarray(q, dtype=np.float64), (n, 3)).T
        lag = np.broadcast_to(np.asarray(self.lag, dtype=np.float64), (n, 2)).T
        xn, A = self._transition_map(n)(
            z[:, :3].T, np.asarray(u, dtype=np.float64)[None, :], qm, lag
        )
        F = np.broadcast_to(np.eye(nz), (n, nz, nz)).copy()
        # the map stacks the (3, 3) Jacobians side by side: (3, 3 n)
        F[:, :3, :3] = np.asarray(A).reshape(3, n, 3).transpose(1, 0, 2)
        zn = np.empty((n, nz))
        zn[:, :3] = np.asarray(xn).T
        if self.delay:
            F[:, 3:, :] = 0.0
            F[:, 3, 0] = 1.0
            for j in range(1, self.delay):
                F[:, 3 + j, 3 + j - 1] = 1.0
            zn[:, 3] = z[:, 0]
            zn[:, 4:] = z[:, 3 : nz - 1]
        Pn = F @ P @ F.transpose(0, 2, 1) + self.Q
        rows[:, :nz] = zn
        rows[:, nz : self.width] = Pn.reshape(n, nz * nz)

    def correct_batch(self, rows: np.ndarray, y: np.ndarray) -> None:
        """:meth:`correct` on every row of ``rows`` (N, width) with ``y`` (N,), in place."""
        n, nz = rows.shape[0], self.n_z
        z = rows[:, :nz]
        P = rows[:, nz : self.width].reshape(n, nz, nz)
        PH = P @ self.H
        S = PH @ self.H + self.R
        K = PH / S[:, None]
        innov = np.asarray(y, dtype=np.float64) - z @ self.H
        z = z + K * innov[:, None]
        P = P - K[:, :, None] * PH[:, None, :]
        P = 0.5 * (P + P.transpose(0, 2, 1))
        rows[:, :nz] = z
        rows[:, nz : self.width] = P.reshape(n, nz * nz)

    def correct(self, row: np.ndarray, y: float) -> None:
        """Measurement update of ``row`` with ``y`` [K]."""
        nz = self.n_z
        z = row[:nz]
        P = row[nz : self.width].reshape(nz, nz)
        PH = P @ self.H
        S = float(self.H @ PH) + self.R
        K = PH / S
        innov = y - float(self.H @ z)
        z = z + K * innov
        P = P - np.outer(K, PH)
        P = 0.5 * (P + P.T)
        row[:nz] = z
        row[nz : self.width] = P.ravel()
