"""Alkylation-v1: temperature control of the H2SO4 alkylation CSTR as a Gymnasium environment.

The physics and its bookkeeping live in :class:`PlantBatch`, which advances N reactors at once
with the batched Rodas3 engine. :class:`AlkylationEnv` is a batch of one; :class:`AlkylationVectorEnv`
is a batch of N, so the two cannot drift apart.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any, cast

import gymnasium as gym
import numba as nb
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
        object.__setattr__(self, "history", _count("history", self.history, 0, MAX_HISTORY))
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
    a = np.asarray(action)
    if a.dtype.kind not in "fiu":
        raise ValueError(
            f"action must be real numbers (a float array), got {a.dtype} {_short(action)}"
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


def _short(x: object, n: int = 60) -> str:
    r = repr(x)
    return r if len(r) <= n else r[: n - 3] + "..."


def _count(name: str, v: object, lo: int, hi: int) -> int:
    """``v`` as an int in ``lo..hi`` (an integer type: not a bool, a float or a string)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral) or not lo <= v <= hi:  # type: ignore[operator]
        raise ValueError(f"`{name}` must be an integer in {lo}..{hi}, got {v!r}")
    return int(v)


def _is_real(v: object) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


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


# Columns of PlantBatch.s: the per-reactor scalars that the step kernel reads and updates.
(
    _S_UPREV,  # [K] command over the last interval (saturated, rate-limited)
    _S_UDEL,  # [K] coolant at the jacket (after the refrigeration lag)
    _S_UMEAN,  # [K] mean delivered coolant over the last interval
    _S_H,  # [s] integrator warm start
    _S_STEPMAX,  # [K] rate limit per interval
    _S_LAGDECAY,  # exp(-dt/tau), 0 without lag
    _S_LAGMEAN,  # tau/dt (1 - exp(-dt/tau)), 0 without lag
    _S_Y,  # [K] the current measurement
    _S_ETA,  # [K/s] true heat generation
    _S_DELAY,  # [samples] measurement delay
    _S_SCHED,  # 1 if the episode has a parameter schedule
) = range(11)
_N_S = 11
# Layout of the config vector that the kernel reads.
_C_DT, _C_ULOW, _C_UHIGH, _C_UMID, _C_UHALF, _C_RHO, _C_LO, _C_HI = range(8)
_C_RTOL, _C_ATOL, _C_MAXSTEPS, _C_NSTEPS, _C_PENALTY = range(8, 13)
#: Columns of PlantBatch.rec, the latest info of each reactor; the first ones are info keys.
_REC_KEYS = (
    "temperature",
    "measurement",
    "setpoint",
    "time",
    "heat_generation",
    "coolant",
    "coolant_command",
    "coolant_requested",
    "saturated",
    "ise",
    "isc",
    "isec",
    "penalty",
)
_R_SAT = _REC_KEYS.index("saturated")
_R_ISEC, _R_PENALTY = _REC_KEYS.index("isec"), _REC_KEYS.index("penalty")
_R_TERMINATED, _R_FAILED, _R_STATUS = range(len(_REC_KEYS), len(_REC_KEYS) + 3)
_N_REC = len(_REC_KEYS) + 3
#: The vector env's ``_key`` masks (every key is set for every env; ``_failure`` is its own).
_MASK_KEYS = tuple("_" + key for key in ("state", *_REC_KEYS, "scenario"))


@nb.njit(cache=True, nogil=True)
def _observe(i, y, sp, u_prev, y_hist, c, obs):
    """Row ``i`` of the observation (see the table of :class:`AlkylationEnv`)."""
    obs[i, OBS_MEASUREMENT] = min(
        max((y - TEMP_CENTER) / TEMP_SCALE, -OBS_TEMP_BOUND), OBS_TEMP_BOUND
    )
    obs[i, OBS_SETPOINT] = min(
        max((sp - TEMP_CENTER) / TEMP_SCALE, -OBS_TEMP_BOUND), OBS_TEMP_BOUND
    )
    obs[i, OBS_LAST_COOLANT] = (u_prev - c[_C_UMID]) / c[_C_UHALF]
    for j in range(y_hist.shape[1]):
        v = (y_hist[i, j] - TEMP_CENTER) / TEMP_SCALE
        obs[i, OBS_HISTORY + j] = min(max(v, -OBS_TEMP_BOUND), OBS_TEMP_BOUND)


