"""The behaviour policies that record the offline datasets (:mod:`agents.offline.datasets`):
the plant's historian under the tuned observer-PI, PRBS step tests on it, the NMPC, random moves.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.util import did_you_mean

#: The kinds of dataset, each recorded by its behaviour policy (:func:`behaviour_policy`).
KINDS = ("historian", "step-tests", "expert", "random")

#: The step test's PRBS: amplitude range [K] and hold times [intervals] between switches.
PRBS_AMPLITUDE = (0.5, 1.5)
PRBS_HOLD = (3, 12)


class StepTestPolicy:
    """The observer-PI with a PRBS test signal added to its request (see the module docstring).

    The PI's observer is fed its own share of the applied coolant (the residual design's
    ``pi_share``), so the loop is the :class:`~agents.env.designs.ResidualDesign` with the test
    signal as its residual; the signal of each episode is drawn from its own seed.
    """

    uses_info = False

    def __init__(self, env: AlkylationVectorEnv, seeds: Sequence[int]) -> None:
        from agents.env.designs import ResidualDesign

        amp_hi = PRBS_AMPLITUDE[1]
        self.design = ResidualDesign(env.config, 0, scale=amp_hi)
        n_steps = env.config.n_steps
        self.signal = np.zeros((len(seeds), n_steps))
        for i, seed in enumerate(seeds):
            rng = np.random.default_rng([int(seed), 1])
            amp = rng.uniform(*PRBS_AMPLITUDE)
            sign = rng.choice([-1.0, 1.0])
            k = 0
            while k < n_steps:
                hold = int(rng.integers(PRBS_HOLD[0], PRBS_HOLD[1] + 1))
                self.signal[i, k : k + hold] = sign * amp
                sign = -sign
                k += hold
        self.t = 0

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        obs = np.atleast_2d(observation)
        if state is None:
            state = self.design.init_state(obs.shape[0])
            self.t = 0
        self.design.observe(state, obs, episode_start)
        residual = self.signal[:, min(self.t, self.signal.shape[1] - 1)]
        self.t += 1
        return self.design.act(state, (residual / self.design.scale)[:, None]), state


class RandomPolicy:
    """A uniformly random action each interval, from each episode's own seed."""

    uses_info = False

    def __init__(self, seeds: Sequence[int]) -> None:
        self.rngs = [np.random.default_rng([int(s), 2]) for s in seeds]

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        return np.array([[rng.uniform(-1.0, 1.0)] for rng in self.rngs], dtype=np.float32), None


def behaviour_policy(kind: str, env: AlkylationVectorEnv, seeds: Sequence[int]) -> Any:
    """The policy that produces ``kind``'s episodes on ``env`` (one sub-env per seed);
    ValueError for a kind that is not one of :data:`KINDS`."""
    from baselines.registry import make_policy

    if kind not in KINDS:
        hint = did_you_mean(kind, KINDS)
        raise ValueError(f"unknown dataset kind {kind!r}{hint}; known: {', '.join(KINDS)}")
    if kind == "historian":
        return make_policy("observer_pi", env)
    if kind == "step-tests":
        return StepTestPolicy(env, seeds)
    if kind == "expert":
        return make_policy("nmpc", env)
    return RandomPolicy(seeds)
