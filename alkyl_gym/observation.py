"""The observation codec: what an observation row holds and how it reads in kelvin.

The layout is :mod:`alkyl_gym.config`'s ``OBS_*`` indices; :func:`encode_row` writes a row
inside the plant's compiled step, :func:`decode_observation` turns rows back into physical
units for a controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from alkyl_gym.config import (
    OBS_HISTORY,
    OBS_LAST_COOLANT,
    OBS_MEASUREMENT,
    OBS_SETPOINT,
    OBS_TEMP_BOUND,
    TEMP_CENTER,
    TEMP_SCALE,
    EnvConfig,
)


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


@nb.njit(cache=True, nogil=True)
def encode_row(i, y, sp, u_prev, y_hist, u_mid, u_half, obs):
    """Row ``i`` of the observation (see the table of :class:`~alkyl_gym.env.AlkylationEnv`):
    measurement ``y`` and setpoint ``sp`` [K], the last coolant command ``u_prev`` [K] scaled
    by the coolant range's midpoint ``u_mid`` and half-width ``u_half``, the past measurements."""
    obs[i, OBS_MEASUREMENT] = min(
        max((y - TEMP_CENTER) / TEMP_SCALE, -OBS_TEMP_BOUND), OBS_TEMP_BOUND
    )
    obs[i, OBS_SETPOINT] = min(
        max((sp - TEMP_CENTER) / TEMP_SCALE, -OBS_TEMP_BOUND), OBS_TEMP_BOUND
    )
    obs[i, OBS_LAST_COOLANT] = (u_prev - u_mid) / u_half
    for j in range(y_hist.shape[1]):
        v = (y_hist[i, j] - TEMP_CENTER) / TEMP_SCALE
        obs[i, OBS_HISTORY + j] = min(max(v, -OBS_TEMP_BOUND), OBS_TEMP_BOUND)
