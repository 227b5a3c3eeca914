"""Alkylation-v0: temperature control of the H2SO4 alkylation CSTR as a Gymnasium environment.

The physics and its bookkeeping live in :class:`PlantBatch`, which advances N reactors at once
with the batched Rodas3 engine. :class:`AlkylationEnv` is a batch of one; :class:`AlkylationVectorEnv`
is a batch of N, so the two cannot drift apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

from alkyl_gym import _kernels as _k
from alkyl_gym.episode import Episode
from alkyl_gym.integrator import STATUS_NAMES, SolverOptions
from alkyl_gym.kinetics import N_STATES, T_INDEX
from alkyl_gym.model import coolant_for_temperature
from alkyl_gym.params import DEFAULT_PARAMS, N_PARAMS, ReactorParams
from alkyl_gym.scenarios import Scenario, resolve_scenario

#: Observations scale temperatures as (T - TEMP_CENTER) / TEMP_SCALE.
TEMP_CENTER = 283.0  # [K]
TEMP_SCALE = 10.0  # [K]
#: Scaled temperatures are clipped to this magnitude (a band of 183–383 K).
OBS_TEMP_BOUND = 10.0
#: Observation layout (indices); entries beyond ``OBS_HISTORY`` are past measurements, newest first.
OBS_MEASUREMENT, OBS_SETPOINT, OBS_LAST_COOLANT, OBS_HISTORY = 0, 1, 2, 3


@dataclass(frozen=True)
class EnvConfig:
    """Settings of the control problem (not of the plant: those are :class:`ReactorParams`)."""

    dt: float = 10.0  # [s] control interval
    episode_length: float = 3600.0  # [s]
    u_low: float = 263.15  # [K] coolant bounds (refrigerant −10 to +15 °C)
    u_high: float = 288.15  # [K]
    rho: float = 0.1  # [-] weight of the control moves in ISEC
    reward_scale: float = 10.0  # [K² s] reward = −ISEC increment / reward_scale
    safe_band: tuple[float, float] = (263.0, 303.0)  # [K] leaving it terminates the episode
    history: int = 0  # past measurements appended to the observation
    action_units: str = "normalized"  # or "kelvin"
    solver: SolverOptions = field(default_factory=SolverOptions)

    def __post_init__(self) -> None:
        for name in ("dt", "episode_length", "reward_scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"`{name}` must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.rho) and self.rho >= 0):
            raise ValueError(f"`rho` must be finite and >= 0, got {self.rho!r}")
        if not (
            math.isfinite(self.u_low) and math.isfinite(self.u_high) and self.u_low < self.u_high
        ):
            raise ValueError(
                f"coolant bounds must satisfy u_low < u_high, got {self.u_low!r}, {self.u_high!r}"
            )
        lo, hi = self.safe_band
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(
                f"`safe_band` must be (low, high) with low < high, got {self.safe_band!r}"
            )
        if int(self.history) != self.history or self.history < 0:
            raise ValueError(f"`history` must be a non-negative integer, got {self.history!r}")
        if self.action_units not in ("normalized", "kelvin"):
            raise ValueError(
                f"`action_units` must be 'normalized' or 'kelvin', got {self.action_units!r}"
            )
        steps = self.episode_length / self.dt
        if abs(steps - round(steps)) > 1e-9:
            raise ValueError(
                f"`episode_length` must be a multiple of `dt`, got {self.episode_length!r} and {self.dt!r}"
            )

    @property
    def n_steps(self) -> int:
        return round(self.episode_length / self.dt)

    @property
    def u_mid(self) -> float:
        return 0.5 * (self.u_low + self.u_high)

    @property
    def u_half(self) -> float:
        return 0.5 * (self.u_high - self.u_low)

    @property
    def obs_size(self) -> int:
        return OBS_HISTORY + self.history

    def observation_space(self) -> spaces.Box:
        low = np.full(self.obs_size, -OBS_TEMP_BOUND, dtype=np.float32)
        high = -low
        low[OBS_LAST_COOLANT], high[OBS_LAST_COOLANT] = -1.0, 1.0
        return spaces.Box(low, high, dtype=np.float32)

    def action_space(self) -> spaces.Box:
        if self.action_units == "kelvin":
            return spaces.Box(self.u_low, self.u_high, shape=(1,), dtype=np.float32)
        return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def action_to_coolant(self, action: np.ndarray) -> np.ndarray:
        """The requested coolant [K] (before saturation) for each action (N, 1) or (1,)."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if self.action_units == "kelvin":
            return a
        return self.u_mid + self.u_half * a

    def coolant_to_action(self, u: np.ndarray | float) -> np.ndarray:
        """Inverse of :meth:`action_to_coolant`: the action that requests coolant ``u`` [K]."""
        u = np.asarray(u, dtype=np.float64)
        a = u if self.action_units == "kelvin" else (u - self.u_mid) / self.u_half
        return a.astype(np.float32).reshape(-1, 1)


