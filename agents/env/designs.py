"""Agent designs: what the policy sees and what its output does to the coolant.

A design is one batched, stateful transform between the env's plain observation (measurement,
setpoint, last coolant; ``history=0``) and the policy: :meth:`Design.observe` turns an
observation into the policy's input, :meth:`Design.act` turns the policy's output (in
``[-1, 1]``) into the env's action. Its memory is one float64 array, one row per env, so the
same object serves training (:class:`~agents.env.vec_env.AlkylationSB3VecEnv`, one state for all
sub-envs) and deployment (:class:`~agents.files.policy.AgentPolicy`, the state carried in
``predict``'s ``state``). The design's name and settings go into the run's ``config.yml``, and
:func:`make_design` rebuilds it from them.

The designs (agents/README.md compares them):

``window``
    A window of the last ``history + 1`` observations, newest first; the action is the coolant
    itself. No integral action: a constant load leaves whatever offset the policy has learnt.
``incremental``
    The policy moves the coolant: ``u_k = u_{k-1} + du_max a_k`` from the coolant applied over
    the last interval (after saturation and rate limit: anti-windup), so integral action is in
    the structure. Its input is a window of errors ``y - T_ref`` and applied coolant moves, no
    absolute coolant, so the policy's zero can only be learnt at ``e = 0``.
``integral``
    The window plus the integral of the measured error, ``I += (y - T_ref) dt``, clamped to
    ``|I| <= i_max`` and frozen while the coolant sits at a bound that the error pushes against.
``residual``
    ``u = u_PI + scale a`` on the tuned observer-PI (:class:`baselines.controllers.ObserverPI`).
    Its observer is fed the coolant applied minus the residual, i.e. the PI's own share after
    saturation (``observer_input="pi_share"``): a constant residual then looks to the observer
    like a load, η̂ absorbs it and the loop is offset-free whatever the agent does at steady
    state. Fed the applied coolant (``"applied"``), a steady residual ``Δu`` leaves the offset
    ``e = -γ Δu / Kc`` (the observer's steady state, ``η̂ = γ (y - u) - θ (T_in - y)``, put into
    the control law gives ``γ (u_PI - u_obs) = Kc e``). ``tests/test_designs.py`` checks both.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from alkyl_gym.env import (
    MAX_HISTORY,
    OBS_LAST_COOLANT,
    TEMP_SCALE,
    EnvConfig,
    decode_observation,
)
from alkyl_gym.physics.params import DEFAULT_PARAMS, ReactorParams
from alkyl_gym.util import did_you_mean
from baselines.controllers import ObserverPI, nominal_heat_generation
from baselines.registry import tuned_defaults

#: Features per frame of the window: measurement, setpoint, last coolant (the env's first three).
FRAME_SIZE = 3
#: Bounds on the designs' settings, as a run's ``config.yml`` may hold them: a coolant move or a
#: residual at most the coolant's whole span, an integral of at most 1e6 K s, an integral scale
#: in 1e-3..1e6 K s (a scale of 1e-300 made the feature inf).
MAX_I = 1e6  # [K s]
#: The largest magnitude of a residual's observer-PI setting (its gains [1/s], times [s]).
MAX_BASE = 1e4
I_SCALE_RANGE = (1e-3, 1e6)  # [K s]


def _check_history(history: Any) -> int:
    if (
        isinstance(history, bool)
        or not isinstance(history, (int, np.integer))
        or not 0 <= history <= MAX_HISTORY
    ):
        raise ValueError(f"`history` must be an integer in 0..{MAX_HISTORY}, got {history!r}")
    return int(history)


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ValueError(f"`{name}` must be a positive number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    return v


def bounded(name: str, value: Any, low: float, high: float, unit: str = "") -> float:
    """``value`` as a float if it is a real number in ``low..high``, else a ValueError naming
    ``name``, the range and the value (a design setting, where it enters)."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not low <= value <= high
    ):
        where = f" [{unit}]" if unit else ""
        raise ValueError(f"`{name}` must be a number in {low:g}..{high:g}{where}, got {value!r}")
    return float(value)


def _push(frames: np.ndarray, frame: np.ndarray, fresh: np.ndarray) -> None:
    """Shift ``frames`` (N, H+1, F) by one, newest ``frame`` (N, F) first; fill ``fresh`` rows."""
    if frames.shape[1] > 1:
        frames[:, 1:] = frames[:, :-1].copy()
    frames[:, 0] = frame
    if fresh.any():
        frames[fresh] = frame[fresh][:, None, :]


