"""Classical baselines as SB3-style policies: their common base, the paper's observer-PI, the
exact linearising controller and a constant coolant.

Every controller has Stable-Baselines3's ``predict(obs, state=None, episode_start=None,
deterministic=True) -> (action, state)``: it reads only the observation (decoded with
:func:`alkyl_gym.env.decode_observation`), keeps its memory in ``state`` (one row per env, so a
batch of observations from a vector env is handled at once) and returns the action in the env's
units (:meth:`EnvConfig.coolant_to_action`). Requests beyond the coolant bounds are returned as
they are: the env saturates them, and the observation's ``last_coolant`` reports what was applied.

The SIMC-tuned PI and the step test that tunes it are :mod:`baselines.pi_simc`.

Timing (all controllers): at step ``k`` the observation holds ``y_k`` (the sample at ``t_k``) and
the coolant applied over ``[t_{k-1}, t_k]``; the action chosen is applied over ``[t_k, t_{k+1}]``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import scipy.linalg

from alkyl_gym.env import EnvConfig, decode_observation
from alkyl_gym.physics import kernels as _k
from alkyl_gym.physics.kinetics import T_INDEX
from alkyl_gym.physics.model import coolant_for_temperature, heat_generation
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import DEFAULT_PARAMS, ReactorParams


def resolve_env(
    env: Any, config: EnvConfig | None, params: ReactorParams | None
) -> tuple[EnvConfig, ReactorParams]:
    """The env's config and nominal model (a wrapper, a single or a vector env), or the defaults."""
    if env is not None:
        base = getattr(env, "unwrapped", env)
        config = config or getattr(base, "config", None)
        params = params or getattr(base, "nominal_params", None)
    return config or EnvConfig(), params or DEFAULT_PARAMS


def nominal_heat_generation(params: ReactorParams = DEFAULT_PARAMS, T: float = SETPOINT) -> float:
    """η [K/s] at the steady state that holds ``T`` under ``params`` (a fair initial estimate)."""
    _, x = coolant_for_temperature(T, params)
    return float(heat_generation(x, params))


class BaselinePolicy:
    """Shared plumbing: batching, per-env state rows, ``episode_start`` resets.

    Subclasses define ``n_state`` (columns of the state array), :meth:`_init_rows` (fill the
    state of the envs that start an episode, from their first observation) and :meth:`_act`
    (the coolant request [K] from the decoded observation and the state, updated in place).
    """

    n_state: int = 0
    uses_info: bool = False
    #: time constant of the first-order measurement filter [s]; 0: none (set by subclasses)
    filter_tau: float = 0.0

    def __init__(self, env: Any = None, config: EnvConfig | None = None, params: Any = None):
        self.config, self.params = resolve_env(env, config, params)
        self.dt = float(self.config.dt)

    def _set_filter(self, filter_tau: float) -> None:
        """A first-order filter on the measurement, ``y_f += (1 − e^{−dt/τ}) (y − y_f)``, kept in
        one extra state column; the controller then reads ``y_f`` as its measurement."""
        if not (math.isfinite(filter_tau) and filter_tau >= 0):
            raise ValueError(f"`filter_tau` must be finite and >= 0 [s], got {filter_tau!r}")
        self.filter_tau = float(filter_tau)

    @property
    def _width(self) -> int:
        return self.n_state + (1 if self.filter_tau > 0 else 0)

    def _filtered(self, state: np.ndarray, view: Any, fresh: np.ndarray) -> Any:
        col = self._width - 1
        y = view.measurement
        alpha = 1.0 - math.exp(-self.dt / self.filter_tau)
        yf = np.where(fresh, y, state[:, col] + alpha * (y - state[:, col]))
        state[:, col] = yf
        return dataclasses.replace(view, measurement=yf.copy())

    # --- to be defined by subclasses ------------------------------------------------------
    def _init_rows(self, state: np.ndarray, rows: np.ndarray, view: Any, info: Any) -> None:
        pass

    def _act(self, state: np.ndarray, view: Any, fresh: np.ndarray, info: Any) -> np.ndarray:
        raise NotImplementedError

    # --- SB3 interface --------------------------------------------------------------------
    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
        info: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The action for each observation, and the updated state.

        Args:
            observation: (obs_size,) or (N, obs_size).
            state: (N, n_state) from the previous call (one more column with a measurement
                filter), or ``None`` (every env starts).
            episode_start: (N,) booleans: rows whose episode starts with this observation.
            deterministic: ignored (the controllers are deterministic).
            info: the vector env's info (only read by controllers with ``uses_info``).

        Returns:
            ``(action, state)``: action (N, 1) float32 (or (1,) for one unbatched observation)
            and the new (N, n_state) state; the caller's state is not modified.
        """
        obs = np.asarray(observation)
        single = obs.ndim == 1
        view = decode_observation(obs, self.config)
        n = view.measurement.shape[0]
        width = self._width
        if state is None or np.shape(state) != (n, width):
            state = np.zeros((n, width))
            fresh = np.ones(n, dtype=bool)
        else:
            state = np.array(state, dtype=np.float64)
            if episode_start is None:
                fresh = np.zeros(n, dtype=bool)
            else:
                fresh = np.asarray(episode_start, dtype=bool).reshape(n).copy()
        if self.filter_tau > 0:
            view = self._filtered(state, view, fresh)
        if fresh.any():
            self._init_rows(state, np.nonzero(fresh)[0], view, info)
        u = self._act(state, view, fresh, info)
        action = self.config.coolant_to_action(u)
        return (action[0] if single else action), state

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in self.describe().items())
        return f"{type(self).__name__}({fields})"

    #: the scenario family whose train split tuned this instance (``observer_pi@family``)
    tuned_for: str | None = None

    def _settings(self) -> dict[str, Any]:
        return {}

    def describe(self) -> dict[str, Any]:
        """The controller's settings (JSON-serialisable), and the family they were tuned for."""
        d = self._settings()
        if self.tuned_for is not None:
            d["tuned_for"] = self.tuned_for
        return d


