"""The plant: N reactors with their episodes, advanced one control interval per call.

:class:`PlantBatch` holds the state, the actuator (saturation, rate limit, refrigeration lag),
the sensor (delay, noise), the costs and the info record of every reactor; :meth:`PlantBatch.step`
is one call of a compiled kernel (:func:`_step_plants`, or its threaded twin for a batch) that
updates them in place. Both envs are views of it (a batch of one, a batch of N), so they cannot
drift apart. The kernels and the column layouts of the arrays they index stay together here.
"""

from __future__ import annotations

import math
from typing import Any, cast

import numba as nb
import numpy as np

from alkyl_gym.config import BAND, PENALTIES, EnvConfig
from alkyl_gym.episode import Episode
from alkyl_gym.observation import encode_row
from alkyl_gym.physics import kernels as _k
from alkyl_gym.physics.integrator import STATUS_NAMES
from alkyl_gym.physics.kinetics import N_STATES, T_INDEX
from alkyl_gym.physics.model import coolant_for_temperature
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import DEFAULT_PARAMS, N_PARAMS, ReactorParams
from alkyl_gym.scenarios import Scenario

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
#: Columns of PlantBatch.rec, the latest info of each reactor; the first ones are info keys
#: (in this order), then three internal flags. Each column's index is derived from its key,
#: so the kernels write by name and the two cannot drift apart.
REC_KEYS = (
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
    "cost",
)
R_TEMPERATURE = REC_KEYS.index("temperature")
R_MEASUREMENT = REC_KEYS.index("measurement")
R_SETPOINT = REC_KEYS.index("setpoint")
R_TIME = REC_KEYS.index("time")
R_HEAT_GENERATION = REC_KEYS.index("heat_generation")
R_COOLANT = REC_KEYS.index("coolant")
R_COOLANT_COMMAND = REC_KEYS.index("coolant_command")
R_COOLANT_REQUESTED = REC_KEYS.index("coolant_requested")
R_SATURATED = REC_KEYS.index("saturated")
R_ISE = REC_KEYS.index("ise")
R_ISC = REC_KEYS.index("isc")
R_ISEC = REC_KEYS.index("isec")
R_PENALTY = REC_KEYS.index("penalty")
R_COST = REC_KEYS.index("cost")
#: internal flags after the info keys: episode terminated, integrator failed, its status code
R_TERMINATED, R_FAILED, R_STATUS = range(len(REC_KEYS), len(REC_KEYS) + 3)
N_REC = len(REC_KEYS) + 3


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
    for j in range(N_REC):
        r[j] = 0.0
    r[R_TEMPERATURE], r[R_MEASUREMENT], r[R_SETPOINT], r[R_HEAT_GENERATION] = T, y, sp, eta
    r[R_COOLANT], r[R_COOLANT_COMMAND], r[R_COOLANT_REQUESTED] = s[i, _S_UMEAN], u_prev, u_prev
    encode_row(i, y, sp, u_prev, y_hist, c[_C_UMID], c[_C_UHALF], obs)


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
        x[i],
        u_eff,
        p[i],
        dt,
        setpoint[i, min(kk, ns - 1)],
        c[_C_RTOL],
        c[_C_ATOL],
        s[i, _S_H],
        int(c[_C_MAXSTEPS]),
        out,
    )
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
    r[R_TEMPERATURE], r[R_MEASUREMENT], r[R_SETPOINT], r[R_TIME] = T, y, sp, kk * dt
    r[R_HEAT_GENERATION], r[R_COOLANT], r[R_COOLANT_COMMAND] = eta, u_eff, u_cmd
    r[R_COOLANT_REQUESTED], r[R_SATURATED] = u_req, 1.0 if u_sat != u_req else 0.0
    r[R_ISE], r[R_ISC], r[R_ISEC], r[R_PENALTY] = ise, isc, ise + isc, penalty
    # the safe-RL constraint signal: the sample that ends the interval outside ±BAND of the
    # setpoint reported with it (the leaderboard's "time in ±1 K" test, sample by sample)
    r[R_COST] = 1.0 if abs(T - sp) > BAND else 0.0
    r[R_TERMINATED], r[R_FAILED] = 1.0 if terminated else 0.0, 1.0 if failed else 0.0
    r[R_STATUS] = status
    encode_row(i, y, sp, u_cmd, y_hist, c[_C_UMID], c[_C_UHALF], obs)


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
        self.setpoint = np.full((n, ns), SETPOINT)
        self.noise = np.zeros((n, ns + 1))
        self.base_p = np.zeros((n, N_PARAMS))
        self._sched = np.zeros((1, 1, N_PARAMS))  # (n, ns, N_PARAMS) once an episode has one
        self.T_buffer = np.zeros((n, 1))  # true T samples, newest last (for the delay)
        self.y_hist = np.zeros((n, config.history))  # measurements before the current, newest first
        self._p = np.zeros((n, N_PARAMS))  # parameters over the last (or coming) interval
        self.rec = np.zeros((n, N_REC))
        self.obs = np.zeros((n, config.obs_size), dtype=np.float32)
        self._u = np.zeros(n)
        self._scenarios = np.array([""] * n, dtype=object)
        sv = config.solver
        self._c = np.array(
            [
                config.dt,
                config.u_low,
                config.u_high,
                config.u_mid,
                config.u_half,
                config.rho,
                *config.safe_band,
                sv.rtol,
                sv.atol,
                sv.max_steps,
                ns,
                PENALTIES.index(config.penalty),
            ],
            dtype=np.float64,
        )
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
            i,
            self.x,
            self.s,
            self.setpoint,
            self.noise,
            self.T_buffer,
            self.y_hist,
            self._p,
            self._c,
            self.rec,
            self.obs,
        )

    # --- step ----------------------------------------------------------------------------
    def step(self, u_request: np.ndarray, *, checked: bool = False) -> None:
        """Advance every reactor one interval with the requested coolants (N,) [K].

        The results are in :attr:`rec` (the info record), :attr:`obs` and the state arrays.
        ``checked``: the requests are already finite floats of shape (N,), as the envs'
        :func:`~alkyl_gym.config.coolant_requests` returns them, and are not checked again
        (the check costs about a fifth of a single env's step).

        Raises:
            ValueError: unchecked requests that are not N finite numbers.
        """
        if not checked:
            u = np.asarray(u_request, dtype=np.float64)
            if u.size != self.n or not np.isfinite(u).all():
                raise ValueError(
                    f"coolant requests must be {self.n} finite numbers [K], got {u_request!r}"
                )
            u_request = u.reshape(self.n)
        self._u[:] = u_request
        kernel = _step_plants if self._serial else _step_plants_parallel
        kernel(
            self._u,
            self.x,
            self.k,
            self.s,
            self.setpoint,
            self.noise,
            self.T_buffer,
            self.y_hist,
            self.base_p,
            self._sched,
            self._p,
            self._c,
            self.rec,
            self.obs,
        )

    # --- observation and info --------------------------------------------------------------
    def observation(self) -> np.ndarray:
        return self.obs.copy()

    def failed(self) -> np.ndarray:
        return self.rec[:, R_FAILED] != 0.0

    def failure(self, i: int) -> str:
        return f"integrator: {STATUS_NAMES[int(self.rec[i, R_STATUS])]}"

    def batch_info(self) -> dict[str, np.ndarray]:
        """The info fields as arrays over the batch (see :class:`AlkylationEnv`)."""
        info: dict[str, np.ndarray] = {"state": self.x.copy(), "params": self._p.copy()}
        cols = self.rec.T.copy()  # one copy, then contiguous rows
        for j, key in enumerate(REC_KEYS):
            info[key] = cols[j]
        info["saturated"] = cols[R_SATURATED] != 0.0
        return info

    def info(self, i: int) -> dict[str, Any]:
        """The info dict of reactor ``i`` (Python floats, the state as an array)."""
        d: dict[str, Any] = {"state": self.x[i].copy(), "params": self._p[i].copy()}
        vals = self.rec[i].tolist()
        d.update(zip(REC_KEYS, vals))
        d["saturated"] = vals[R_SATURATED] != 0.0
        d["scenario"] = cast(Episode, self.episodes[i]).scenario  # set by reset_one
        return d


def nominal_params(scenario: Scenario) -> ReactorParams:
    """The plant model a controller may know for ``scenario``: its nominal parameters.

    That is the model's defaults unless the scenario says otherwise (``nominal_params``), never the
    sampled uncertainty or disturbances.
    """
    p = getattr(scenario, "nominal_params", None)
    return p if isinstance(p, ReactorParams) else DEFAULT_PARAMS