def scale_temperature(T: np.ndarray | float) -> np.ndarray:
    return np.clip((np.asarray(T) - TEMP_CENTER) / TEMP_SCALE, -OBS_TEMP_BOUND, OBS_TEMP_BOUND)


@dataclass(frozen=True)
class ObservationView:
    """An observation decoded into physical units (arrays over the batch)."""

    measurement: np.ndarray  # [K] the measured temperature y
    setpoint: np.ndarray  # [K] T_ref for the coming interval
    last_coolant: np.ndarray  # [K] the coolant applied over the last interval (after saturation)
    history: np.ndarray  # (N, history) [K] past measurements, newest first


def decode_observation(obs: np.ndarray, config: EnvConfig | None = None) -> ObservationView:
    """Physical values from an observation (or a batch of them): what every controller reads."""
    config = config or EnvConfig()
    o = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    return ObservationView(
        measurement=TEMP_CENTER + TEMP_SCALE * o[:, OBS_MEASUREMENT],
        setpoint=TEMP_CENTER + TEMP_SCALE * o[:, OBS_SETPOINT],
        last_coolant=config.u_mid + config.u_half * o[:, OBS_LAST_COOLANT],
        history=TEMP_CENTER + TEMP_SCALE * o[:, OBS_HISTORY:],
    )