class Design:
    """The base: a window of ``history + 1`` frames, newest first (the ``window`` design).

    Args:
        config: The env's config (interval, coolant bounds, action units).
        history: Older frames in the window.
        params: The nominal model the design may know (only ``residual`` reads it).
    """

    name: ClassVar[str] = "window"
    #: frame features of the window (subclasses may change what a frame holds)
    frame_size: ClassVar[int] = FRAME_SIZE

    def __init__(
        self,
        config: EnvConfig | None = None,
        history: int = 0,
        params: ReactorParams | None = None,
    ) -> None:
        self.config = config or EnvConfig()
        self.history = _check_history(history)
        self.params = params or DEFAULT_PARAMS

    # --- sizes -----------------------------------------------------------------------------
    @property
    def window_size(self) -> int:
        return (self.history + 1) * self.frame_size

    @property
    def n_extra(self) -> int:
        """Policy-input features after the window."""
        return 0

    @property
    def obs_size(self) -> int:
        return self.window_size + self.n_extra

    @property
    def state_width(self) -> int:
        """Columns of the state: the window, then the design's own memory."""
        return self.window_size + self.n_memory

    @property
    def n_memory(self) -> int:
        return 0

    def observation_space(self) -> spaces.Box:
        """The policy's input space (bounds from the env's observation where they are known)."""
        single = self.config.observation_space()
        if self.frame_size == FRAME_SIZE:
            low = np.tile(single.low[:FRAME_SIZE], self.history + 1)
            high = np.tile(single.high[:FRAME_SIZE], self.history + 1)
        else:
            low = np.full(self.window_size, -np.inf, dtype=np.float32)
            high = np.full(self.window_size, np.inf, dtype=np.float32)
        extra = np.full(self.n_extra, np.inf, dtype=np.float32)
        return spaces.Box(
            np.concatenate([low, -extra]).astype(np.float32),
            np.concatenate([high, extra]).astype(np.float32),
            dtype=np.float32,
        )

    def init_state(self, n: int) -> np.ndarray:
        return np.zeros((int(n), self.state_width))

    # --- the transform ---------------------------------------------------------------------
    def observe(
        self, state: np.ndarray, obs: np.ndarray, fresh: np.ndarray | None = None
    ) -> np.ndarray:
        """The policy's input (N, obs_size) float32 for the env's observations ``obs`` (N, >=3).

        Updates ``state`` (N, state_width) in place; rows in ``fresh`` (all if None) start an
        episode with this observation.
        """
        o = np.asarray(obs, dtype=np.float32).reshape(state.shape[0], -1)
        if o.shape[1] < FRAME_SIZE:
            raise ValueError(
                f"an observation needs at least {FRAME_SIZE} entries (measurement, setpoint, "
                f"last coolant), got shape {np.shape(obs)}"
            )
        o = o[:, :FRAME_SIZE]
        n = state.shape[0]
        fresh = np.ones(n, dtype=bool) if fresh is None else np.asarray(fresh, bool).reshape(n)
        frames = state[:, : self.window_size].reshape(n, self.history + 1, self.frame_size)
        memory = state[:, self.window_size :]
        frame, extra = self._observe(memory, o, fresh)
        _push(frames, frame, fresh)
        state[:, : self.window_size] = frames.reshape(n, self.window_size)
        window = state[:, : self.window_size].astype(np.float32)
        if extra is None:
            return window
        return np.concatenate([window, extra.astype(np.float32)], axis=1)

    def step_features(
        self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(the policy's input, the design state) for one ``predict`` call of a deployed policy,
        SB3's way: a ``state`` of another shape (or None) starts every row afresh, otherwise
        ``episode_start`` says which rows begin an episode. ``state`` is copied, not updated."""
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float32))
        n = obs.shape[0]
        if state is None or np.shape(state) != (n, self.state_width):
            state = self.init_state(n)
            fresh = np.ones(n, dtype=bool)
        else:
            state = np.array(state, dtype=np.float64)
            fresh = (
                np.zeros(n, dtype=bool)
                if episode_start is None
                else np.asarray(episode_start, dtype=bool).reshape(n)
            )
        return self.observe(state, obs, fresh), state

    def act(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The env's action (N, 1) float32 for the policy's output ``action`` (N, 1)."""
        a = np.asarray(action, dtype=np.float64).reshape(state.shape[0], -1)
        memory = state[:, self.window_size :]
        return np.asarray(self._act(memory, a), dtype=np.float32).reshape(state.shape[0], -1)

    def _observe(
        self, memory: np.ndarray, obs: np.ndarray, fresh: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(the newest frame (N, frame_size), the extra features or None); updates memory."""
        return obs.astype(np.float64), None

    def _act(self, memory: np.ndarray, action: np.ndarray) -> np.ndarray:
        return action

    def settings(self) -> dict[str, Any]:
        """The design's settings, as ``config.yml`` records them (``make_design`` reads them)."""
        return {}

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "history": self.history, **self.settings()}

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in self.describe().items())
        return f"{type(self).__name__}({fields})"


class IncrementalDesign(Design):
    """The policy moves the coolant by ``du_max a`` per interval (see the module docstring).

    Args:
        du_max: The largest move per interval [K].
    """

    name = "incremental"
    frame_size = 2  # error [K / TEMP_SCALE], applied coolant move [K / du_max]

    def __init__(
        self,
        config: EnvConfig | None = None,
        history: int = 0,
        params: ReactorParams | None = None,
        du_max: float = 2.0,
    ) -> None:
        super().__init__(config, history, params)
        self.du_max = _positive("du_max", du_max)
        bounded("du_max", du_max, 0.0, self.config.u_high - self.config.u_low, "K")

    @property
    def n_memory(self) -> int:
        return 1  # the coolant applied over the last interval [K]

    def _observe(
        self, memory: np.ndarray, obs: np.ndarray, fresh: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        view = decode_observation(obs, self.config)
        u = view.last_coolant
        prev = np.where(fresh, u, memory[:, 0])
        memory[:, 0] = u
        e = (view.measurement - view.setpoint) / TEMP_SCALE
        return np.stack([e, (u - prev) / self.du_max], axis=1), None

    def _act(self, memory: np.ndarray, action: np.ndarray) -> np.ndarray:
        c = self.config
        u = np.clip(
            memory[:, 0] + self.du_max * np.clip(action[:, 0], -1.0, 1.0), c.u_low, c.u_high
        )
        return c.coolant_to_action(u)

    def settings(self) -> dict[str, Any]:
        return {"du_max": self.du_max}


class IntegralDesign(Design):
    """The window plus the clamped integral of the error (see the module docstring).

    Args:
        i_max: Bound on ``|∫(y - T_ref) dt|`` [K s].
        i_scale: The feature is ``I / i_scale``.
    """

    name = "integral"

    def __init__(
        self,
        config: EnvConfig | None = None,
        history: int = 0,
        params: ReactorParams | None = None,
        i_max: float = 600.0,
        i_scale: float = 100.0,
    ) -> None:
        super().__init__(config, history, params)
        self.i_max = bounded("i_max", _positive("i_max", i_max), 0.0, MAX_I, "K s")
        self.i_scale = bounded("i_scale", i_scale, *I_SCALE_RANGE, "K s")

    @property
    def n_extra(self) -> int:
        return 1

    @property
    def n_memory(self) -> int:
        return 1  # the integral [K s]

    def _observe(
        self, memory: np.ndarray, obs: np.ndarray, fresh: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        c = self.config
        view = decode_observation(obs, c)
        e = view.measurement - view.setpoint
        u = view.last_coolant
        tol = 1e-3 * c.u_half
        # anti-windup: hold the integral while the coolant sits at the bound the error pushes on
        # (too hot wants colder coolant, so the lower bound; too cold, the upper)
        held = ((u <= c.u_low + tol) & (e > 0)) | ((u >= c.u_high - tol) & (e < 0))
        i = np.where(held, memory[:, 0], memory[:, 0] + e * c.dt)
        i = np.where(fresh, 0.0, np.clip(i, -self.i_max, self.i_max))
        memory[:, 0] = i
        return obs.astype(np.float64), (i / self.i_scale)[:, None]

    def settings(self) -> dict[str, Any]:
        return {"i_max": self.i_max, "i_scale": self.i_scale}


#: The observer-PI's inputs a residual design may feed it.
OBSERVER_INPUTS = ("pi_share", "applied")


class ResidualDesign(Design):
    """``u = u_PI + scale a`` on the observer-PI (see the module docstring).

    Args:
        scale: The largest residual [K].
        base: The observer-PI's settings (``Kc``, ``L``, ``eta_hat0``, ...); None: the tuned
            robust ``observer_pi`` of the leaderboard (``baselines/tuned.json``).
        observer_input: ``"pi_share"`` (the applied coolant minus the residual: offset-free) or
            ``"applied"`` (the naive residual: a steady offset ``-γ Δu / Kc``).
    """

    name = "residual"

    def __init__(
        self,
        config: EnvConfig | None = None,
        history: int = 0,
        params: ReactorParams | None = None,
        scale: float = 2.0,
        base: dict[str, Any] | None = None,
        observer_input: str = "pi_share",
    ) -> None:
        super().__init__(config, history, params)
        self.scale = _positive("scale", scale)
        bounded("scale", scale, 0.0, self.config.u_high - self.config.u_low, "K")
        if observer_input not in OBSERVER_INPUTS:
            raise ValueError(
                f"`observer_input` must be one of {OBSERVER_INPUTS}, got {observer_input!r}"
            )
        self.observer_input = observer_input
        self.base_settings = dict(tuned_defaults("observer_pi") if base is None else base)
        for key, value in self.base_settings.items():
            # the observer-PI's gains and times: finite is not enough (Kc = -1e300 made its
            # request, and so the design's feature, overflow)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                bounded(f"base.{key}", value, -MAX_BASE, MAX_BASE)
        self.pi = ObserverPI(config=self.config, params=self.params, **self.base_settings)
        self.eta_scale = abs(nominal_heat_generation(self.params)) or 1.0

    @property
    def n_extra(self) -> int:
        return 2  # the PI's request (in action units), η̂ / η_nominal

    @property
    def n_memory(self) -> int:
        return self.pi._width + 2  # the PI's state, its request [K], the last residual [K]

    def _observe(
        self, memory: np.ndarray, obs: np.ndarray, fresh: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        w = self.pi._width
        pi_obs = obs.astype(np.float64).copy()
        if self.observer_input == "pi_share":
            # the PI's own share of what was applied (after saturation and rate limit): the
            # residual then reaches the observer as a load, which η̂ absorbs
            residual = np.where(fresh, 0.0, memory[:, w + 1])
            pi_obs[:, OBS_LAST_COOLANT] -= residual / self.config.u_half
        _, pi_state = self.pi.predict(pi_obs, state=memory[:, :w], episode_start=fresh)
        memory[:, :w] = pi_state
        u_pi = pi_state[:, self.pi.U_REQUEST]
        memory[:, w] = u_pi
        c = self.config
        extra = np.stack(
            [(u_pi - c.u_mid) / c.u_half, pi_state[:, self.pi.ETA_HAT] / self.eta_scale], axis=1
        )
        return obs.astype(np.float64), extra

    def _act(self, memory: np.ndarray, action: np.ndarray) -> np.ndarray:
        w = self.pi._width
        residual = self.scale * np.clip(action[:, 0], -1.0, 1.0)
        memory[:, w + 1] = residual
        return self.config.coolant_to_action(memory[:, w] + residual)

    def settings(self) -> dict[str, Any]:
        return {
            "scale": self.scale,
            "base": {"policy": "observer_pi", **self.base_settings},
            "observer_input": self.observer_input,
        }


DESIGNS: dict[str, Callable[..., Design]] = {
    "window": Design,
    "incremental": IncrementalDesign,
    "integral": IntegralDesign,
    "residual": ResidualDesign,
}


def make_design(
    spec: str | dict[str, Any] | None = None,
    config: EnvConfig | None = None,
    history: int = 0,
    params: ReactorParams | None = None,
    **settings: Any,
) -> Design:
    """A design by name (``"residual"``) or from a recorded ``{"name": ..., **settings}``.

    Raises:
        ValueError: an unknown design or setting, naming what is known.
    """
    if spec is None:
        spec = "window"
    if isinstance(spec, dict):
        settings = {**{k: v for k, v in spec.items() if k not in ("name", "history")}, **settings}
        history = _check_history(spec.get("history", history))
        spec = str(spec.get("name", "window"))
    if spec not in DESIGNS:
        hint = did_you_mean(spec, DESIGNS)
        raise ValueError(f"unknown design {spec!r}{hint}; known: {', '.join(DESIGNS)}")
    factory = DESIGNS[spec]
    residual = isinstance(factory, type) and issubclass(factory, ResidualDesign)
    if residual and isinstance(settings.get("base"), dict):
        base = dict(settings["base"])
        if base.pop("policy", "observer_pi") != "observer_pi":
            raise ValueError(f"a residual's base must be the observer_pi, got {settings['base']!r}")
        settings["base"] = base
    try:
        return factory(config, history, params, **settings)
    except TypeError as exc:
        raise ValueError(
            f"design {spec!r} does not take these settings {settings!r}: {exc}"
        ) from exc


def design_action(design: Design, state: np.ndarray, env_action: np.ndarray) -> np.ndarray:
    """The design's action (N, 1) that reproduces ``env_action`` (N, 1), unclipped.

    Called after :meth:`Design.observe` of the same step (the design's state then holds the
    observer-PI's request, or the last applied coolant).
    """
    config = design.config
    u = config.action_to_coolant(env_action)
    memory = state[:, design.window_size :]
    if isinstance(design, ResidualDesign):
        return ((u - memory[:, design.pi._width]) / design.scale)[:, None]
    if isinstance(design, IncrementalDesign):
        return ((u - memory[:, 0]) / design.du_max)[:, None]
    return np.asarray(env_action, dtype=np.float64).reshape(-1, 1)


__all__ = [
    "DESIGNS",
    "FRAME_SIZE",
    "OBSERVER_INPUTS",
    "Design",
    "IncrementalDesign",
    "IntegralDesign",
    "ResidualDesign",
    "bounded",
    "design_action",
    "make_design",
]