class ObserverPI(BaselinePolicy):
    """The paper's heat-compensation controller: observer (Eqs. 6.a–b) and feedback (Eq. 7).

    Observer, driven by the measurement ``y`` and the coolant ``u`` actually applied::

        dx̂2/dt = θ (T_in − y) + η̂ − γ (y − u) + g1 (y − x̂2)
        dη̂/dt  = g2 (y − x̂2)
        u_k    = (γ y_k − η̂_k − θ T_in + θ y_k + Kc (y_k − T_ref)) / γ

    with ``g1 = 2 L, g2 = L²`` (``L`` the observer's double pole), or, with ``r`` given, the
    paper's rule ``g1 = −2 r Kc, g2 = (r Kc)²``. θ, γ and T_in are the nominal model's.

    Discretisation: the observer is a linear 2-state system ``ż = A z + b(y, u)``; over each
    interval ``[t_{k-1}, t_k]`` the measurement and the coolant are held at their sample-and-hold
    values ``(y_{k-1}, u_{k-1})`` and the observer is integrated *exactly* with the precomputed
    ``Φ = e^{A dt}``, ``Γ = ∫_0^dt e^{A s} ds``. At step ``k`` the controller first propagates
    the estimate to ``t_k`` with ``y_{k-1}`` (kept in the state) and ``u_{k-1}`` (the
    observation's ``last_coolant``, after saturation: that is the anti-windup), then computes
    ``u_k`` from ``y_k`` and ``η̂(t_k)``. As dt → 0 this is the continuous-time loop (a
    first-order hold error, O(dt)). At the first step of an episode ``x̂2 = y_0`` and
    ``η̂ = eta_hat0``.

    State (N, 4) per env: columns ``X2_HAT`` (x̂2 at t_k [K]), ``ETA_HAT`` (η̂ at t_k [K/s]),
    ``Y_HELD`` (y_k, held over the coming interval [K]) and ``U_REQUEST`` (the coolant requested
    at t_k [K], before saturation). ``state[:, :2]`` is (x̂2, η̂); :meth:`eta_hat` reads η̂.

    Args:
        env: the env (or vector env) it controls: its config (dt, bounds, action units) and its
            ``nominal_params`` (the model the controller may know).
        Kc: regulation rate [1/s], < 0.
        L: observer double pole [1/s], > 0 (ignored when ``r`` is given).
        r: estimation/regulation ratio of the paper's rule (``L = r |Kc|``).
        eta_hat0: initial heat-generation estimate [K/s], or ``"nominal"`` for η at the nominal
            steady state at 283 K.
        config, params: instead of (or overriding) the env's.
        anti_windup: feed the applied coolant to the observer (the paper's design). ``False``
            feeds the requested coolant instead: a deliberately naive variant that winds up.
        filter_tau: first-order measurement filter [s] (0: none): the observer and the
            feedback read the filtered measurement.
    """

    n_state = 4
    X2_HAT, ETA_HAT, Y_HELD, U_REQUEST = 0, 1, 2, 3

    def __init__(
        self,
        env: Any = None,
        Kc: float = -0.02,
        L: float = 0.5,
        r: float | None = None,
        eta_hat0: float | str = 0.0,
        config: EnvConfig | None = None,
        params: ReactorParams | None = None,
        anti_windup: bool = True,
        filter_tau: float = 0.0,
    ) -> None:
        super().__init__(env, config, params)
        self._set_filter(filter_tau)
        if not (math.isfinite(Kc) and Kc < 0):
            raise ValueError(f"`Kc` must be finite and < 0 (a regulation rate), got {Kc!r}")
        if r is not None:
            if not (math.isfinite(r) and r > 0):
                raise ValueError(f"`r` must be finite and > 0, got {r!r}")
            g1, g2 = -2.0 * r * Kc, (r * Kc) ** 2
            L = r * abs(Kc)
        else:
            if not (math.isfinite(L) and L > 0):
                raise ValueError(f"`L` must be finite and > 0, got {L!r}")
            g1, g2 = 2.0 * L, L**2
        if isinstance(eta_hat0, str):
            if eta_hat0 != "nominal":
                raise ValueError(f"`eta_hat0` must be a number or 'nominal', got {eta_hat0!r}")
            self.eta_hat0_spec: float | str = "nominal"
            eta_hat0 = nominal_heat_generation(self.params)
        else:
            self.eta_hat0_spec = float(eta_hat0)
        if not math.isfinite(eta_hat0):
            raise ValueError(f"`eta_hat0` must be finite, got {eta_hat0!r}")
        self.Kc, self.L, self.r = float(Kc), float(L), r
        self.g1, self.g2 = float(g1), float(g2)
        self.eta_hat0 = float(eta_hat0)
        self.anti_windup = bool(anti_windup)
        p = self.params
        self.theta, self.gamma, self.T_in = p.theta, p.gamma, p.T_in
        self.A = np.array([[-self.g1, 1.0], [-self.g2, 0.0]])
        self.Phi, self.Gamma = self.discretize(self.A, self.dt)
        # b(y, u) = b0 + by y + bu u
        self._b0 = np.array([self.theta * self.T_in, 0.0])
        self._by = np.array([-self.theta - self.gamma + self.g1, self.g2])
        self._bu = np.array([self.gamma, 0.0])

    @staticmethod
    def discretize(A: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold discretisation: ``(e^{A dt}, ∫_0^dt e^{A s} ds)``."""
        n = A.shape[0]
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n] = A
        M[:n, n:] = np.eye(n)
        E = scipy.linalg.expm(M * dt)
        return E[:n, :n], E[:n, n:]

    @classmethod
    def eta_hat(cls, state: np.ndarray) -> np.ndarray:
        """η̂ [K/s] for each env from a returned state."""
        return np.asarray(state)[:, cls.ETA_HAT]

    @classmethod
    def x2_hat(cls, state: np.ndarray) -> np.ndarray:
        """x̂2 [K] for each env from a returned state."""
        return np.asarray(state)[:, cls.X2_HAT]

    def control_law(self, y: np.ndarray, eta_hat: np.ndarray, T_ref: np.ndarray) -> np.ndarray:
        """Eq. 7: the coolant [K] from the measurement, the estimate and the setpoint."""
        g, th = self.gamma, self.theta
        return (g * y - eta_hat - th * self.T_in + th * y + self.Kc * (y - T_ref)) / g

    def _init_rows(self, state: np.ndarray, rows: np.ndarray, view: Any, info: Any) -> None:
        state[rows, self.X2_HAT] = view.measurement[rows]
        state[rows, self.ETA_HAT] = self.eta_hat0

    def _act(self, state: np.ndarray, view: Any, fresh: np.ndarray, info: Any) -> np.ndarray:
        run = ~fresh
        if run.any():
            u_held = view.last_coolant if self.anti_windup else state[:, self.U_REQUEST]
            y_held = state[:, self.Y_HELD]
            b = self._b0[None, :] + y_held[:, None] * self._by + u_held[:, None] * self._bu
            z = state[:, :2] @ self.Phi.T + b @ self.Gamma.T
            state[run, :2] = z[run]
        y = view.measurement
        u = self.control_law(y, state[:, self.ETA_HAT], view.setpoint)
        state[:, self.Y_HELD] = y
        state[:, self.U_REQUEST] = u
        return u

    def _settings(self) -> dict[str, Any]:
        d: dict[str, Any] = {"Kc": self.Kc, "L": self.L, "eta_hat0": self.eta_hat0_spec}
        if self.r is not None:
            d["r"] = self.r
        if not self.anti_windup:
            d["anti_windup"] = False
        if self.filter_tau > 0:
            d["filter_tau"] = self.filter_tau
        return d


class LinearizingController(BaselinePolicy):
    """The exact linearising feedback (Eq. 4 with the gradient term) on the TRUE state.

    ``u = (γ T − η(x) − θ T_in + θ T + Kc (T − T_ref)) / γ`` with ``x = info["state"]`` (the
    plant's true 21-state) and η, θ, γ, T_in from the *nominal* model. With the nominal plant
    the loop is exactly ``d(T − T_ref)/dt = Kc (T − T_ref)`` (up to the sample-and-hold); model
    errors (uncertain kinetics, feed) break it, and it has no integral action. Privileged: it
    reads ``info`` (``uses_info = True``), which only :func:`alkyl_gym.evaluation.rollout` and
    callers that pass ``info=`` provide.
    """

    n_state = 1
    uses_info = True

    def __init__(
        self,
        env: Any = None,
        Kc: float = -0.02,
        config: EnvConfig | None = None,
        params: ReactorParams | None = None,
    ) -> None:
        super().__init__(env, config, params)
        if not (math.isfinite(Kc) and Kc < 0):
            raise ValueError(f"`Kc` must be finite and < 0, got {Kc!r}")
        self.Kc = float(Kc)

    def _act(self, state: np.ndarray, view: Any, fresh: np.ndarray, info: Any) -> np.ndarray:
        if info is None or "state" not in info:
            raise ValueError("LinearizingController needs `info` with the true 'state' (N, 21)")
        x = np.atleast_2d(np.asarray(info["state"], dtype=np.float64))
        n = x.shape[0]
        p = np.ascontiguousarray(np.broadcast_to(self.params.packed, (n, self.params.packed.size)))
        eta = np.empty(n)
        _k.heat_generation_batch(np.ascontiguousarray(x), p, eta)
        T = x[:, T_INDEX]
        g, th = self.params.gamma, self.params.theta
        return (g * T - eta - th * self.params.T_in + th * T + self.Kc * (T - view.setpoint)) / g

    def _settings(self) -> dict[str, Any]:
        return {"Kc": self.Kc}


class ConstantCoolant(BaselinePolicy):
    """A fixed coolant: ``u`` [K], or by default the one that holds the setpoint under the nominal
    model (:func:`~alkyl_gym.physics.model.coolant_for_temperature`, per observed setpoint)."""

    n_state = 0

    def __init__(
        self,
        env: Any = None,
        u: float | None = None,
        config: EnvConfig | None = None,
        params: ReactorParams | None = None,
    ) -> None:
        super().__init__(env, config, params)
        if u is not None and not math.isfinite(u):
            raise ValueError(f"`u` must be finite, got {u!r}")
        self.u = None if u is None else float(u)

    def _act(self, state: np.ndarray, view: Any, fresh: np.ndarray, info: Any) -> np.ndarray:
        if self.u is not None:
            return np.full(view.setpoint.shape, self.u)
        sp = np.round(view.setpoint, 3)
        cache = {s: coolant_for_temperature(s, self.params)[0] for s in np.unique(sp).tolist()}
        return np.array([cache[s] for s in sp.tolist()])

    def _settings(self) -> dict[str, Any]:
        return {"u": self.u}
