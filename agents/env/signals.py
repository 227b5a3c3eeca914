"""The privileged signals: what the true plant tells a privileged critic during training.

With the PPO hyperparameter ``privileged_critic: true`` the training env
(:class:`~agents.env.vec_env.AlkylationSB3VecEnv`) appends :data:`SIGNALS` to every observation
row, after the design's features; the asymmetric actor-critic that reads them is
:mod:`agents.files.privileged`.

The privileged signals, each O(1), from the env's ``info`` (the true plant, over the interval
just simulated) and the nominal model of the scenario (what a controller may know):

==================  =========================================================================
``temperature``     the true temperature error ``(T − T_ref) / TEMP_SCALE`` (no noise, no
                    measurement delay)
``heat_generation`` the true heat generation over the nominal plant's at the setpoint, ``η / η_nom``
``coolant_lag``     the coolant delivered to the jacket minus the command, over ``TEMP_SCALE``
                    (non-zero only under a refrigeration lag)
``theta`` …         the interval's plant parameters relative to the nominal ones,
``kLaV``            ``p / p_nom − 1``: ``theta``, ``x12_in``, ``x_h``, ``HX`` (the feed and the
                    acid: load disturbances), ``beta``, ``gamma``, ``kLaV`` (the uncertain
                    enthalpy, jacket and mass transfer); ``T_in`` as ``(T_in − T_in,nom) /
                    TEMP_SCALE``
``kinetics``        the mean over the reactions of ``ln(k_j / k_j,nom)`` at the setpoint
                    temperature, ``k_j = A_j exp(−E_j / (R T_ref))``: one number for the
                    uncertain kinetics (17 factors and 17 shifts)
==================  =========================================================================

Left out: the 21 concentrations of ``info["state"]`` (their effect on the energy balance is
``η``, which is in), and ``Kd``, ``Ha`` (no scenario family varies them).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from alkyl_gym.env import TEMP_SCALE
from alkyl_gym.physics.kinetics import R_GAS
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import (
    DEFAULT_PARAMS,
    P_A,
    P_BETA,
    P_E,
    P_GAMMA,
    P_HX,
    P_KLAV,
    P_THETA,
    P_TIN,
    P_X12IN,
    P_XH,
    ReactorParams,
)
from baselines.controllers import nominal_heat_generation

#: The relative parameters, by name and column of ``ReactorParams.packed``.
RELATIVE_PARAMS: dict[str, int] = {
    "theta": P_THETA,
    "x12_in": P_X12IN,
    "x_h": P_XH,
    "HX": P_HX,
    "beta": P_BETA,
    "gamma": P_GAMMA,
    "kLaV": P_KLAV,
}
#: The privileged columns, in order (the module docstring says what each is).
SIGNALS: tuple[str, ...] = (
    "temperature",
    "heat_generation",
    "coolant_lag",
    *RELATIVE_PARAMS,
    "T_in",
    "kinetics",
)
#: The info keys the signals are computed from: what a deployed policy must never need.
INFO_KEYS: tuple[str, ...] = (
    "temperature",
    "setpoint",
    "heat_generation",
    "coolant",
    "coolant_command",
    "params",
)


class PrivilegedSignals:
    """The privileged columns of a batch of reactors of one scenario, from the env's info.

    Args:
        nominal: The scenario's nominal plant (what a controller may know), the reference of
            every relative signal.
    """

    def __init__(self, nominal: ReactorParams = DEFAULT_PARAMS) -> None:
        p = nominal.packed
        self.eta_nom = abs(nominal_heat_generation(nominal)) or 1.0
        default = DEFAULT_PARAMS.packed
        cols = list(RELATIVE_PARAMS.values())
        # a concentration may be 0 in a scenario file's nominal plant: then relative to the default
        self.scale = np.where(p[cols] > 0, p[cols], default[cols])
        self.p_nom = p[cols].copy()
        self.T_in_nom = float(p[P_TIN])
        self.log_k_nom = self._log_k(p[None, :])

    @staticmethod
    def _log_k(params: np.ndarray) -> np.ndarray:
        """``ln k_j`` at the setpoint temperature, (N, reactions)."""
        return np.log(params[:, P_A:P_E]) - params[:, P_E:] / (R_GAS * SETPOINT)

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        """The (N, len(SIGNALS)) float32 signals of the N reactors whose batch info is ``info``.

        Raises:
            KeyError: ``info`` lacks a key of :data:`INFO_KEYS` (a stripped info).
            ValueError: a signal is not finite (the env never reports a NaN; this says if it did).
        """
        missing = [k for k in INFO_KEYS if k not in info]
        if missing:
            raise KeyError(
                f"the privileged signals need info keys {missing}: not in {sorted(info)}"
            )
        params = np.atleast_2d(np.asarray(info["params"], dtype=np.float64))
        T, sp = np.asarray(info["temperature"], float), np.asarray(info["setpoint"], float)
        eta = np.asarray(info["heat_generation"], float)
        lag = np.asarray(info["coolant"], float) - np.asarray(info["coolant_command"], float)
        cols = list(RELATIVE_PARAMS.values())
        out = np.column_stack(
            [
                (T - sp) / TEMP_SCALE,
                eta / self.eta_nom,
                lag / TEMP_SCALE,
                (params[:, cols] - self.p_nom) / self.scale,
                (params[:, P_TIN] - self.T_in_nom) / TEMP_SCALE,
                np.mean(self._log_k(params) - self.log_k_nom, axis=1),
            ]
        )
        if not np.all(np.isfinite(out)):
            bad = sorted({SIGNALS[j] for j in np.nonzero(~np.isfinite(out))[1]})
            raise ValueError(f"privileged signals {bad} are not finite")
        return out.astype(np.float32)


__all__ = ["INFO_KEYS", "RELATIVE_PARAMS", "SIGNALS", "PrivilegedSignals"]
