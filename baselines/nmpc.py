"""Nonlinear MPC with an extended Kalman filter: the advanced-control competitor.

:class:`NMPC` solves, at every control step and for every env of the batch, the env's own cost
over a horizon of ``horizon`` intervals on the reduced model of :mod:`baselines.estimation`::

    min_u  Σ_k  dt/2 ((T_k − T_ref)² + (T_{k+1} − T_ref)²)  +  ρ dt (u_k − u_{k−1})²
    s.t.   u_low ≤ u_k ≤ u_high,  |u_k − u_{k−1}| ≤ r dt  (where a rate limit r is declared)

(ρ the env's, the setpoint held at the observed value over the horizon: the controller does not
see future setpoints), with the first ``moves`` commands free and the last one held after that
(move blocking). Single shooting, CasADi's IPOPT, warm-started from the previous solution shifted
by one interval. The initial state comes from the EKF (:class:`~baselines.estimation.EKF`),
driven by the measurement and the applied command of the observation only.

Information (the same as the observer-PI's unless declared): the nominal plant
(``env.nominal_params``), the observation, the env's config (dt, coolant bounds, ρ). A scenario's
*declared* rate limit is a hard constraint by default, starting from the lower end of its
declared range (a datasheet number, conservative) and raised to the episode's own limit as soon
as the applied commands show it (a cut request). A declared measurement delay and refrigeration
lag are in the model by default, at the middle of the declared range (``delay="declared"``,
``lag_tau="declared"``; numbers, or 0, instead): a control engineer configures the dead time and
the actuator lag from the plant's documentation; the observation itself does not carry them.

Failures: a solve that does not succeed (IPOPT's status), raises, or returns a non-finite
command falls back to the coolant applied over the last interval, counted in :attr:`NMPC.stats`.

:class:`NMPCOracle` († privileged) runs the same optimiser from the true temperature and the
true heat generation (``info["state"]``, ``info["heat_generation"]``), with the true θ, T_in,
γ of the last interval (``info["params"]``, packed, (N, N_PARAMS)); it knows no future
disturbance.
"""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np

from alkyl_gym.env import EnvConfig
from alkyl_gym.physics.kinetics import T_INDEX
from alkyl_gym.physics.params import P_GAMMA, P_THETA, P_TIN, ReactorParams
from alkyl_gym.signals import interrupt_kept
from baselines.controllers import BaselinePolicy
from baselines.estimation import EKF, ReducedModel, lag_coefficients

#: Bound used for the move constraint when no rate limit is declared [K per interval].
NO_RATE_LIMIT = 1.0e3
#: A request is taken as cut by the rate limit when its move exceeds the applied one by this
#: much [K] (the observation carries the command in float32: ~1e-6 K).
CUT_TOLERANCE = 1.0e-4
#: IPOPT settings: quiet, warm-started, a tolerance far below the cost's resolution.
IPOPT_OPTIONS: dict[str, str | int | float | bool] = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.tol": 1e-8,
    "ipopt.acceptable_tol": 1e-6,
    "ipopt.max_iter": 100,
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-3,
    "show_eval_warnings": False,  # a NaN is reported by the status and counted, not printed
}


def settings_from_point(point: dict[str, Any]) -> dict[str, Any]:
    """:class:`NMPC`'s arguments for a tuner's grid point: its ``declared`` switch spelled out
    (``True``: the scenario's declared delay and lag in the model; ``False``: none)."""
    kw = {k: v for k, v in point.items() if k != "declared"}
    if "declared" in point:
        if point["declared"]:
            kw.update(delay="declared", lag_tau="declared")
        else:
            kw.update(delay=0, lag_tau=0.0)
    return kw


def declared_support(scenario: Any, field: str) -> tuple[float, float] | None:
    """The support ``(low, high)`` of a scenario's declared distribution, or ``None``."""
    dist = getattr(scenario, field, None) if scenario is not None else None
    if dist is None:
        return None
    support = getattr(dist, "support", None)
    if support is None:
        return None
    lo, hi = support() if callable(support) else support
    return float(lo), float(hi)