class PlantBatch:
    """N reactors with their episodes: saturation, rate limit, refrigeration lag, delay, noise, costs.

    All per-step work is vectorised over the batch; the episodes' arrays are copied into batch
    arrays at reset so that ``step`` never loops over reactors in Python.
    """

    def __init__(self, n: int, config: EnvConfig) -> None:
        if n < 1:
            raise ValueError(f"`num_envs` must be >= 1, got {n!r}")
        self.n = n
        self.config = config
        ns = config.n_steps
        self.episodes: list[Episode | None] = [None] * n
        self.x = np.zeros((n, N_STATES))
        self.k = np.zeros(n, dtype=np.int64)  # intervals done
        self.u_prev = np.zeros(n)  # command over the last interval (saturated, rate-limited)
        self.u_delivered = np.zeros(n)  # coolant at the jacket (after the refrigeration lag)
        self.u_mean = np.zeros(n)  # mean delivered coolant over the last interval
        self.h = np.full(n, config.dt)  # integrator warm start
        self.setpoint = np.full((n, ns), TEMP_CENTER)
        self.noise = np.zeros((n, ns + 1))
        self.delay = np.zeros(n, dtype=np.int64)
        self.step_max = np.full(n, np.inf)  # [K] rate limit per interval
        self.lag_decay = np.zeros(n)  # exp(-dt/tau), 0 without lag
        self.lag_mean = np.zeros(n)  # tau/dt (1 - exp(-dt/tau)), 0 without lag
        self.base_p = np.zeros((n, N_PARAMS))
        self.schedules: dict[int, np.ndarray] = {}
        self.T_buffer = np.zeros((n, 1))  # true T samples, newest last (for the delay)
        self.y_hist = np.zeros((n, config.history))  # measurements before the current, newest first
        self.y = np.zeros(n)
        self.eta = np.zeros(n)
        self._p = np.zeros((n, N_PARAMS))
        self._rows = np.arange(n)

    # --- reset ---------------------------------------------------------------------------
    def reset_one(self, i: int, episode: Episode) -> None:
        cfg = self.config
        ns = cfg.n_steps
        if episode.n_steps < ns:
            raise ValueError(f"episode has {episode.n_steps} intervals, the env needs {ns}")
        if episode.initial_state is not None:
            x0 = episode.initial_state.copy()
            u0 = float(episode.initial_coolant)
        else:
            u0, x0 = coolant_for_temperature(episode.initial_temperature, episode.params)
        self.episodes[i] = episode
        self.x[i] = x0
        self.k[i] = 0
        u0 = float(np.clip(u0, cfg.u_low, cfg.u_high))
        self.u_prev[i] = self.u_delivered[i] = self.u_mean[i] = u0
        self.h[i] = cfg.dt
        self.setpoint[i] = episode.setpoint[:ns]
        self.noise[i] = 0.0 if episode.noise is None else episode.noise[: ns + 1]
        self.delay[i] = episode.delay
        self.step_max[i] = episode.rate_limit * cfg.dt
        if episode.lag_tau > 0:
            self.lag_decay[i] = math.exp(-cfg.dt / episode.lag_tau)
            self.lag_mean[i] = episode.lag_tau / cfg.dt * (1.0 - self.lag_decay[i])
        else:
            self.lag_decay[i] = self.lag_mean[i] = 0.0
        self.base_p[i] = episode.params.packed
        if episode.schedule is not None:
            self.schedules[i] = episode.schedule
        else:
            self.schedules.pop(i, None)
        need = episode.delay + 1
        if need > self.T_buffer.shape[1]:
            pad = np.repeat(self.T_buffer[:, :1], need - self.T_buffer.shape[1], axis=1)
            self.T_buffer = np.concatenate([pad, self.T_buffer], axis=1)
        self.T_buffer[i] = x0[T_INDEX]
        self.y[i] = self.T_buffer[i, -1 - episode.delay] + self.noise[i, 0]
        self.y_hist[i] = self.y[i]
        self._load_params()
        out = np.empty(1)
        _k.heat_generation_batch(self.x[i : i + 1], self._p[i : i + 1], out)
        self.eta[i] = out[0]

    def _load_params(self) -> None:
        """The plant parameters over the coming interval: the episode's, or its schedule's."""
        self._p[:] = self.base_p
        last = self.config.n_steps - 1
        for i, sched in self.schedules.items():
            self._p[i] = sched[min(self.k[i], last)]

    def current_setpoint(self) -> np.ndarray:
        return self.setpoint[self._rows, np.minimum(self.k, self.config.n_steps - 1)]

    # --- step ----------------------------------------------------------------------------
    def step(self, u_request: np.ndarray) -> dict[str, np.ndarray]:
        """Advance every reactor one interval with the requested coolants (N,) [K]."""
        cfg = self.config
        dt = cfg.dt
        n = self.n
        u_request = np.asarray(u_request, dtype=np.float64).reshape(n)
        if not np.all(np.isfinite(u_request)):
            raise ValueError(f"action must be finite, got coolant request {u_request!r}")
        u_sat = np.clip(u_request, cfg.u_low, cfg.u_high)
        saturated = u_sat != u_request
        u_cmd = np.clip(u_sat, self.u_prev - self.step_max, self.u_prev + self.step_max)
        # first-order refrigeration lag: the integrator holds the exact interval mean
        gap = self.u_delivered - u_cmd
        u_eff = u_cmd + gap * self.lag_mean
        self.u_delivered = u_cmd + gap * self.lag_decay
        self._load_params()
        t_ref = self.current_setpoint()
        out = np.empty((n, N_STATES + 1))
        solver = cfg.solver
        if n == 1:
            status, _, _, h = _k.integrate(
                self.x[0], u_eff[0], self._p[0], dt, t_ref[0], solver.rtol, solver.atol,
                self.h[0], solver.max_steps, out[0],
            )  # fmt: skip
            status_arr = np.array([status])
            self.h[0] = h
        else:
            status_arr = np.empty(n, dtype=np.int64)
            steps = np.empty(n, dtype=np.int64)
            _k.integrate_batch(
                self.x, u_eff, self._p, dt, t_ref, solver.rtol, solver.atol, self.h,
                solver.max_steps, out, status_arr, steps,
            )  # fmt: skip
        failed = status_arr != _k.OK
        self.x = out[:, :N_STATES]
        ise = out[:, N_STATES]
        isc = cfg.rho * (u_cmd - self.u_prev) ** 2 * dt
        self.u_prev = u_cmd
        self.u_mean = u_eff
        self.k += 1
        T = self.x[:, T_INDEX]
        lo, hi = cfg.safe_band
        low, high = T < lo, T > hi
        terminated = (low | high) & ~failed
        remaining = np.maximum(cfg.n_steps - self.k, 0) * dt
        edge = np.where(low, lo, hi)
        penalty = np.where(terminated, remaining * (edge - self.current_setpoint()) ** 2, 0.0)
        _k.heat_generation_batch(self.x, self._p, self.eta)
        self.T_buffer[:, :-1] = self.T_buffer[:, 1:]
        self.T_buffer[:, -1] = T
        if cfg.history:
            self.y_hist[:, 1:] = self.y_hist[:, :-1]
            self.y_hist[:, 0] = self.y
        k_noise = np.minimum(self.k, cfg.n_steps)
        self.y = self.T_buffer[self._rows, -1 - self.delay] + self.noise[self._rows, k_noise]
        return {
            "u_request": u_request,
            "u_cmd": u_cmd,
            "u_delivered": u_eff,
            "saturated": saturated,
            "ise": ise,
            "isc": isc,
            "isec": ise + isc,
            "penalty": penalty,
            "terminated": terminated,
            "failed": failed,
            "status": status_arr,
        }

    # --- observation and info --------------------------------------------------------------
    def observation(self) -> np.ndarray:
        cfg = self.config
        obs = np.empty((self.n, cfg.obs_size), dtype=np.float32)
        obs[:, OBS_MEASUREMENT] = scale_temperature(self.y)
        obs[:, OBS_SETPOINT] = scale_temperature(self.current_setpoint())
        obs[:, OBS_LAST_COOLANT] = (self.u_prev - cfg.u_mid) / cfg.u_half
        if cfg.history:
            obs[:, OBS_HISTORY:] = scale_temperature(self.y_hist)
        return obs

    def batch_info(self, stepped: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """The info fields as arrays over the batch (see :class:`AlkylationEnv`)."""
        n = self.n
        info: dict[str, np.ndarray] = {
            "state": self.x.copy(),
            "temperature": self.x[:, T_INDEX].copy(),
            "measurement": self.y.copy(),
            "setpoint": self.current_setpoint(),
            "time": self.k * self.config.dt,
            "heat_generation": self.eta.copy(),
        }
        if stepped is None:
            zeros = np.zeros(n)
            info.update(
                coolant=self.u_mean.copy(),
                coolant_command=self.u_prev.copy(),
                coolant_requested=self.u_prev.copy(),
                saturated=np.zeros(n, dtype=bool),
                ise=zeros,
                isc=zeros.copy(),
                isec=zeros.copy(),
                penalty=zeros.copy(),
            )
        else:
            info.update(
                coolant=stepped["u_delivered"],
                coolant_command=stepped["u_cmd"],
                coolant_requested=stepped["u_request"],
                saturated=stepped["saturated"],
                ise=stepped["ise"],
                isc=stepped["isc"],
                isec=stepped["isec"],
                penalty=stepped["penalty"],
            )
        return info

    def info(self, i: int, stepped: dict[str, np.ndarray] | None = None) -> dict[str, Any]:
        """The info dict of reactor ``i`` (Python floats, the state as an array)."""
        batch = self.batch_info(stepped)
        d: dict[str, Any] = {
            key: (v[i].copy() if v.ndim > 1 else v[i].item()) for key, v in batch.items()
        }
        ep = self.episodes[i]
        d["scenario"] = ep.scenario
        if stepped is None:
            d["scenario_values"] = dict(ep.values)
        elif stepped["failed"][i]:
            d["failure"] = f"integrator: {STATUS_NAMES[int(stepped['status'][i])]}"
        return d


def nominal_params(scenario: Scenario) -> ReactorParams:
    """The plant model a controller may know for ``scenario``: its nominal parameters.

    That is the spec's defaults unless the scenario says otherwise (``nominal_params``), never the
    sampled uncertainty or disturbances.
    """
    p = getattr(scenario, "nominal_params", None)
    return p if isinstance(p, ReactorParams) else DEFAULT_PARAMS


def _make_config(config: EnvConfig | None, kwargs: dict[str, Any]) -> EnvConfig:
    base = config or EnvConfig()
    if kwargs:
        unknown = set(kwargs) - set(EnvConfig.__dataclass_fields__)
        if unknown:
            raise TypeError(
                f"unknown env argument(s) {sorted(unknown)}; known: "
                f"{sorted(EnvConfig.__dataclass_fields__)} and scenario, split, render_mode, config"
            )
        if "safe_band" in kwargs:
            kwargs["safe_band"] = tuple(kwargs["safe_band"])
        base = EnvConfig(**{**base.__dict__, **kwargs})
    return base


class AlkylationEnv(gym.Env):
    """Temperature control of a STRATCO H2SO4 alkylation reactor (isobutane + propylene).

    ## Description
    The plant is the 21-state model of MODEL_SPEC.md: Langley–Pike kinetics (17 reactions,
    20 species, Arrhenius), a mass-transfer-limited isobutane feed, and an energy balance with
    one lumped reaction enthalpy. The heat of reaction is what the controller does not know.
    Every ``dt`` = 10 s the agent sets the coolant temperature delivered to the jacket; the
    goal is to hold the reactor at its setpoint (283 K by default) within 1 K while the feed,
    the kinetics and the sensor misbehave as the scenario says.

    ## Action Space
    ``Box(-1, 1, (1,), float32)``, mapped affinely onto the coolant bounds
    [263.15, 288.15] K (``u = 275.65 + 12.5 a``); with ``action_units="kelvin"``,
    ``Box(263.15, 288.15, (1,))`` in K. Requests beyond the bounds are saturated
    (``info["saturated"]``); a NaN or infinite action raises ``ValueError``.

    ## Observation Space
    ``Box(float32)`` of size ``3 + history``, never a hidden state:

    | index | observation | unit | scaling |
    |---|---|---|---|
    | 0 | measured reactor temperature y (scenario noise and delay) | K | (y − 283) / 10, clipped to ±10 |
    | 1 | setpoint T_ref for the coming interval | K | (T_ref − 283) / 10 |
    | 2 | coolant applied over the last interval (after saturation and rate limit) | K | (u − 275.65) / 12.5 ∈ [−1, 1] |
    | 3 … 2+history | previous measurements, newest first | K | as index 0 |

    :func:`decode_observation` turns an observation back into kelvin.

    ## Rewards
    ISEC, the paper's index, per interval: ``ISE = ∫ (T − T_ref)² dt`` over the interval
    (the true temperature, integrated by the solver, not a sample) plus
    ``ISC = ρ (u_k − u_{k−1})² dt`` with ρ = 0.1; ``reward = −(ISE + ISC) / reward_scale`` with
    ``reward_scale`` = 10 K² s (one interval 1 K off costs −1). ``info`` carries the unscaled
    ``ise``, ``isc`` and ``isec``.

    ## Starting State
    From the scenario. By default (``nominal``) the plant at the steady state that holds a
    temperature drawn uniformly from 279–287 K, with the coolant that holds it applied before
    t = 0.

    ## Episode End
    Truncation after 3600 s (360 steps, ``max_episode_steps``). Termination when the true
    temperature leaves ``safe_band`` (263–303 K), with a penalty (in the reward and in
    ``info["penalty"]``) equal to the cost of staying at the band's edge for the rest of the
    episode, so running away never pays. An integrator failure truncates with
    ``info["failure"]`` giving the reason.

    ## Arguments
    ``gymnasium.make("Alkylation-v0", scenario="nominal", split="train", render_mode=None,
    history=0, action_units="normalized", rho=0.1, reward_scale=10.0, safe_band=(263, 303),
    dt=10.0, episode_length=3600.0, u_low=263.15, u_high=288.15, solver=SolverOptions())``;
    ``scenario`` is a family name, a :class:`~alkyl_gym.scenarios.Scenario` or a YAML/JSON path.

    ## Version History
    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str | Scenario | None = None,
        split: str = "train",
        render_mode: str | None = None,
        config: EnvConfig | None = None,
        **kwargs: Any,
    ) -> None:
        self.config = _make_config(config, kwargs)
        self.scenario = resolve_scenario(scenario, split)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"`render_mode` must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.dt = self.config.dt
        self.observation_space = self.config.observation_space()
        self.action_space = self.config.action_space()
        self._plant = PlantBatch(1, self.config)
        self._trace: list[tuple[float, float, float, float]] = []
        self.episode: Episode | None = None

    @property
    def nominal_params(self) -> ReactorParams:
        """The model a controller may know: the scenario's nominal plant (before uncertainty)."""
        return nominal_params(self.scenario)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        episode = (options or {}).get("episode")
        if episode is None:
            episode = self.scenario.sample(self.np_random, n_steps=self.config.n_steps, dt=self.dt)
        self.episode = episode
        self._plant.reset_one(0, episode)
        info = self._plant.info(0)
        self._trace = [(0.0, info["temperature"], info["setpoint"], info["coolant"])]
        return self._plant.observation()[0], info

    def step(self, action):
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.size != 1 or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be one finite number, got {action!r}")
        u_req = self.config.action_to_coolant(a)
        stepped = self._plant.step(u_req)
        info = self._plant.info(0, stepped)
        cost = stepped["isec"][0] + stepped["penalty"][0]
        reward = -float(cost) / self.config.reward_scale
        terminated = bool(stepped["terminated"][0])
        truncated = bool(stepped["failed"][0])
        if self.render_mode is not None:
            self._trace.append(
                (info["time"], info["temperature"], info["setpoint"], info["coolant"])
            )
        return self._plant.observation()[0], reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from alkyl_gym.plotting import trend_image

        return trend_image(np.asarray(self._trace), self.config)


class AlkylationVectorEnv(gym.vector.VectorEnv):
    """N reactors stepped in one call of the batched engine, with Gymnasium's next-step autoreset.

    ``gymnasium.make_vec("Alkylation-v0", num_envs=N, vectorization_mode="vector_entry_point")``.
    Sub-env ``i`` seeded with ``seed + i`` behaves exactly as ``AlkylationEnv`` reset with that seed.
    Episodes are truncated internally at ``episode_length``.
    """

    metadata = {"render_modes": [], "autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Scenario | None = None,
        split: str = "train",
        config: EnvConfig | None = None,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        **kwargs: Any,
    ) -> None:
        self.config = _make_config(config, kwargs)
        if max_episode_steps is not None and max_episode_steps != self.config.n_steps:
            raise ValueError(
                f"`max_episode_steps` ({max_episode_steps}) must equal episode_length / dt "
                f"({self.config.n_steps}); set `episode_length` instead"
            )
        self.num_envs = int(num_envs)
        self.scenario = resolve_scenario(scenario, split)
        self.dt = self.config.dt
        self.single_observation_space = self.config.observation_space()
        self.single_action_space = self.config.action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._plant = PlantBatch(self.num_envs, self.config)
        self._rngs: list[np.random.Generator] = []
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    @property
    def nominal_params(self) -> ReactorParams:
        """The model a controller may know: the scenario's nominal plant (before uncertainty)."""
        return nominal_params(self.scenario)

    def _reset_index(self, i: int) -> None:
        ep = self.scenario.sample(self._rngs[i], n_steps=self.config.n_steps, dt=self.dt)
        self._plant.reset_one(i, ep)

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"need {self.num_envs} seeds, got {len(seeds)}")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        for i in range(self.num_envs):
            self._reset_index(i)
        self._autoreset[:] = False
        return self._plant.observation(), self._vector_info(
            None, np.zeros(self.num_envs, dtype=bool)
        )

    def _vector_info(
        self, stepped: dict[str, np.ndarray] | None, reset_mask: np.ndarray
    ) -> dict[str, Any]:
        """Gymnasium's vector info: arrays with ``_key`` masks (every key set for every env)."""
        info: dict[str, Any] = self._plant.batch_info(stepped)
        if stepped is not None and reset_mask.any():
            fresh = self._plant.batch_info(None)
            for key, v in info.items():
                v = v.copy()
                v[reset_mask] = fresh[key][reset_mask]
                info[key] = v
        info["scenario"] = np.array([ep.scenario for ep in self._plant.episodes], dtype=object)
        if stepped is not None and stepped["failed"].any():
            reasons = np.array(
                [
                    f"integrator: {STATUS_NAMES[int(s)]}" if f else ""
                    for s, f in zip(stepped["status"], stepped["failed"])
                ],
                dtype=object,
            )
            info["failure"] = reasons
            info["_failure"] = stepped["failed"].copy()
        everywhere = np.ones(self.num_envs, dtype=bool)
        for key in [k for k in info if not k.startswith("_")]:
            info.setdefault("_" + key, everywhere)
        return info

    def step(self, actions):
        if not self._rngs:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)
        if a.shape[1] != 1 or not np.all(np.isfinite(a)):
            raise ValueError(
                f"actions must be finite with shape ({self.num_envs}, 1), got {np.shape(actions)}"
            )
        u_req = self.config.action_to_coolant(a)
        resetting = self._autoreset.copy()
        # envs that finished last step are reset now and not stepped (next-step autoreset); they
        # still pass through the batch with a dummy step whose result is overwritten below
        stepped = self._plant.step(np.where(resetting, self._plant.u_prev, u_req))
        rewards = -(stepped["isec"] + stepped["penalty"]) / self.config.reward_scale
        terminated = stepped["terminated"].copy()
        truncated = stepped["failed"] | (self._plant.k >= self.config.n_steps)
        for i in np.nonzero(resetting)[0]:
            self._reset_index(i)
        rewards[resetting] = 0.0
        terminated[resetting] = False
        truncated[resetting] = False
        if resetting.any():
            stepped["failed"] = stepped["failed"] & ~resetting
        infos = self._vector_info(stepped, resetting)
        self._autoreset = terminated | truncated
        return self._plant.observation(), rewards, terminated, truncated, infos
