"""The control problem's settings and spaces: :class:`EnvConfig`, the observation layout and
the action rule (:func:`coolant_requests`) that both envs apply.

Not the plant's parameters: those are :class:`~alkyl_gym.physics.params.ReactorParams`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from alkyl_gym.physics.integrator import SolverOptions
from alkyl_gym.physics.operating import COOLANT_BOUNDS, SAFE_BAND, SETPOINT
from alkyl_gym.yaml_io import one_line, short_repr

#: Observations scale temperatures as (T - TEMP_CENTER) / TEMP_SCALE.
TEMP_CENTER = SETPOINT  # [K] the nominal setpoint
TEMP_SCALE = 10.0  # [K]
#: Scaled temperatures are clipped to this magnitude (a band of 183–383 K).
OBS_TEMP_BOUND = 10.0
#: Observation layout (indices); entries beyond ``OBS_HISTORY`` are past measurements, newest first.
OBS_MEASUREMENT, OBS_SETPOINT, OBS_LAST_COOLANT, OBS_HISTORY = 0, 1, 2, 3
#: Upper limits on sizes, so that a typo fails at once with a message instead of exhausting the
#: memory: past measurements in the observation (1000 = 2.8 h at dt = 10 s), control intervals
#: per episode (100,000 = 11.6 days at 10 s, or 36 ms steps over an hour), reactors per batch,
#: and reactors × intervals per batch (the per-step setpoint and noise arrays of the batch).
MAX_HISTORY = 1000
MAX_EPISODE_STEPS = 100_000
MAX_NUM_ENVS = 100_000
MAX_BATCH_STEPS = 4_000_000
#: Termination penalties (``EnvConfig.penalty``): v1's default first, then v0's.
PENALTIES = ("bound", "edge")
#: [K] the operating spec |T − T_ref| <= BAND: ``info["cost"]`` is 1 outside it, and the
#: leaderboard's "time in ±1 K" and episode violation rate count it
BAND = 1.0
#: Bounds that keep every cost finite: the coolant bounds and the safe band are temperatures
#: [K] in 0..MAX_TEMPERATURE (u_low = -1e308, u_high = 1e308 once gave NaN at the first step),
#: rho at most MAX_RHO (rho = 1e308 gave a reward of -inf), the reward scale within its bounds
#: [K² s], the control interval at most MAX_DT [s] (a day).
MAX_TEMPERATURE = 1000.0
MAX_RHO = 1e6
MIN_REWARD_SCALE, MAX_REWARD_SCALE = 1e-6, 1e12
MAX_DT = 86400.0


@dataclass(frozen=True)
class EnvConfig:
    """Settings of the control problem (not of the plant: those are :class:`ReactorParams`)."""

    dt: float = 10.0  # [s] control interval
    episode_length: float = 3600.0  # [s]
    u_low: float = COOLANT_BOUNDS[0]  # [K] coolant bounds (refrigerant −10 to +15 °C)
    u_high: float = COOLANT_BOUNDS[1]  # [K]
    rho: float = 0.1  # [-] weight of the control moves in ISEC
    reward_scale: float = 10.0  # [K² s] reward = −ISEC increment / reward_scale
    safe_band: tuple[float, float] = SAFE_BAND  # [K] leaving it terminates the episode
    history: int = 0  # past measurements appended to the observation
    action_units: str = "normalized"  # or "kelvin"
    #: termination penalty: "bound" (v1: bounds every in-band continuation) or "edge" (v0's:
    #: the edge crossed, at the setpoint of termination, no move cost; kept so v0 reproduces)
    penalty: str = "bound"
    solver: SolverOptions = field(default_factory=SolverOptions)

    def __post_init__(self) -> None:
        for name in ("dt", "episode_length", "u_low", "u_high", "rho", "reward_scale"):
            v = getattr(self, name)
            if not _is_real(v):
                raise ValueError(f"`{name}` must be a real number, got {v!r}")
        band = self.safe_band
        if (
            isinstance(band, (str, bytes))
            or not isinstance(band, (tuple, list, np.ndarray))
            or len(band) != 2
            or not all(_is_real(v) for v in band)
        ):
            raise ValueError(f"`safe_band` must be (low, high) in K, got {band!r}")
        object.__setattr__(self, "safe_band", (float(band[0]), float(band[1])))
        if not isinstance(self.solver, SolverOptions):
            raise ValueError(f"`solver` must be a SolverOptions, got {self.solver!r}")
        for name in ("dt", "episode_length", "reward_scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"`{name}` must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.rho) and 0 <= self.rho <= MAX_RHO):
            raise ValueError(f"`rho` must be in 0..{MAX_RHO:g}, got {self.rho!r}")
        if not MIN_REWARD_SCALE <= self.reward_scale <= MAX_REWARD_SCALE:
            raise ValueError(
                f"`reward_scale` must be in {MIN_REWARD_SCALE:g}..{MAX_REWARD_SCALE:g} K² s, "
                f"got {self.reward_scale!r}"
            )
        if not (
            math.isfinite(self.u_low) and math.isfinite(self.u_high) and self.u_low < self.u_high
        ):
            raise ValueError(
                f"coolant bounds must satisfy u_low < u_high, got {self.u_low!r}, {self.u_high!r}"
            )
        if not (0 < self.u_low and self.u_high <= MAX_TEMPERATURE):
            raise ValueError(
                f"coolant bounds must lie in 0..{MAX_TEMPERATURE:g} K, got {self.u_low!r}, "
                f"{self.u_high!r}"
            )
        lo, hi = self.safe_band
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(
                f"`safe_band` must be (low, high) with low < high, got {self.safe_band!r}"
            )
        if not (0 < lo and hi <= MAX_TEMPERATURE):
            raise ValueError(
                f"`safe_band` must lie in 0..{MAX_TEMPERATURE:g} K, got {self.safe_band!r}"
            )

        object.__setattr__(self, "history", count_arg("history", self.history, 0, MAX_HISTORY))
        if self.action_units not in ("normalized", "kelvin"):
            raise ValueError(
                f"`action_units` must be 'normalized' or 'kelvin', got {self.action_units!r}"
            )
        if self.penalty not in PENALTIES:
            raise ValueError(f"`penalty` must be one of {PENALTIES}, got {self.penalty!r}")
        steps = self.episode_length / self.dt
        if steps > MAX_EPISODE_STEPS + 0.5:
            raise ValueError(
                f"`episode_length` / `dt` must be at most {MAX_EPISODE_STEPS:,} intervals, got "
                f"{self.episode_length!r} / {self.dt!r} = {steps:,.0f}"
            )
        if self.dt > MAX_DT:
            raise ValueError(f"`dt` must be at most {MAX_DT:g} s (a day), got {self.dt!r}")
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
            # float32 bounds inside [u_low, u_high], so that a request at the bound is not
            # reported as saturated (float32(263.15) is 263.1499939)
            low, high = np.float32(self.u_low), np.float32(self.u_high)
            if float(low) < self.u_low:
                low = np.nextafter(low, np.float32(np.inf))
            if float(high) > self.u_high:
                high = np.nextafter(high, np.float32(-np.inf))
            return spaces.Box(low, high, shape=(1,), dtype=np.float32)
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


#: Actions are read as at most this magnitude (in the action's units) before they are mapped
#: to a coolant request: any finite action saturates, none overflows to an infinite request.
MAX_ACTION = 1e30


def coolant_requests(action: Any, n: int, config: EnvConfig) -> np.ndarray:
    """The coolant requests [K] (n,) of a batch of ``n`` actions: the one rule of both envs.

    An action is a real number per reactor (a float or integer array of ``n`` values, shape
    ``(n,)`` or ``(n, 1)``; for ``n = 1`` also a plain number). Every finite value is accepted and
    saturated at the coolant bounds; NaN, ±inf, strings, booleans, complex and object arrays
    raise ``ValueError``.
    """
    if (
        n == 1
        and type(action) is np.ndarray
        and action.size == 1
        and action.ndim <= 2
        and action.dtype.kind == "f"
    ):
        # the single env's usual action, one float in an array: the rule below in plain floats
        # (the same value to the bit; the whole env step 1.3–1.5x faster, BENCHMARKS.md)
        v = float(action.reshape(-1)[0])
        if not math.isfinite(v):
            raise ValueError(f"action must be finite, got {v!r}")
        v = min(max(v, -MAX_ACTION), MAX_ACTION)
        return np.array(
            [v if config.action_units == "kelvin" else config.u_mid + config.u_half * v]
        )
    a = np.asarray(action)
    if a.dtype.kind not in "fiu":
        raise ValueError(
            f"action must be real numbers (a float array), got {a.dtype} {short_message(action)}"
        )
    if a.size != n or (a.ndim > 1 and a.shape[-1] != 1) or a.ndim > 2:
        want = "one number" if n == 1 else f"shape ({n}, 1) or ({n},)"
        raise ValueError(f"action must be {want}, got shape {a.shape}")
    a = a.astype(np.float64).reshape(n)
    bad = ~np.isfinite(a)
    if bad.any():
        where = "" if n == 1 else f" at {np.nonzero(bad)[0].tolist()}"
        raise ValueError(f"action must be finite, got {float(a[bad][0])!r}{where}")
    a = np.clip(a, -MAX_ACTION, MAX_ACTION)
    return a if config.action_units == "kelvin" else config.u_mid + config.u_half * a


def short_message(x: object, n: int = 60) -> str:
    """A bounded one-line repr for a message (an object array's repr spans lines)."""
    return one_line(short_repr(x, n))


def count_arg(name: str, v: object, lo: int, hi: int) -> int:
    """``v`` as an int in ``lo..hi`` (an integer type: not a bool, a float or a string)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral) or not lo <= v <= hi:  # type: ignore[operator]
        raise ValueError(f"`{name}` must be an integer in {lo}..{hi}, got {v!r}")
    return int(v)


def _is_real(v: object) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def make_config(config: EnvConfig | None, kwargs: dict[str, Any], owner: str) -> EnvConfig:
    """``config`` (default ``EnvConfig()``) with the fields of ``kwargs`` replaced, for the
    constructor of ``owner`` (named in the error for an unknown keyword)."""
    if config is not None and not isinstance(config, EnvConfig):
        raise ValueError(f"`config` must be an EnvConfig, got {type(config).__name__}")
    base = config or EnvConfig()
    if kwargs:
        unknown = [k for k in kwargs if k not in EnvConfig.__dataclass_fields__]
        if unknown:
            # Python's own wording first: clients such as TorchRL parse it to drop an argument
            more = f" (and {', '.join(map(repr, unknown[1:]))})" if len(unknown) > 1 else ""
            raise TypeError(
                f"{owner}.__init__() got an unexpected keyword argument {unknown[0]!r}{more}; "
                f"known: {', '.join(sorted(EnvConfig.__dataclass_fields__))} and scenario, "
                "split, render_mode, config"
            )
        base = EnvConfig(**{**base.__dict__, **kwargs})
    return base
