"""Alkylation-v1: temperature control of the H2SO4 alkylation CSTR as a Gymnasium environment.

:class:`AlkylationEnv` is a batch of one of :class:`~alkyl_gym.plant.PlantBatch`;
:class:`~alkyl_gym.vector.AlkylationVectorEnv` is a batch of N, so the two cannot drift apart.
The names users import from here keep working: the config and its spaces
(:mod:`alkyl_gym.config`), the observation codec (:mod:`alkyl_gym.observation`) and the vector
env are re-exported.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from alkyl_gym.config import (
    MAX_ACTION,
    MAX_BATCH_STEPS,
    MAX_EPISODE_STEPS,
    MAX_HISTORY,
    MAX_NUM_ENVS,
    OBS_HISTORY,
    OBS_LAST_COOLANT,
    OBS_MEASUREMENT,
    OBS_SETPOINT,
    OBS_TEMP_BOUND,
    PENALTIES,
    TEMP_CENTER,
    TEMP_SCALE,
    EnvConfig,
    coolant_requests,
    make_config,
    short_message,
)
from alkyl_gym.episode import Episode
from alkyl_gym.observation import ObservationView, decode_observation
from alkyl_gym.physics.model import SteadyStateError
from alkyl_gym.physics.params import ReactorParams
from alkyl_gym.plant import R_FAILED, R_TERMINATED, PlantBatch, nominal_params
from alkyl_gym.scenarios import Scenario, resolve_scenario

__all__ = [
    "MAX_ACTION",
    "MAX_BATCH_STEPS",
    "MAX_EPISODE_STEPS",
    "MAX_HISTORY",
    "MAX_NUM_ENVS",
    "OBS_HISTORY",
    "OBS_LAST_COOLANT",
    "OBS_MEASUREMENT",
    "OBS_SETPOINT",
    "OBS_TEMP_BOUND",
    "PENALTIES",
    "TEMP_CENTER",
    "TEMP_SCALE",
    "AlkylationEnv",
    "AlkylationVectorEnv",
    "EnvConfig",
    "ObservationView",
    "PlantBatch",
    "coolant_requests",
    "decode_observation",
    "nominal_params",
]


class AlkylationEnv(gym.Env):
    """Temperature control of a STRATCO H2SO4 alkylation reactor (isobutane + propylene).

    ## Description
    The plant is the 21-state model of the paper (docs/model.md): Langley–Pike kinetics
    (17 reactions, 20 species, Arrhenius), a mass-transfer-limited isobutane feed, and an energy
    balance with one lumped reaction enthalpy. The heat of reaction is what the controller does
    not know. Every ``dt`` = 10 s the agent sets the coolant temperature delivered to the
    jacket; the goal is to hold the reactor at its setpoint (283 K by default) within 1 K while
    the feed, the kinetics and the sensor misbehave as the scenario says.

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
    | 1 | setpoint T_ref for the coming interval | K | (T_ref − 283) / 10, clipped to ±10 |
    | 2 | coolant commanded over the last interval (after saturation and rate limit, before the refrigeration lag) | K | (u − 275.65) / 12.5 ∈ [−1, 1] |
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
    Truncation after ``episode_length`` = 3600 s (360 steps), by the env itself, so that it holds
    for any ``dt`` (``gymnasium.make``'s ``max_episode_steps`` may still cut it shorter). Termination when the true
    temperature leaves ``safe_band`` (263–303 K), with a penalty (in the reward and in
    ``info["penalty"]``) equal to the most that staying in the band could cost over the rest of
    the episode, so running away never pays, by construction. After step ``k`` it is
    ``Σ_{j=k}^{n_steps−1} dt · [max((lo − T_ref,j)², (hi − T_ref,j)²) + ρ (u_high − u_low)²]``:
    every remaining interval charged the band edge farther from its own setpoint and the
    largest coolant move. An integrator failure truncates with ``info["failure"]`` giving the
    reason.

    ## Info
    At reset and every step: ``state`` (the true 21-vector), ``params`` (the true plant parameters over the last interval, packed as ``ReactorParams.packed``: for privileged references only), ``temperature`` (true T, K),
    ``measurement`` (y, K), ``setpoint`` (T_ref for the coming interval, K), ``time`` (s),
    ``heat_generation`` (true η, K/s), ``coolant`` (mean delivered over the last interval, K),
    ``coolant_command`` (after saturation and rate limit, K), ``coolant_requested`` (K),
    ``saturated``, ``ise``, ``isc``, ``isec`` (``= ise + isc``), ``penalty`` (unscaled, K² s;
    ``reward = −(isec + penalty) / reward_scale``), ``cost`` (the constraint signal for safe
    RL: 1.0 when the sample ending the interval is more than 1 K from the setpoint reported with
    it, ``|temperature − setpoint| > 1``, else 0.0, and 0.0 at reset; an indicator, so that its
    sum over an episode counts the intervals outside the operating spec), ``scenario``; at reset also
    ``scenario_values`` (the drawn episode, enough to replay it), after a failure ``failure``.
    ``reset(options={"episode": Episode(...)})`` runs a given episode instead of drawing one.
    After ``terminated`` or ``truncated``, ``step`` raises ``RuntimeError`` until ``reset``.

    ## Arguments
    ``gymnasium.make("Alkylation-v1", scenario="nominal", split="train", render_mode=None,
    history=0, action_units="normalized", rho=0.1, reward_scale=10.0, safe_band=(263, 303),
    dt=10.0, episode_length=3600.0, u_low=263.15, u_high=288.15, penalty="bound",
    solver=SolverOptions())``,
    or ``config=EnvConfig(...)`` with the same fields; ``scenario`` is a family name, a
    :class:`~alkyl_gym.scenarios.Scenario` or a YAML/JSON path.

    ## Version History
    * v1: the termination penalty charges, for every remaining interval, the band edge farther
      from that interval's setpoint plus the largest coolant move (v0: the edge crossed, at the
      setpoint of termination, no move cost), so that it bounds every in-band continuation.
      ``Alkylation-v0`` stays registered: the same env with ``penalty="edge"``, so that what
      was made on v0 (the shipped agents, earlier leaderboards) reproduces.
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
        self.config = make_config(config, kwargs, type(self).__name__)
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
        self._u_mid, self._u_half = self.config.u_mid, self.config.u_half
        self._trace: list[tuple[float, float, float, float]] = []
        self.episode: Episode | None = None
        self._ended = ""  # "terminated" or "truncated" once the episode has ended

    @property
    def nominal_params(self) -> ReactorParams:
        """The model a controller may know: the scenario's nominal plant (before uncertainty)."""
        return nominal_params(self.scenario)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"`options` must be a dict or None, got {type(options).__name__}")
        episode = (options or {}).get("episode")
        if episode is not None and not isinstance(episode, Episode):
            raise ValueError(
                f'`options["episode"]` must be an Episode (e.g. Scenario.sample(...) or '
                f"episode_from_values(info['scenario_values'])), got {short_message(episode)}"
            )
        if episode is None:
            episode = self.scenario.sample(self.np_random, n_steps=self.config.n_steps, dt=self.dt)
        self.episode = episode
        self._ended = ""
        plant = self._plant
        try:
            plant.reset_one(0, episode)
        except SteadyStateError as err:
            # ranges that each pass their limit can together draw a plant without a steady
            # state at the drawn temperature: name the scenario and the seed that drew it
            raise SteadyStateError(
                f"scenario {episode.scenario!r}, seed {seed}: the drawn plant has no steady "
                f"state at the drawn initial temperature ({err}); its ranges admit such "
                "plants: narrow them, or skip the seed (the leaderboard does)"
            ) from None
        info = plant.info(0)
        info["scenario_values"] = dict(episode.values)
        self._trace = [(0.0, info["temperature"], info["setpoint"], info["coolant"])]
        return plant.obs[0].copy(), info

    def step(self, action):
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            # as the vector env does: the plant past the end is no episode (it went on
            # integrating, 305 -> 400 K over 200 more steps, every call accepted)
            raise RuntimeError(f"the episode has ended ({self._ended}): call reset() first")
        plant = self._plant
        cfg = self.config
        plant.step(coolant_requests(action, 1, cfg), checked=True)
        info = plant.info(0)
        rec = plant.rec[0]
        reward = -(info["isec"] + info["penalty"]) / cfg.reward_scale
        terminated = rec[R_TERMINATED] != 0.0
        failed = rec[R_FAILED] != 0.0
        # the env ends its episodes itself, at episode_length / dt (no fixed TimeLimit)
        truncated = failed or (not terminated and plant.k[0] >= cfg.n_steps)
        if failed:
            info["failure"] = plant.failure(0)
        if terminated or truncated:
            self._ended = "terminated" if terminated else "truncated"
        if self.render_mode is not None:
            self._trace.append(
                (info["time"], info["temperature"], info["setpoint"], info["coolant"])
            )
        return plant.obs[0].copy(), reward, bool(terminated), bool(truncated), info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from alkyl_gym.plotting import trend_image

        return trend_image(np.asarray(self._trace), self.config)


# the vector env is its own module (as Gymnasium keeps ``vector/`` apart); re-exported here
from alkyl_gym.vector import AlkylationVectorEnv  # noqa: E402
