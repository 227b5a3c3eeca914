"""The ``physical`` design: the estimator's features with its filter configured, for every env
the policy is deployed on, from that env's declared properties (as the ``nmpc`` does).

**The** ``physical`` **design** (:class:`PhysicalDesign`) is the ``estimator`` design whose
extended Kalman filter is configured, for every env the policy is deployed on, from that env's
*declared* properties, exactly as the non-privileged ``nmpc`` configures its own
(:meth:`baselines.nmpc.NMPC.resolve_delay` and friends): the delay in the model is the middle
of the scenario's declared delay range, the lag the middle of its declared lag range. The
policy also reads those declarations. :meth:`PhysicalDesign.for_env` builds the configured
copy; :meth:`agents.files.policy.AgentPolicy.for_env` hands it on, and
:func:`alkyl_gym.evaluation.rollout` calls it before the first step, so validation, the
leaderboard and ``evaluate.py`` all deploy the configured policy. What ``for_env`` reads:
the scenario's declared ranges (``delay``, ``lag_tau``, ``rate_limit``, ``noise_std``: their
support, never the episode's draws), the env's config (interval, coolant bounds: the action
map and the observer-PI's clamp) and the nominal plant (``env.nominal_params``). Nothing of
the episode: no true state, no true parameters, no future disturbance
(``tests/test_challenger_physical.py`` scrambles those and gets the same actions).

The feature vector (``obs_size = 3 (history + 1) + 2 + 4 + 4``), in order:

====================  ===================================================================
columns               what
====================  ===================================================================
``3 (history + 1)``   the window, newest first: measurement, setpoint, applied coolant (the
                      env's own scaling; the setpoint as known so far)
1                     the observer-PI's request, in action units
1                     the observer-PI's η̂ over the nominal η at the setpoint
1                     ``(T̂ − T_ref) / TEMP_SCALE``: the EKF's present temperature error (ahead
                      of a delayed measurement, behind a lagged coolant)
1                     ``d̂ / η_nom``: the EKF's heat-generation offset
1                     ``η̂ / η_nom``: the EKF's heat generation
1                     ``σ_d / η_nom``: the EKF's standard deviation of ``d``
1                     declared delay (the middle of the range, as the NMPC's) / 8 samples
1                     declared lag (the middle) / 120 s
1                     declared rate limit: ``0.05 K/s / r_low`` (the lower end, as the
                      NMPC's), 0 where none is declared
1                     declared sensor noise (the middle of the range) / 0.3 K
====================  ===================================================================
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.env.designs import DESIGNS, bounded
from agents.env.features import EstimatorDesign
from alkyl_gym.scenarios import Scenario
from alkyl_gym.scenarios.spec import MAX_NOISE_STD

#: Scales of the declared features: the ends of the distribution's ranges.
DELAY_SCALE = 8.0  # [samples]
LAG_SCALE = 120.0  # [s]
RATE_SCALE = 0.05  # [K/s]: the slowest declared valve reads 1
NOISE_SCALE = 0.3  # [K]
#: The declared rate limit the design takes [K/s] (its feature is RATE_SCALE / rate_limit).
RATE_LIMIT_RANGE = (1e-6, 1e6)


# --- what a plant declares -----------------------------------------------------------------
def declared_properties(env: Any) -> dict[str, Any]:
    """The declared ``delay`` [samples], ``lag_tau`` [s], ``rate_limit`` [K/s or None] and
    ``noise_std`` [K] of ``env``'s scenario, resolved as the ``nmpc`` resolves them (the middle
    of the declared delay and lag ranges, the lower end of the rate limit's), and the noise's
    middle. ``env`` may also be the Scenario itself; an env without a scenario (or None)
    declares nothing: 0, 0, None, 0."""
    from baselines.nmpc import NMPC, declared_support

    scenario = (
        env
        if isinstance(env, Scenario)
        else getattr(getattr(env, "unwrapped", env), "scenario", None)
    )
    noise = declared_support(scenario, "noise_std")
    return {
        "delay": NMPC.resolve_delay("declared", scenario),
        "lag_tau": float(NMPC.resolve_lag("declared", scenario)),
        "rate_limit": NMPC.resolve_rate("declared", scenario),
        "noise_std": 0.0 if noise is None else 0.5 * (noise[0] + noise[1]),
    }


class PhysicalDesign(EstimatorDesign):
    """The estimator design configured from the env's declarations (see the module docstring).

    Args:
        config, history, params, scale, base, observer_input, q_T, q_d, r, bank: as
            :class:`~agents.env.features.EstimatorDesign` (the EKF's noise settings default to the
            tuned ``nmpc``'s, so that the estimate is the teacher's own).
        delay, lag_tau: the declared delay [samples] and lag [s] the filter assumes (set by
            :meth:`for_env`; the defaults are a plant that declares none).
        rate_limit: the declared rate limit's lower end [K/s], None for none.
        noise_std: the declared sensor noise [K].
    """

    name = "physical"
    #: declared features after the estimator's: delay, lag, rate limit, noise
    N_DECLARED = 4

    def __init__(
        self,
        *args: Any,
        rate_limit: float | None = None,
        noise_std: float = 0.0,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)  # the estimator's settings, as it takes them
        if rate_limit is not None:
            bounded("rate_limit", rate_limit, *RATE_LIMIT_RANGE, "K/s")
        bounded("noise_std", noise_std, 0.0, MAX_NOISE_STD, "K")
        self.rate_limit = None if rate_limit is None else float(rate_limit)
        self.noise_std = float(noise_std)
        self.declared_row = np.array(
            [
                self.ekf_settings["delay"] / DELAY_SCALE,
                self.ekf_settings["lag_tau"] / LAG_SCALE,
                0.0 if self.rate_limit is None else RATE_SCALE / self.rate_limit,
                self.noise_std / NOISE_SCALE,
            ]
        )

    @property
    def n_extra(self) -> int:
        return super().n_extra + self.N_DECLARED

    def _observe(
        self, memory: np.ndarray, obs: np.ndarray, fresh: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        frame, extra = super()._observe(memory, obs, fresh)
        assert extra is not None
        declared = np.broadcast_to(self.declared_row, (extra.shape[0], self.N_DECLARED))
        return frame, np.concatenate([extra, declared], axis=1)

    def settings(self) -> dict[str, Any]:
        return {**super().settings(), "rate_limit": self.rate_limit, "noise_std": self.noise_std}

    def for_env(self, env: Any) -> PhysicalDesign:
        """This design configured for ``env``: its config, nominal plant and declarations."""
        from baselines.controllers import resolve_env

        config, params = resolve_env(env, None, None)
        settings = {
            k: v for k, v in self.settings().items() if k not in ("history", "bank")
        }  # delay, lag_tau, rate_limit, noise_std are replaced below
        settings.update(declared_properties(env))
        if self.bank:
            settings["bank"] = [dict(b) for b in self.bank]
        if isinstance(settings.get("base"), dict):
            settings["base"] = {k: v for k, v in settings["base"].items() if k != "policy"}
        return PhysicalDesign(config, self.history, params, **settings)


DESIGNS["physical"] = PhysicalDesign
