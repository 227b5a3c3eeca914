"""What the bound knows of an episode (the env's start, the full schedule), the simulation of a
command sequence at the collocation times (the warm start), and the replay through the env that
every reported value is."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from alkyl_gym.env import AlkylationEnv, AlkylationVectorEnv, EnvConfig
from alkyl_gym.episode import Episode
from alkyl_gym.evaluation import rollout
from alkyl_gym.physics import kernels as _k
from alkyl_gym.physics.kinetics import N_STATES
from alkyl_gym.scenarios import Scenario
from baselines.registry import make_policy


class BoundError(RuntimeError):
    """The optimal-control problem of an episode could not be solved to the required accuracy."""


@dataclass(frozen=True)
class EpisodeData:
    """What the bound knows of an episode: the env's start and the episode's full schedule."""

    scenario: Scenario
    seed: int
    episode: Episode
    x0: np.ndarray  # (21,) true state at t = 0
    u0: float  # [K] coolant applied before t = 0 (clipped to the bounds, as the env does)
    config: EnvConfig


def _env(scenario: Scenario, config: EnvConfig) -> AlkylationEnv:
    return AlkylationEnv(
        scenario=scenario, config=dataclasses.replace(config, action_units="kelvin")
    )


def episode_data(scenario: Scenario, seed: int, config: EnvConfig | None = None) -> EpisodeData:
    """The episode the env runs for ``seed`` (its start read from the env's own reset)."""
    config = config or EnvConfig()
    env = _env(scenario, config)
    _, info = env.reset(seed=int(seed))
    assert env.episode is not None
    return EpisodeData(
        scenario,
        int(seed),
        env.episode,
        np.asarray(info["state"]),
        float(info["coolant_command"]),
        config,
    )


def lag(data: EpisodeData) -> tuple[float, float]:
    tau, dt = data.episode.lag_tau, data.config.dt
    if tau > 0:
        decay = math.exp(-dt / tau)
        return decay, tau / dt * (1.0 - decay)
    return 0.0, 0.0


def interval_params(data: EpisodeData) -> np.ndarray:
    n = data.config.n_steps
    return np.array([data.episode.packed_params(k) for k in range(n)])


def simulate_points(data: EpisodeData, u: np.ndarray, tau: np.ndarray, elements: int) -> np.ndarray:
    """States (n_el·d, 21) at the collocation times of command sequence ``u`` (N,), by the env's
    integrator (the warm start: a feasible trajectory of the true plant)."""
    cfg = data.config
    n = cfg.n_steps
    decay, lagmean = lag(data)
    P = interval_params(data)
    sv = cfg.solver
    h = cfg.dt / elements
    times = np.concatenate([[0.0], tau]) * h
    x = data.x0.copy()
    v = data.u0
    out = np.empty(N_STATES + 1)
    pts = []
    step0 = cfg.dt
    for k in range(n):
        ue = u[k] + (v - u[k]) * lagmean
        v = u[k] + (v - u[k]) * decay
        for _ in range(elements):
            for m in range(len(tau)):
                span = times[m + 1] - times[m]
                status, _, _, step0 = _k.integrate(
                    x,
                    float(ue),
                    P[k],
                    float(span),
                    0.0,
                    sv.rtol,
                    sv.atol,
                    min(step0, span),
                    sv.max_steps,
                    out,
                )
                if status != _k.OK:
                    raise BoundError(
                        f"warm start: the integrator failed ({_k.STATUS_NAMES[status]}) at "
                        f"interval {k}"
                    )
                x = out[:N_STATES].copy()
                pts.append(x)
    return np.array(pts)


def replay(data: EpisodeData, coolant: np.ndarray) -> dict[str, Any]:
    """Run ``coolant`` (N requests [K]) through ``Alkylation-v1`` on the episode: its ISEC as the
    leaderboard scores it (Σ isec + Σ penalty), and the trajectory (true T and delivered coolant,
    t = 0 first)."""
    env = _env(data.scenario, data.config)
    _, info = env.reset(seed=data.seed)
    T = [info["temperature"]]
    delivered = [info["coolant"]]
    total = 0.0
    terminated = failed = False
    for u in np.asarray(coolant, dtype=np.float64):
        _, _, terminated, truncated, info = env.step(np.array([u]))
        total += info["isec"] + info["penalty"]
        T.append(info["temperature"])
        delivered.append(info["coolant"])
        failed = "failure" in info
        if terminated or truncated:
            break
    return {
        "isec": float(total),
        "terminated": bool(terminated),
        "failed": bool(failed),
        "temperature": np.array(T),
        "coolant": np.array(delivered),
        "setpoint": np.asarray(data.episode.setpoint[: data.config.n_steps]),
    }


def start_sequence(data: EpisodeData, name: str) -> np.ndarray:
    """The commands (N,) [K] that ``name`` applies on the episode: a registered baseline's
    ``coolant_command`` trace (after saturation and rate limit), or ``"constant"`` (u0 held)."""
    n = data.config.n_steps
    if name == "constant":
        return np.full(n, data.u0)

    env = AlkylationVectorEnv(num_envs=1, scenario=data.scenario, config=data.config)
    policy = make_policy(name, env)
    tr = rollout(policy, seeds=[data.seed], env=env)
    u = tr.traces["coolant_command"][0]
    m = int(tr.length[0])
    return np.concatenate([u[:m], np.full(n - m, u[m - 1])])