class NMPC(BaselinePolicy):
    """Nonlinear MPC on the reduced model with an EKF disturbance estimate (offset-free).

    Args:
        env: the env it controls (config, nominal plant, and the scenario's declarations).
        horizon: prediction horizon [intervals].
        moves: free moves (move blocking), ``1 ≤ moves ≤ horizon``.
        q_T: EKF process noise on T per interval [K].
        q_d: EKF random-walk noise of the heat-generation offset per interval [K/s].
        r: EKF measurement noise [K].
        delay: assumed measurement delay [samples], or ``"declared"`` (default: the middle of
            the scenario's declared range, 0 if it declares none).
        lag_tau: assumed refrigeration lag [s], or ``"declared"`` (default, as ``delay``).
        rate_limit: the coolant rate limit [K/s] as a hard constraint; ``"declared"`` (default):
            the lower end of the scenario's declared range, none if it declares none;
            ``None``: no constraint. A declared limit is then learnt from the applied commands
            (a cut request shows the episode's limit), as an operator reads it off the DCS.
        config, params: instead of (or overriding) the env's.

    State (N, width) per env: the EKF row (z, P), the warm start (``moves`` commands), one
    column the oracle uses (the known part of the offset), the learnt rate limit, the last
    request and the command applied before the last one.
    """

    def __init__(
        self,
        env: Any = None,
        horizon: int = 30,
        moves: int = 10,
        q_T: float = 0.01,
        q_d: float = 1e-4,
        r: float = 0.1,
        delay: int | str = "declared",
        lag_tau: float | str = "declared",
        rate_limit: float | str | None = "declared",
        config: EnvConfig | None = None,
        params: ReactorParams | None = None,
    ) -> None:
        super().__init__(env, config, params)
        if int(horizon) != horizon or horizon < 1:
            raise ValueError(f"`horizon` must be a positive integer, got {horizon!r}")
        if int(moves) != moves or not 1 <= moves <= horizon:
            raise ValueError(f"`moves` must be an integer in [1, horizon={horizon}], got {moves!r}")
        scenario = getattr(getattr(env, "unwrapped", env), "scenario", None)
        self.spec: dict[str, Any] = {
            "horizon": int(horizon),
            "moves": int(moves),
            "q_T": q_T,
            "q_d": q_d,
            "r": r,
            "delay": delay,
            "lag_tau": lag_tau,
            "rate_limit": rate_limit,
        }
        self.horizon, self.moves = int(horizon), int(moves)
        self.delay = self.resolve_delay(delay, scenario)
        self.lag_tau = self.resolve_lag(lag_tau, scenario)
        self.rate_limit = self.resolve_rate(rate_limit, scenario)
        # the highest limit the scenario allows: a move planned at the learnt limit is asked
        # for up to this, so that the actuator's cut shows the episode's own limit
        sup = declared_support(scenario, "rate_limit") if rate_limit == "declared" else None
        self.rate_high = self.rate_limit if sup is None else sup[1]
        self.model = ReducedModel(self.params, self.dt)
        self.lag = lag_coefficients(self.lag_tau, self.dt)
        self.ekf = EKF(self.model, self.delay, self.lag, q_T=q_T, q_d=q_d, r=r)
        self.rho = float(self.config.rho)
        self.u_low, self.u_high = float(self.config.u_low), float(self.config.u_high)
        self.WARM = slice(self.ekf.width, self.ekf.width + self.moves)
        self.KNOWN = self.ekf.width + self.moves  # the oracle's known part of d
        # the rate limit learnt from the applied commands [K/s], the last request, the command
        # applied before the last one
        self.RATE, self.U_REQ, self.U_PREV = self.KNOWN + 1, self.KNOWN + 2, self.KNOWN + 3
        self.n_state = self.KNOWN + 4
        self._build_solver()
        self.stats: dict[str, Any] = {"solves": 0, "failures": 0, "solve_s": []}

    # --- information --------------------------------------------------------------------
    @staticmethod
    def resolve_delay(delay: int | str, scenario: Any) -> int:
        if delay == "declared":
            sup = declared_support(scenario, "delay")
            return 0 if sup is None else round(0.5 * (sup[0] + sup[1]))
        if isinstance(delay, str) or int(delay) != delay or delay < 0:
            raise ValueError(f"`delay` must be a non-negative integer or 'declared', got {delay!r}")
        return int(delay)

    @staticmethod
    def resolve_lag(lag_tau: float | str, scenario: Any) -> float:
        if lag_tau == "declared":
            sup = declared_support(scenario, "lag_tau")
            return 0.0 if sup is None else 0.5 * (sup[0] + sup[1])
        if isinstance(lag_tau, str) or not (math.isfinite(lag_tau) and lag_tau >= 0):
            raise ValueError(f"`lag_tau` must be a number >= 0 or 'declared', got {lag_tau!r}")
        return float(lag_tau)

    @staticmethod
    def resolve_rate(rate: float | str | None, scenario: Any) -> float | None:
        if rate is None:
            return None
        if rate == "declared":
            sup = declared_support(scenario, "rate_limit")
            return None if sup is None else sup[0]
        if isinstance(rate, str) or not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"`rate_limit` must be > 0, None or 'declared', got {rate!r}")
        return float(rate)

    # --- the optimisation problem ---------------------------------------------------------
    def _build_solver(self) -> None:
        N, M = self.horizon, self.moves
        w = ca.SX.sym("u", M)
        # parameters: T0, d, u_j0, u_prev, T_ref, (θ, T_in, γ)
        p = ca.SX.sym("p", 8)
        T, d, uj, u_prev, T_ref = p[0], p[1], p[2], p[3], p[4]
        q = p[5:8]
        lag = ca.DM(self.lag)
        cost = ca.SX(0.0)
        moves: list[ca.SX] = []
        e_prev = T - T_ref
        for k in range(N):
            u = w[min(k, M - 1)]
            T, uj = self.model.step(T, d, uj, u, q, lag)
            e = T - T_ref
            cost += 0.5 * self.dt * (e_prev**2 + e**2)
            e_prev = e
        for k in range(M):
            du = w[k] - (u_prev if k == 0 else w[k - 1])
            moves.append(du)
            cost += self.rho * self.dt * du**2
        nlp = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*moves)}
        self.solver = ca.nlpsol("nmpc", "ipopt", nlp, IPOPT_OPTIONS)

    def _move_bounds(self, rate: float) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the moves ``u_k − u_{k−1}`` for a rate limit [K/s] (``inf``: none)."""
        step = min(rate * self.dt, NO_RATE_LIMIT)
        return np.full(self.moves, -step), np.full(self.moves, step)

    def _bounds(self, u_prev: float) -> tuple[np.ndarray, np.ndarray]:
        """Hard coolant bounds of the decision variables (each of the ``moves`` commands)."""
        return np.full(self.moves, self.u_low), np.full(self.moves, self.u_high)

    def _model_inputs(self, rows: np.ndarray, info: Any) -> np.ndarray:
        """(θ, T_in, γ) per row: the nominal plant's."""
        return np.broadcast_to(self.model.nominal.vector(), (len(rows), 3))

    def solve(
        self,
        T0: float,
        d: float,
        uj: float,
        u_prev: float,
        T_ref: float,
        q: np.ndarray,
        warm: np.ndarray,
        rate: float = math.inf,
    ) -> tuple[np.ndarray | None, str]:
        """The optimal commands (``moves``,), or ``None`` and the reason when the solve fails."""
        p = np.array([T0, d, uj, u_prev, T_ref, *q], dtype=np.float64)
        lbx, ubx = self._bounds(u_prev)
        lbg, ubg = self._move_bounds(rate)
        x0 = np.clip(warm, lbx, ubx) if np.all(lbx <= ubx) else warm
        t0 = time.perf_counter()
        self.stats["solves"] += 1
        try:
            # CasADi catches a Ctrl-C inside IPOPT and reports a failed solve: re-raised here,
            # lest the run go on (and write its leaderboard) as though nothing had happened
            with interrupt_kept():
                sol = self.solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
                status = self.solver.stats()
        except RuntimeError as err:  # CasADi raises on NaN in its inputs or evaluation
            self.stats["solve_s"].append(time.perf_counter() - t0)
            return None, f"exception: {err}"
        self.stats["solve_s"].append(time.perf_counter() - t0)
        u = np.asarray(sol["x"]).ravel()
        if not status.get("success", False):
            return None, str(status.get("return_status", "unknown"))
        if not np.all(np.isfinite(u)):
            return None, "non-finite solution"
        return u, "ok"

    def _fallback(self, reason: str) -> None:
        self.stats["failures"] += 1
        reasons = self.stats.setdefault("reasons", {})
        reasons[reason] = reasons.get(reason, 0) + 1

    # --- estimation -------------------------------------------------------------------------
    def _init_rows(self, state: np.ndarray, rows: np.ndarray, view: Any, info: Any) -> None:
        for i in rows:
            self.ekf.init(state[i], float(view.measurement[i]), float(view.last_coolant[i]))
            self._init_control(state, i, view)

    def _init_control(self, state: np.ndarray, i: int, view: Any) -> None:
        state[i, self.WARM] = view.last_coolant[i]
        state[i, self.RATE] = math.inf if self.rate_limit is None else self.rate_limit
        state[i, self.U_REQ] = state[i, self.U_PREV] = view.last_coolant[i]

    def _learn_rate(self, state: np.ndarray, view: Any, fresh: np.ndarray) -> None:
        """The rate limit from the applied commands: a request the actuator cut shows the limit
        (the applied move), a move it let through shows that the limit is at least that. Starts
        from the declared lower end; without a declared limit there is nothing to learn."""
        if self.rate_limit is None:
            return
        applied = view.last_coolant
        move = np.abs(applied - state[:, self.U_PREV])
        asked = np.abs(
            np.clip(state[:, self.U_REQ], self.u_low, self.u_high) - state[:, self.U_PREV]
        )
        cut = asked > move + CUT_TOLERANCE
        rate = np.where(cut, move / self.dt, np.maximum(state[:, self.RATE], move / self.dt))
        state[:, self.RATE] = np.where(fresh, state[:, self.RATE], rate)
        state[:, self.U_PREV] = applied

    def _estimate(
        self, state: np.ndarray, view: Any, fresh: np.ndarray, q: np.ndarray, info: Any
    ) -> np.ndarray:
        """(T, d, u_j) per row at t_k: the EKF propagated with the applied command, corrected."""
        for i in range(state.shape[0]):
            keep = state[i].copy()
            if not fresh[i]:
                self.ekf.predict(state[i], float(view.last_coolant[i]), q[i])
            self.ekf.correct(state[i], float(view.measurement[i]))
            self._guard(state, i, keep)
        return state[:, :3].copy()

    def _guard(self, state: np.ndarray, i: int, keep: np.ndarray) -> None:
        """A non-finite estimate (a NaN from the model) keeps the last one, counted."""
        if not np.all(np.isfinite(state[i, : self.ekf.width])):
            state[i] = keep
            self.stats["estimator_failures"] = self.stats.get("estimator_failures", 0) + 1

    # --- control ----------------------------------------------------------------------------
    def _act(self, state: np.ndarray, view: Any, fresh: np.ndarray, info: Any) -> np.ndarray:
        n = state.shape[0]
        q = np.asarray(self._model_inputs(np.arange(n), info), dtype=np.float64)
        z = self._estimate(state, view, fresh, q, info)
        self._learn_rate(state, view, fresh)
        u_out = np.empty(n)
        for i in range(n):
            u_prev = float(view.last_coolant[i])
            warm = state[i, self.WARM]
            u, reason = self.solve(
                float(z[i, 0]),
                float(z[i, 1]),
                float(z[i, 2]),
                u_prev,
                float(view.setpoint[i]),
                q[i],
                warm,
                float(state[i, self.RATE]),
            )
            if u is None:
                self._fallback(reason)
                u_out[i] = u_prev
                state[i, self.WARM] = u_prev
            else:
                u_out[i] = self._probe(float(u[0]), u_prev, float(state[i, self.RATE]))
                state[i, self.WARM] = np.concatenate([u[1:], u[-1:]])
        state[:, self.U_REQ] = u_out
        return u_out

    def _probe(self, u0: float, u_prev: float, rate: float) -> float:
        """The request for the planned command ``u0``: a move planned at the learnt rate limit,
        while that is below the scenario's highest, is asked for up to the highest (the
        optimiser wanted more; the actuator cuts it to the episode's limit, which the next step
        reads off the applied command)."""
        if self.rate_high is None or not rate < self.rate_high:
            return u0
        move = u0 - u_prev
        if abs(move) < rate * self.dt - CUT_TOLERANCE:
            return u0
        far = u_prev + math.copysign(self.rate_high * self.dt, move)
        return min(max(far, self.u_low), self.u_high)

    def eta_hat(self, state: np.ndarray) -> np.ndarray:
        """The estimated heat generation η̂ = η_ss(T̂) + d̂ [K/s] per env from a returned state."""
        s = np.asarray(state)
        return self.model.eta_ss(s[:, 0]) + s[:, 1]

    def _settings(self) -> dict[str, Any]:
        d = dict(self.spec)
        d.update(model="energy balance + quasi-steady eta + offset (EKF)")
        d.update(assumed_delay=self.delay, assumed_lag_tau=self.lag_tau)
        d.update(rate_limit=self.rate_limit)
        return d