@nb.njit(cache=True, nogil=True)
def _reset_row(i, x, s, setpoint, noise, T_buf, y_hist, p, c, rec, obs):
    """Measurement, heat generation, info record and observation of reactor ``i`` at t = 0."""
    T = x[i, T_INDEX]
    for j in range(T_buf.shape[1]):
        T_buf[i, j] = T
    y = T_buf[i, T_buf.shape[1] - 1 - int(s[i, _S_DELAY])] + noise[i, 0]
    s[i, _S_Y] = y
    for j in range(y_hist.shape[1]):
        y_hist[i, j] = y
    kbuf = np.empty(_k.NR)
    rbuf = np.empty(_k.NR)
    eta = _k.heat_generation(x[i], p[i], kbuf, rbuf)
    s[i, _S_ETA] = eta
    sp = setpoint[i, 0]
    u_prev = s[i, _S_UPREV]
    r = rec[i]
    r[0], r[1], r[2], r[3], r[4] = T, y, sp, 0.0, eta
    r[5], r[6], r[7] = s[i, _S_UMEAN], u_prev, u_prev
    for j in range(8, _N_REC):
        r[j] = 0.0
    _observe(i, y, sp, u_prev, y_hist, c, obs)


@nb.njit(cache=True, nogil=True)
def _step_row(i, u_req, x, k, s, setpoint, noise, T_buf, y_hist, base_p, sched, p, c, rec, obs):
    """One interval of reactor ``i``: saturation, rate limit, lag, integration, costs, sensor."""
    dt = c[_C_DT]
    ns = int(c[_C_NSTEPS])
    u_prev = s[i, _S_UPREV]
    u_sat = min(max(u_req, c[_C_ULOW]), c[_C_UHIGH])
    sm = s[i, _S_STEPMAX]
    u_cmd = min(max(u_sat, u_prev - sm), u_prev + sm)
    # first-order refrigeration lag: the integrator holds the lagged coolant's exact interval
    # mean (an approximation of the exponential approach within the interval; tau >= 10 s)
    gap = s[i, _S_UDEL] - u_cmd
    u_eff = u_cmd + gap * s[i, _S_LAGMEAN]
    s[i, _S_UDEL] = u_cmd + gap * s[i, _S_LAGDECAY]
    kk = k[i]
    if s[i, _S_SCHED] != 0.0:
        p[i, :] = sched[i, min(kk, ns - 1)]
    else:
        p[i, :] = base_p[i]
    out = np.empty(N_STATES + 1)
    status, _, _, h = _k.integrate(
        x[i], u_eff, p[i], dt, setpoint[i, min(kk, ns - 1)], c[_C_RTOL], c[_C_ATOL],
        s[i, _S_H], int(c[_C_MAXSTEPS]), out,
    )  # fmt: skip
    s[i, _S_H] = h
    failed = status != _k.OK
    for j in range(N_STATES):
        x[i, j] = out[j]
    ise = out[N_STATES]
    d = u_cmd - u_prev
    isc = c[_C_RHO] * d**2 * dt
    s[i, _S_UPREV] = u_cmd
    s[i, _S_UMEAN] = u_eff
    kk += 1
    k[i] = kk
    T = x[i, T_INDEX]
    lo, hi = c[_C_LO], c[_C_HI]
    low = T < lo
    terminated = (low or T > hi) and not failed
    sp = setpoint[i, min(kk, ns - 1)]
    penalty = 0.0
    if terminated and c[_C_PENALTY] == 1.0:
        # v0 (penalty="edge"): the edge crossed, at the setpoint of termination, no move cost
        edge = lo if low else hi
        penalty = max(ns - kk, 0) * dt * (edge - sp) ** 2
    elif terminated:
        # the most that staying in the band could still cost: for every remaining interval the
        # band edge farther from that interval's setpoint, plus the largest coolant move; so no
        # episode that stays in the band can cost more than running away (v1)
        move = c[_C_RHO] * (c[_C_UHIGH] - c[_C_ULOW]) ** 2
        for j in range(kk, ns):
            spj = setpoint[i, j]
            penalty += (max((lo - spj) ** 2, (hi - spj) ** 2) + move) * dt
    kbuf = np.empty(_k.NR)
    rbuf = np.empty(_k.NR)
    eta = _k.heat_generation(x[i], p[i], kbuf, rbuf)
    s[i, _S_ETA] = eta
    nb_ = T_buf.shape[1]
    for j in range(nb_ - 1):
        T_buf[i, j] = T_buf[i, j + 1]
    T_buf[i, nb_ - 1] = T
    nh = y_hist.shape[1]
    if nh:
        for j in range(nh - 1, 0, -1):
            y_hist[i, j] = y_hist[i, j - 1]
        y_hist[i, 0] = s[i, _S_Y]
    y = T_buf[i, nb_ - 1 - int(s[i, _S_DELAY])] + noise[i, min(kk, ns)]
    s[i, _S_Y] = y
    r = rec[i]
    r[0], r[1], r[2], r[3], r[4] = T, y, sp, kk * dt, eta
    r[5], r[6], r[7], r[8] = u_eff, u_cmd, u_req, 1.0 if u_sat != u_req else 0.0
    r[9], r[10], r[11], r[12] = ise, isc, ise + isc, penalty
    r[13], r[14], r[15] = 1.0 if terminated else 0.0, 1.0 if failed else 0.0, status
    _observe(i, y, sp, u_cmd, y_hist, c, obs)


