"""A PI loop on the measured temperature, tuned by the SIMC rules from a step test on the nominal
model: the textbook rival of the paper's observer-PI, with back-calculation anti-windup.

Its timing and units are those of every baseline (:mod:`baselines.controllers`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from alkyl_gym.env import EnvConfig
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import DEFAULT_PARAMS, ReactorParams
from baselines.controllers import BaselinePolicy


def identify_fopdt(
    config: EnvConfig | None = None,
    params: ReactorParams = DEFAULT_PARAMS,
    T0: float = SETPOINT,
    step: float = 1.0,
    duration: float = 1800.0,
) -> dict[str, float]:
    """A first-order-plus-dead-time model ``K e^{-θd s} / (τ s + 1)`` from a simulated coolant step.

    The env (at ``config``'s interval) starts at the steady state holding ``T0`` under
    ``params``; the coolant is stepped by ``step`` [K] at t = 0 and held for ``duration``.
    K is the final change over ``step``; τ and the delay come from the times at which the
    response reaches 28.3 % and 63.2 % (Smith's two-point method, interpolated between samples):
    ``τ = 1.5 (t63 − t28)``, ``θd = max(t63 − τ, 0)``. The sample-and-hold adds ``dt/2`` of
    effective delay (Skogestad's half rule), reported separately in ``delay_total``.

    Returns:
        ``{"K": [K/K], "tau": [s], "delay": [s], "delay_total": [s], "u0": [K], "T0": [K]}``.
    """
    from alkyl_gym.env import AlkylationEnv
    from alkyl_gym.episode import Episode

    base = config or EnvConfig()
    dt = base.dt
    n = round(duration / dt)
    cfg = EnvConfig(
        dt=dt,
        episode_length=n * dt,
        u_low=base.u_low,
        u_high=base.u_high,
        action_units="kelvin",
        solver=base.solver,
    )
    env = AlkylationEnv(config=cfg)
    ep = Episode(
        scenario="step_test",
        split="custom",
        params=params,
        setpoint=np.full(n, T0),
        initial_temperature=T0,
    )
    _, info = env.reset(options={"episode": ep})
    u0 = float(info["coolant"])
    if not (cfg.u_low <= u0 + step <= cfg.u_high):
        raise ValueError(f"step {step!r} K from {u0:.3f} K leaves the coolant bounds")
    T = [float(info["temperature"])]
    for _ in range(n):
        _, _, term, _, info = env.step(np.array([u0 + step]))
        T.append(float(info["temperature"]))
        if term or "failure" in info:
            raise RuntimeError("step test left the safe band or failed")
    T_arr = np.asarray(T)
    t = dt * np.arange(n + 1)
    dT = T_arr - T_arr[0]
    K = dT[-1] / step
    if not (np.isfinite(K) and K != 0):
        raise RuntimeError(f"step test gave no response (gain {K!r})")
    frac = dT / dT[-1]

    def crossing(level: float) -> float:
        i = int(np.argmax(frac >= level))
        if i == 0:
            return 0.0
        f0, f1 = frac[i - 1], frac[i]
        return float(t[i - 1] + (level - f0) / (f1 - f0) * dt)

    t28, t63 = crossing(0.283), crossing(0.632)
    tau = 1.5 * (t63 - t28)
    delay = max(t63 - tau, 0.0)
    return {
        "K": float(K),
        "tau": float(tau),
        "delay": float(delay),
        "delay_total": float(delay + dt / 2),
        "u0": u0,
        "T0": float(T0),
    }


def simc_gains(K: float, tau: float, delay: float, tau_c: float) -> tuple[float, float]:
    """SIMC PI settings (Skogestad 2003): ``Kp = τ / (K (τc + θd))``, ``τI = min(τ, 4 (τc + θd))``."""
    if not (tau_c > 0 or delay > 0):
        raise ValueError(f"need τc + θd > 0, got τc={tau_c!r}, θd={delay!r}")
    Kp = tau / (K * (tau_c + delay))
    tau_i = min(tau, 4.0 * (tau_c + delay))
    return float(Kp), float(tau_i)


class PIController(BaselinePolicy):
    """A PI loop on the measured temperature, SIMC-tuned from a step test on the nominal model.

    ``u_k = Kp e_k + I_k`` with ``e = T_ref − y``. The integral is updated with back-calculation
    anti-windup: ``I_k = I_{k−1} + dt (Kp/τI e_k + (u_applied − u_requested)_{k−1} / Tt)``, which
    uses the observation's applied coolant; ``Tt = τI``. At the first step ``I`` is set so that
    the first request equals the coolant applied before t = 0 (bumpless start).

    Args:
        env: the env (config and nominal model; the step test runs on the nominal model).
        tau_c: SIMC closed-loop time constant [s]; default the identified effective delay
            (SIMC's "tight" setting).
        Kp, tau_i: give both to bypass the identification ([K/K], [s]).
        anti_windup: ``False`` disables the back-calculation (for comparison).
        filter_tau: first-order measurement filter [s] (0: none).

    State (N, 2): ``I`` (integral term [K]) and the previous request [K].
    """

    n_state = 2

    def __init__(
        self,
        env: Any = None,
        tau_c: float | None = None,
        Kp: float | None = None,
        tau_i: float | None = None,
        config: EnvConfig | None = None,
        params: ReactorParams | None = None,
        anti_windup: bool = True,
        tracking_time: float | None = None,
        filter_tau: float = 0.0,
    ) -> None:
        super().__init__(env, config, params)
        self._set_filter(filter_tau)
        self.model: dict[str, float] | None = None
        if Kp is None or tau_i is None:
            self.model = identify_fopdt(self.config, self.params)
            delay = self.model["delay_total"]
            tau_c = delay if tau_c is None else float(tau_c)
            Kp, tau_i = simc_gains(self.model["K"], self.model["tau"], delay, tau_c)
        if not (math.isfinite(Kp) and Kp > 0 and math.isfinite(tau_i) and tau_i > 0):
            raise ValueError(f"need Kp > 0 and tau_i > 0, got Kp={Kp!r}, tau_i={tau_i!r}")
        self.tau_c = tau_c
        self.Kp, self.tau_i = float(Kp), float(tau_i)
        self.Tt = float(tracking_time) if tracking_time is not None else self.tau_i
        self.anti_windup = bool(anti_windup)

    def _init_rows(self, state: np.ndarray, rows: np.ndarray, view: Any, info: Any) -> None:
        e = view.setpoint[rows] - view.measurement[rows]
        state[rows, 0] = view.last_coolant[rows] - self.Kp * e
        state[rows, 1] = view.last_coolant[rows]

    def _act(self, state: np.ndarray, view: Any, fresh: np.ndarray, info: Any) -> np.ndarray:
        e = view.setpoint - view.measurement
        run = ~fresh
        dI = self.dt * self.Kp / self.tau_i * e
        if self.anti_windup:
            dI = dI + self.dt / self.Tt * (view.last_coolant - state[:, 1])
        state[run, 0] += dI[run]
        u = self.Kp * e + state[:, 0]
        state[:, 1] = u
        return u

    def _settings(self) -> dict[str, Any]:
        d: dict[str, Any] = {"Kp": self.Kp, "tau_i": self.tau_i}
        if self.tau_c is not None:
            d["tau_c"] = self.tau_c
        if self.model is not None:
            d["model"] = self.model
        if self.filter_tau > 0:
            d["filter_tau"] = self.filter_tau
        return d