class NMPCOracle(NMPC):
    """† The same NMPC from the true state: T and η of ``info`` (and its ``params`` if any).

    The offset ``d`` is then ``η − η_ss(T)`` exactly; where ``info`` carries no plant
    parameters, a residual offset from θ, T_in or γ off their nominal values is estimated by the
    same EKF, fed the true (noise- and delay-free) temperature. No future disturbance is known.
    """

    uses_info = True

    def __init__(self, env: Any = None, **kw: Any) -> None:
        kw.setdefault("r", 1e-3)
        kw["delay"] = 0  # the true temperature has no delay
        super().__init__(env, **kw)

    @staticmethod
    def _info(info: Any) -> tuple[np.ndarray, np.ndarray]:
        if info is None or "state" not in info or "heat_generation" not in info:
            raise ValueError(
                "NMPCOracle needs `info` with the true 'state' (N, 21) and 'heat_generation' (N,)"
            )
        x = np.atleast_2d(np.asarray(info["state"], dtype=np.float64))
        eta = np.atleast_1d(np.asarray(info["heat_generation"], dtype=np.float64))
        return x[:, T_INDEX], eta

    def _model_inputs(self, rows: np.ndarray, info: Any) -> np.ndarray:
        if info is not None and "params" in info:
            p = np.atleast_2d(np.asarray(info["params"], dtype=np.float64))
            return np.stack([p[:, P_THETA], p[:, P_TIN], p[:, P_GAMMA]], axis=1)
        return super()._model_inputs(rows, info)

    def _init_rows(self, state: np.ndarray, rows: np.ndarray, view: Any, info: Any) -> None:
        T, _ = self._info(info)
        for i in rows:
            self.ekf.init(state[i], float(T[i]), float(view.last_coolant[i]))
            self._init_control(state, i, view)

    def _estimate(
        self, state: np.ndarray, view: Any, fresh: np.ndarray, q: np.ndarray, info: Any
    ) -> np.ndarray:
        T, eta = self._info(info)
        known = eta - self.model.eta_ss(T)
        for i in range(state.shape[0]):
            keep = state[i].copy()
            if not fresh[i]:
                # the filter's d is the residual: add the known part for the prediction
                state[i, 1] += state[i, self.KNOWN]
                self.ekf.predict(state[i], float(view.last_coolant[i]), q[i])
                state[i, 1] -= known[i]
            self.ekf.correct(state[i], float(T[i]))
            self._guard(state, i, keep)
        state[:, self.KNOWN] = known
        z = state[:, :3].copy()
        z[:, 0] = T
        z[:, 1] = state[:, 1] + known
        return z