@nb.njit(cache=True, nogil=True)
def _step_plants(U, X, K, S, SP, NOISE, TB, YH, BP, SCHED, P, C, REC, OBS):
    """:func:`_step_row` for every reactor, in this thread (the single env: no thread start-up)."""
    for i in range(X.shape[0]):
        _step_row(i, U[i], X, K, S, SP, NOISE, TB, YH, BP, SCHED, P, C, REC, OBS)


@nb.njit(cache=True, nogil=True, parallel=True)
def _step_plants_parallel(U, X, K, S, SP, NOISE, TB, YH, BP, SCHED, P, C, REC, OBS):
    """:func:`_step_row` for every reactor, the reactors spread over numba's threads."""
    for i in nb.prange(X.shape[0]):
        _step_row(i, U[i], X, K, S, SP, NOISE, TB, YH, BP, SCHED, P, C, REC, OBS)


class PlantBatch:
    """N reactors with their episodes: saturation, rate limit, refrigeration lag, delay, noise, costs.

    A step is one call of a compiled kernel (:func:`_step_plants`, or its threaded twin for a
    batch) that updates the state, the costs, the sensor buffers, the info record ``rec`` and
    the observation in place, so that ``step`` neither loops over reactors in Python nor
    allocates per reactor. The episodes' arrays are copied into batch arrays at reset.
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
        self.s = np.zeros((n, _N_S))
        self.s[:, _S_H] = config.dt
        self.s[:, _S_STEPMAX] = np.inf
        self.setpoint = np.full((n, ns), TEMP_CENTER)
        self.noise = np.zeros((n, ns + 1))
        self.base_p = np.zeros((n, N_PARAMS))
        self._sched = np.zeros((1, 1, N_PARAMS))  # (n, ns, N_PARAMS) once an episode has one
        self.T_buffer = np.zeros((n, 1))  # true T samples, newest last (for the delay)
        self.y_hist = np.zeros((n, config.history))  # measurements before the current, newest first
        self._p = np.zeros((n, N_PARAMS))  # parameters over the last (or coming) interval
        self.rec = np.zeros((n, _N_REC))
        self.obs = np.zeros((n, config.obs_size), dtype=np.float32)
        self._u = np.zeros(n)
        self._scenarios = np.array([""] * n, dtype=object)
        sv = config.solver
        self._c = np.array(
            [
                config.dt, config.u_low, config.u_high, config.u_mid, config.u_half, config.rho,
                *config.safe_band, sv.rtol, sv.atol, sv.max_steps, ns,
                PENALTIES.index(config.penalty),
            ],
            dtype=np.float64,
        )  # fmt: skip
        # a batch of one skips the thread pool; the kernels are looked up by name at each step
        # (so that pickles hold no compiled function)
        self._serial = n == 1
        if not self._serial:
            _k.prepare_parallel()

    # views of the per-reactor scalars, for readers of the plant
    u_prev = property(lambda self: self.s[:, _S_UPREV])
    u_delivered = property(lambda self: self.s[:, _S_UDEL])
    u_mean = property(lambda self: self.s[:, _S_UMEAN])
    h = property(lambda self: self.s[:, _S_H])
    y = property(lambda self: self.s[:, _S_Y])
    eta = property(lambda self: self.s[:, _S_ETA])
    delay = property(lambda self: self.s[:, _S_DELAY].astype(np.int64))

    # --- reset ---------------------------------------------------------------------------
    def reset_one(self, i: int, episode: Episode) -> None:
        cfg = self.config
        ns = cfg.n_steps
        if episode.n_steps < ns:
            raise ValueError(f"episode has {episode.n_steps} intervals, the env needs {ns}")
        if episode.initial_state is not None:
            x0 = episode.initial_state
            # Episode guarantees a coolant with an initial state, a temperature without one
            u0 = float(cast(float, episode.initial_coolant))
        else:
            u0, x0 = coolant_for_temperature(
                cast(float, episode.initial_temperature), episode.params
            )
        self.episodes[i] = episode
        self._scenarios[i] = episode.scenario
        self.x[i] = x0
        self.k[i] = 0
        u0 = min(max(u0, cfg.u_low), cfg.u_high)
        s = self.s[i]
        s[_S_UPREV] = s[_S_UDEL] = s[_S_UMEAN] = u0
        s[_S_H] = cfg.dt
        s[_S_STEPMAX] = episode.rate_limit * cfg.dt
        if episode.lag_tau > 0:
            decay = math.exp(-cfg.dt / episode.lag_tau)
            s[_S_LAGDECAY] = decay
            s[_S_LAGMEAN] = episode.lag_tau / cfg.dt * (1.0 - decay)
        else:
            s[_S_LAGDECAY] = s[_S_LAGMEAN] = 0.0
        s[_S_DELAY] = episode.delay
        self.setpoint[i] = episode.setpoint[:ns]
        if episode.noise is None:
            self.noise[i] = 0.0
        else:
            self.noise[i] = episode.noise[: ns + 1]
        self.base_p[i] = episode.params.packed
        if episode.schedule is not None:
            if self._sched.shape[1] != ns:
                self._sched = np.zeros((self.n, ns, N_PARAMS))
            self._sched[i] = episode.schedule[:ns]
            s[_S_SCHED] = 1.0
            self._p[i] = episode.schedule[0]
        else:
            s[_S_SCHED] = 0.0
            self._p[i] = self.base_p[i]
        need = episode.delay + 1
        if need > self.T_buffer.shape[1]:
            pad = np.repeat(self.T_buffer[:, :1], need - self.T_buffer.shape[1], axis=1)
            self.T_buffer = np.concatenate([pad, self.T_buffer], axis=1)
        _reset_row(
            i, self.x, self.s, self.setpoint, self.noise, self.T_buffer, self.y_hist, self._p,
            self._c, self.rec, self.obs,
        )  # fmt: skip

    def current_setpoint(self) -> np.ndarray:
        return self.setpoint[np.arange(self.n), np.minimum(self.k, self.config.n_steps - 1)]

    # --- step ----------------------------------------------------------------------------
    def step(self, u_request: np.ndarray) -> None:
        """Advance every reactor one interval with the requested coolants (N,) [K].

        The results are in :attr:`rec` (the info record), :attr:`obs` and the state arrays.
        """
        u = np.asarray(u_request, dtype=np.float64).reshape(self.n)
        if not np.isfinite(u).all():
            raise ValueError(f"coolant requests must be finite, got {u_request!r}")
        self._u[:] = u
        self._advance()

    def _advance(self) -> None:
        kernel = _step_plants if self._serial else _step_plants_parallel
        kernel(
            self._u, self.x, self.k, self.s, self.setpoint, self.noise, self.T_buffer,
            self.y_hist, self.base_p, self._sched, self._p, self._c, self.rec, self.obs,
        )  # fmt: skip

    # --- observation and info --------------------------------------------------------------
    def observation(self) -> np.ndarray:
        return self.obs.copy()

    def terminated(self) -> np.ndarray:
        return self.rec[:, _R_TERMINATED] != 0.0

    def failed(self) -> np.ndarray:
        return self.rec[:, _R_FAILED] != 0.0

    def failure(self, i: int) -> str:
        return f"integrator: {STATUS_NAMES[int(self.rec[i, _R_STATUS])]}"

    def batch_info(self) -> dict[str, np.ndarray]:
        """The info fields as arrays over the batch (see :class:`AlkylationEnv`)."""
        info: dict[str, np.ndarray] = {"state": self.x.copy(), "params": self._p.copy()}
        cols = self.rec.T.copy()  # one copy, then contiguous rows
        for j, key in enumerate(_REC_KEYS):
            info[key] = cols[j]
        info["saturated"] = cols[_R_SAT] != 0.0
        return info

    def info(self, i: int) -> dict[str, Any]:
        """The info dict of reactor ``i`` (Python floats, the state as an array)."""
        d: dict[str, Any] = {"state": self.x[i].copy(), "params": self._p[i].copy()}
        vals = self.rec[i].tolist()
        d.update(zip(_REC_KEYS, vals))
        d["saturated"] = vals[_R_SAT] != 0.0
        d["scenario"] = cast(Episode, self.episodes[i]).scenario  # set by reset_one
        return d


def nominal_params(scenario: Scenario) -> ReactorParams:
    """The plant model a controller may know for ``scenario``: its nominal parameters.

    That is the spec's defaults unless the scenario says otherwise (``nominal_params``), never the
    sampled uncertainty or disturbances.
    """
    p = getattr(scenario, "nominal_params", None)
    return p if isinstance(p, ReactorParams) else DEFAULT_PARAMS


def _make_config(config: EnvConfig | None, kwargs: dict[str, Any], owner: str) -> EnvConfig:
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
    ``reward = −(isec + penalty) / reward_scale``), ``scenario``; at reset also
    ``scenario_values`` (the drawn episode, enough to replay it), after a failure ``failure``.
    ``reset(options={"episode": Episode(...)})`` runs a given episode instead of drawing one.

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
        self.config = _make_config(config, kwargs, type(self).__name__)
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
                f"episode_from_values(info['scenario_values'])), got {_short(episode)}"
            )
        if episode is None:
            episode = self.scenario.sample(self.np_random, n_steps=self.config.n_steps, dt=self.dt)
        self.episode = episode
        plant = self._plant
        plant.reset_one(0, episode)
        info = plant.info(0)
        info["scenario_values"] = dict(episode.values)
        self._trace = [(0.0, info["temperature"], info["setpoint"], info["coolant"])]
        return plant.obs[0].copy(), info

    def step(self, action):
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        plant = self._plant
        cfg = self.config
        plant._u[0] = coolant_requests(action, 1, cfg)[0]
        plant._advance()
        info = plant.info(0)
        rec = plant.rec[0]
        reward = -(info["isec"] + info["penalty"]) / cfg.reward_scale
        terminated = rec[_R_TERMINATED] != 0.0
        failed = rec[_R_FAILED] != 0.0
        # the env ends its episodes itself, at episode_length / dt (no fixed TimeLimit)
        truncated = failed or (not terminated and plant.k[0] >= cfg.n_steps)
        if failed:
            info["failure"] = plant.failure(0)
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


_AUTORESET_MODES = tuple(gym.vector.AutoresetMode)


class AlkylationVectorEnv(gym.vector.VectorEnv):
    """N reactors stepped in one call of the batched engine, with Gymnasium's autoreset.

    ``gymnasium.make_vec("Alkylation-v1", num_envs=N, vectorization_mode="vector_entry_point")``.
    Sub-env ``i`` seeded with ``seed + i`` behaves exactly as ``AlkylationEnv`` reset with that seed.
    Episodes are truncated internally at ``episode_length``. ``autoreset_mode``: ``NEXT_STEP``
    (default: the step after an episode's end resets it) or ``SAME_STEP`` (the ending step
    returns the new episode's first observation, the last one in ``info["final_obs"]`` and its
    info in ``info["final_info"]``, as Gymnasium's own vector envs do) or ``DISABLED`` (no
    autoreset: ``reset(options={"reset_mask": mask})`` starts new episodes in the masked
    sub-envs, from their own RNG streams; stepping an ended sub-env raises; what TorchRL's
    ``GymWrapper`` prefers).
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
        autoreset_mode: gym.vector.AutoresetMode | str = gym.vector.AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        try:
            mode = gym.vector.AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in _AUTORESET_MODES:
            raise ValueError(
                f"`autoreset_mode` must be one of {', '.join(m.value for m in _AUTORESET_MODES)}, "
                f"got {autoreset_mode!r}"
            )
        self.config = _make_config(config, kwargs, type(self).__name__)
        if max_episode_steps is not None and max_episode_steps != self.config.n_steps:
            raise ValueError(
                f"`max_episode_steps` ({max_episode_steps}) must equal episode_length / dt "
                f"({self.config.n_steps}); set `episode_length` instead"
            )
        n = _count("num_envs", num_envs, 1, MAX_NUM_ENVS)
        if n * self.config.n_steps > MAX_BATCH_STEPS:
            raise ValueError(
                f"`num_envs` × intervals per episode must be at most {MAX_BATCH_STEPS:,}, got "
                f"{n} × {self.config.n_steps}: use fewer reactors or a shorter episode"
            )
        self.num_envs = int(n)
        self.scenario = resolve_scenario(scenario, split)
        self.dt = self.config.dt
        self.single_observation_space = self.config.observation_space()
        self.single_action_space = self.config.action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        # Gymnasium's own vector envs carry it as an attribute as well (TorchRL reads that)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self._plant = PlantBatch(self.num_envs, self.config)
        self._rngs: list[np.random.Generator] = []
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._ended = np.zeros(self.num_envs, dtype=bool)  # DISABLED: ended, not yet reset

    @property
    def nominal_params(self) -> ReactorParams:
        """The model a controller may know: the scenario's nominal plant (before uncertainty)."""
        return nominal_params(self.scenario)

    @property
    def episodes(self) -> list[Episode | None]:
        """The episode each sub-env is running (its drawn scenario instance)."""
        return list(self._plant.episodes)

    def _reset_index(self, i: int) -> None:
        ep = self.scenario.sample(self._rngs[i], n_steps=self.config.n_steps, dt=self.dt)
        self._plant.reset_one(i, ep)

    def reset_done(self, mask: np.ndarray) -> np.ndarray:
        """Reset the sub-envs in ``mask`` now (same-step autoreset), from their own RNG streams.

        For adapters with SB3's semantics (reset in the step that ended the episode): call it
        after a ``step`` whose ``terminated | truncated`` is ``mask``. Those sub-envs are then not
        reset again on the next step. Returns the batch observation.
        """
        mask = np.asarray(mask, dtype=bool).reshape(self.num_envs)
        if not self._rngs:
            raise RuntimeError("call reset() before reset_done()")
        for i in np.nonzero(mask)[0]:
            self._reset_index(int(i))
        self._autoreset[mask] = False
        return self._plant.observation()

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        mask = (options or {}).get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != bool or mask.shape != (self.num_envs,):
                raise ValueError(
                    f'`options["reset_mask"]` must be a bool array of shape ({self.num_envs},), '
                    f"got {mask.dtype} {mask.shape}"
                )
            if seed is not None:
                raise ValueError("give `seed` or `reset_mask`, not both")
            self.reset_done(mask)
            self._ended[mask] = False
            return self._plant.observation(), self._vector_info()
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, numbers.Integral):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            # a sequence: mypy does not narrow ``int`` out through ``numbers.Integral``
            seeds = list(cast("list[int]", seed))
            if len(seeds) != self.num_envs:
                raise ValueError(f"need {self.num_envs} seeds, got {len(seeds)}")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        for i in range(self.num_envs):
            self._reset_index(i)
        self._autoreset[:] = False
        self._ended[:] = False
        return self._plant.observation(), self._vector_info()

    def _vector_info(self) -> dict[str, Any]:
        """Gymnasium's vector info: arrays with ``_key`` masks (every key set for every env)."""
        plant = self._plant
        info: dict[str, Any] = plant.batch_info()
        info["scenario"] = plant._scenarios.copy()
        failed = plant.failed()
        if failed.any():
            info["failure"] = np.array(
                [plant.failure(i) if f else "" for i, f in enumerate(failed)], dtype=object
            )
            info["_failure"] = failed
        everywhere = np.ones(self.num_envs, dtype=bool)
        for key in _MASK_KEYS:
            info[key] = everywhere
        return info

    def step(self, actions):
        if not self._rngs:
            raise RuntimeError("call reset() before step()")
        plant = self._plant
        u_req = coolant_requests(actions, self.num_envs, self.config)
        if self._ended.any():
            raise RuntimeError(
                f"sub-envs {np.nonzero(self._ended)[0].tolist()} have ended: with autoreset_mode "
                "DISABLED, call reset(options={'reset_mask': mask}) first"
            )
        resetting = self._autoreset.copy()
        # envs that finished last step are reset now and not stepped (next-step autoreset); they
        # still pass through the batch with a dummy step whose results the reset overwrites
        plant._u[:] = np.where(resetting, plant.u_prev, u_req) if resetting.any() else u_req
        plant._advance()
        rec = plant.rec
        rewards = -(rec[:, _R_ISEC] + rec[:, _R_PENALTY]) / self.config.reward_scale
        terminated = rec[:, _R_TERMINATED] != 0.0
        truncated = (rec[:, _R_FAILED] != 0.0) | (plant.k >= self.config.n_steps)
        if resetting.any():
            for i in np.nonzero(resetting)[0]:
                self._reset_index(i)
            rewards[resetting] = 0.0
            terminated[resetting] = False
            truncated[resetting] = False
        done = terminated | truncated
        if self.autoreset_mode == gym.vector.AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_info = np.full(self.num_envs, None, dtype=object)
            for i in np.nonzero(done)[0]:
                final_obs[i] = plant.obs[i].copy()
                final_info[i] = plant.info(int(i))
                if rec[i, _R_FAILED] != 0.0:
                    final_info[i]["failure"] = plant.failure(int(i))
                self._reset_index(int(i))
            infos = self._vector_info()
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
            return plant.observation(), rewards, terminated, truncated, infos
        infos = self._vector_info()
        if self.autoreset_mode == gym.vector.AutoresetMode.NEXT_STEP:
            self._autoreset = done
        elif self.autoreset_mode == gym.vector.AutoresetMode.DISABLED:
            self._ended = done
        return plant.observation(), rewards, terminated, truncated, infos
