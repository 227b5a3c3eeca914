"""Estimator features: the agent reads what the NMPC's extended Kalman filter estimates.

The ``estimator`` design is the ``residual`` design (``u = u_PI + scale a`` on the tuned
observer-PI, offset-free) whose input also holds the state estimate of the NMPC's EKF
(:class:`baselines.estimation.EKF` on the reduced energy balance), run on the same
observation stream as the NMPC runs it: at each step the filter is propagated over the last
interval with the coolant the observation reports as applied, then corrected with the
measurement. Nothing else is read: no ``info``, no true state, no plant parameters, so the
deployed policy knows exactly what the non-privileged ``nmpc`` knows (with the same filter
settings; ``tests/test_features.py`` checks the estimate against the NMPC's own, step by
step, on an env whose info has been stripped of every privileged key).

The four features after the residual design's window and extras:

- ``(T̂ − T_ref) / TEMP_SCALE``: the filtered temperature error (with a delay, the estimate of
  the present temperature, ahead of the delayed measurement);
- ``d̂ / η_nom``: the offset of the heat generation from the nominal plant's quasi-steady one,
  which absorbs every steady model error (load, kinetics, fouling, inlet temperature);
- ``η̂ / η_nom`` with ``η̂ = η_ss(T̂) + d̂``: the estimated heat generation;
- ``σ_d / η_nom``: the filter's standard deviation of ``d``, how far the estimate is trusted.

``η_nom`` is the nominal heat generation at the setpoint. The filter's settings
(``q_T``, ``q_d``, ``r``, ``delay``, ``lag_tau``) are design settings recorded in the run's
``config.yml``; the defaults are the tuned NMPC's (``baselines/tuned.json``) without a
delay or lag, since the design does not see the scenario's declarations.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.env.designs import DESIGNS, ResidualDesign, bounded
from alkyl_gym.env import TEMP_SCALE, EnvConfig, decode_observation
from alkyl_gym.physics.params import ReactorParams
from alkyl_gym.scenarios.spec import MAX_DELAY, MAX_LAG_TAU
from alkyl_gym.yaml_io import short_repr
from baselines.registry import tuned_defaults

if TYPE_CHECKING:
    from baselines.estimation import EKF, ReducedModel

#: The EKF's settings the design takes, with the NMPC's own defaults where tuned.json has none.
EKF_DEFAULTS: dict[str, float] = {"q_T": 0.01, "q_d": 1e-4, "r": 0.1}
#: Bounds on the filter's settings: its noise variances, and at most this many filters in a
#: bank (each is stepped at every step). The delay and lag are bounded as a scenario's are
#: (a delay of 2000 samples once cost 0.6 s a step).
NOISE_RANGE = (1e-12, 1e6)
MAX_BANK = 8


def ekf_defaults() -> dict[str, float]:
    """The EKF settings of the tuned ``nmpc`` (``baselines/tuned.json``), else its defaults."""
    tuned = tuned_defaults("nmpc")
    return {k: float(tuned.get(k, v)) for k, v in EKF_DEFAULTS.items()}


class EstimatorDesign(ResidualDesign):
    """The residual design plus the NMPC's EKF estimate (see the module docstring).

    Args:
        scale, base, observer_input: as :class:`~agents.env.designs.ResidualDesign`.
        q_T, q_d, r: the EKF's noise settings (None: the tuned NMPC's).
        delay: the measurement delay the filter assumes [samples].
        lag_tau: the refrigeration lag the filter assumes [s].
        bank: further filters on the same stream, each a mapping of the noise settings it
            changes (``{"q_d": 1e-3}``: one that tracks the heat generation 10x faster); each
            adds its own four features. A bank lets the policy read what differently tuned
            filters make of the same measurements (a fast one after a load step, a cautious
            one under noise) instead of one compromise.
    """

    name = "estimator"
    #: features per filter after the residual design's: T̂ error, d̂, η̂, σ_d
    N_ESTIMATE = 4

    def __init__(
        self,
        config: EnvConfig | None = None,
        history: int = 0,
        params: ReactorParams | None = None,
        scale: float = 2.0,
        base: dict[str, Any] | None = None,
        observer_input: str = "pi_share",
        q_T: float | None = None,
        q_d: float | None = None,
        r: float | None = None,
        delay: int = 0,
        lag_tau: float = 0.0,
        bank: list[dict[str, float]] | None = None,
    ) -> None:
        super().__init__(config, history, params, scale, base, observer_input)
        noise = ekf_defaults()
        for key, value in (("q_T", q_T), ("q_d", q_d), ("r", r)):
            if value is not None:
                noise[key] = bounded(key, value, *NOISE_RANGE)
        if (
            isinstance(delay, bool)
            or not isinstance(delay, (int, np.integer))
            or not 0 <= delay <= MAX_DELAY
        ):
            raise ValueError(
                f"`delay` must be an integer in 0..{MAX_DELAY} [samples], got {delay!r}"
            )
        if isinstance(lag_tau, bool) or not (
            isinstance(lag_tau, (int, float))
            and math.isfinite(lag_tau)
            and 0 <= lag_tau <= MAX_LAG_TAU
        ):
            raise ValueError(
                f"`lag_tau` must be a number in 0..{MAX_LAG_TAU:g} [s], got {lag_tau!r}"
            )
        self.ekf_settings: dict[str, Any] = {
            **noise,
            "delay": int(delay),
            "lag_tau": float(lag_tau),
        }
        # CasADi (the extra [optimal]) only when the design is built: `import agents` needs none
        from baselines.estimation import EKF, ReducedModel, lag_coefficients

        self.model: ReducedModel = ReducedModel(self.params, self.config.dt)
        lag = lag_coefficients(float(lag_tau), self.config.dt)
        self.ekf: EKF = EKF(self.model, int(delay), lag, **noise)
        if bank is not None and (not isinstance(bank, (list, tuple)) or len(bank) > MAX_BANK):
            raise ValueError(
                f"`bank` must be a list of at most {MAX_BANK} filter settings, got {short_repr(bank)}"
            )
        self.bank: list[dict[str, float]] = []
        self.ekfs: list[EKF] = [self.ekf]
        for k, extra in enumerate(bank or []):
            if not isinstance(extra, dict) or not extra or set(extra) - set(EKF_DEFAULTS):
                raise ValueError(
                    f"`bank[{k}]` must map some of {sorted(EKF_DEFAULTS)} to numbers, got {extra!r}"
                )
            settings = {
                key: bounded(f"bank[{k}].{key}", v, *NOISE_RANGE) for key, v in extra.items()
            }
            self.bank.append(settings)
            self.ekfs.append(EKF(self.model, int(delay), lag, **{**noise, **settings}))
        if self.bank:
            self.ekf_settings["bank"] = [dict(b) for b in self.bank]

    @property
    def n_extra(self) -> int:
        return super().n_extra + self.N_ESTIMATE * len(self.ekfs)

    @property
    def n_memory(self) -> int:
        return super().n_memory + sum(e.width for e in self.ekfs)

    def _observe(
        self, memory: np.ndarray, obs: np.ndarray, fresh: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        frame, extra = super()._observe(memory, obs, fresh)
        view = decode_observation(obs, self.config)
        s = self.eta_scale
        assert extra is not None  # the residual design always has its two extras
        parts = [extra]
        start = super().n_memory
        for ekf in self.ekfs:
            # each filter's rows are a column block of the memory (a view: updated in place)
            rows = memory[:, start : start + ekf.width]
            start += ekf.width
            estimate = self.estimate(rows, view.measurement, view.last_coolant, fresh, ekf)
            T_hat, d_hat, var_d = estimate[:, 0], estimate[:, 1], estimate[:, 2]
            eta_hat = self.model.eta_ss(T_hat) + d_hat
            parts.append(
                np.stack(
                    [
                        (T_hat - view.setpoint) / TEMP_SCALE,
                        d_hat / s,
                        eta_hat / s,
                        np.sqrt(np.maximum(var_d, 0.0)) / s,
                    ],
                    axis=1,
                )
            )
        return frame, np.concatenate(parts, axis=1)

    def estimate(
        self,
        rows: np.ndarray,
        y: np.ndarray,
        u: np.ndarray,
        fresh: np.ndarray,
        ekf: EKF | None = None,
    ) -> np.ndarray:
        """``(T̂, d̂, var d)`` per env after the measurement ``y`` with ``u`` applied before it.

        ``rows`` (N, ekf.width) is the filter's state, updated in place as the NMPC updates
        its own (:meth:`baselines.nmpc.NMPC._estimate`): a fresh row starts at ``T = y``,
        ``d = 0``; every other row is propagated with ``u`` and then corrected. A non-finite
        result keeps the row's previous estimate, as the NMPC does. ``ekf``: which of the
        bank's filters (default: the first, the NMPC's).
        """
        ekf = self.ekf if ekf is None else ekf
        nz = ekf.n_z
        q = self.model.nominal.vector()
        fresh = np.asarray(fresh, dtype=bool)
        keep = rows.copy()
        for i in np.flatnonzero(fresh):
            ekf.init(rows[i], float(y[i]), float(u[i]))
            keep[i] = rows[i]
        # every row at once (EKF.predict_batch / correct_batch: the same arithmetic as the
        # NMPC's row-by-row filter, checked to 1e-12 by tests/test_features.py)
        old = ~fresh
        if old.any():
            part = rows[old]
            ekf.predict_batch(part, np.asarray(u, dtype=np.float64)[old], q)
            rows[old] = part
        ekf.correct_batch(rows, np.asarray(y, dtype=np.float64))
        bad = ~np.all(np.isfinite(rows), axis=1)
        rows[bad] = keep[bad]
        # P is row-major after z: P[1, 1] (the variance of d) sits at nz + nz + 1
        return np.stack([rows[:, 0], rows[:, 1], rows[:, nz + nz + 1]], axis=1)

    def settings(self) -> dict[str, Any]:
        return {**super().settings(), **self.ekf_settings}


# joins the designs by name (``agents/__init__.py`` imports this module, so that every
# ``make_design`` sees it; ``designs`` cannot import it back without a cycle)
DESIGNS["estimator"] = EstimatorDesign

__all__ = ["EKF_DEFAULTS", "MAX_BANK", "NOISE_RANGE", "EstimatorDesign", "ekf_defaults"]
