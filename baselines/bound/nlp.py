"""The bound's NLP: the settings, direct collocation on the 21-state model (built once per
episode length and discretisation, the episode's data as parameters), its initial point from a
start's trajectory, its scaling and its bounds."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from alkyl_gym.physics import kernels as _k
from alkyl_gym.physics.kinetics import N_STATES, T_INDEX
from alkyl_gym.physics.params import N_PARAMS
from baselines.bound.episode import EpisodeData, interval_params, lag, simulate_points
from baselines.bound.model import T_OFFSET, T_SCALE, casadi_rhs, nominal_scales, radau


@dataclass(frozen=True)
class BoundSettings:
    """Discretisation and solver settings of the bound (their hash keys the reference cache)."""

    degree: int = 3  # Radau IIA collocation points per element
    elements: int = 1  # finite elements per control interval
    tol: float = 1e-8  # IPOPT's (scaled) optimality tolerance
    # IPOPT iterations per start: the converged solves take 4–15; a start that has not
    # converged by then is abandoned (one iteration costs 0.3–2 s)
    max_iter: int = 80
    multistart: bool = True  # the further STARTS when the observer-PI's does not converge
    linear_solver: str = "mumps"  # IPOPT's sparse linear solver ("mumps" or "spral")

    def __post_init__(self) -> None:
        for name in ("degree", "elements", "max_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"`{name}` must be a positive integer, got {v!r}")
        if self.linear_solver not in ("mumps", "spral"):
            raise ValueError(
                f"`linear_solver` must be 'mumps' or 'spral', got {self.linear_solver!r}"
            )
        if not (math.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"`tol` must be finite and > 0, got {self.tol!r}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def sha256(self) -> str:
        """A short hash of the settings and the method's version."""
        blob = json.dumps({"method": METHOD_VERSION, **self.to_dict()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


#: Bumped whenever the formulation changes what the bound returns (invalidates cached results).
#: Not bumped when the states came to be scaled by each start's own trajectory
#: (:func:`episode_scales`) and the further starts became a fallback: on the 26 seeds that both
#: solved (``nominal``'s first 20, 6 of ``stress``) the two give the same ISEC to 2.4e-13
#: relative; they differ only where the nominal scaling failed (``stress``, ``shifted``), whose
#: entries were recorded as failed and are recomputed (``--retry-failed``).
METHOD_VERSION = 1


@dataclass
class Problem:
    """A built NLP for one (n_steps, dt, settings): the solver and how to pack its data."""

    solver: Any
    n_steps: int
    dt: float
    settings: BoundSettings
    n_w: int
    n_g: int
    tau: np.ndarray
    build_s: float


def layout(settings: BoundSettings, n_steps: int) -> dict[str, Any]:
    d, ne = settings.degree, settings.elements
    n_el = n_steps * ne
    n_z = n_el * d * N_STATES
    return {"n_el": n_el, "n_z": n_z, "u": n_z, "v": n_z + n_steps, "n_w": n_z + 2 * n_steps}


def _element(settings: BoundSettings, dt: float) -> Any:
    """One collocation element as a CasADi function: from the scaled start ``z0``, the scaled
    points ``Z``, the held coolant, the parameters and the setpoint, the scaled defects and the
    element's ISE."""
    import casadi as ca

    d, nx = settings.degree, N_STATES
    _, C, B = radau(d)
    off = np.zeros(nx)
    off[T_INDEX] = T_OFFSET
    h = dt / settings.elements
    # the episode's state scales and collocation-row scales (NLP parameters: episode_scales)
    s = ca.SX.sym("s", nx)
    row = ca.SX.sym("row", nx)
    z0 = ca.SX.sym("z0", nx)
    Z = ca.SX.sym("Z", nx, d)
    ue = ca.SX.sym("ue")
    pp = ca.SX.sym("p", N_PARAMS)
    sp = ca.SX.sym("sp")
    xs = [off + s * z0] + [off + s * Z[:, m] for m in range(d)]
    defects = []
    ise = 0
    for m in range(d):
        xdot = casadi_rhs(xs[m + 1], ue, pp)
        acc = 0
        for j in range(d + 1):
            acc = acc + C[j, m] * xs[j]
        defects.append((acc - h * xdot) / row)
        ise = ise + h * B[m] * (xs[m + 1][T_INDEX] - sp) ** 2
    return ca.Function("element", [z0, Z, ue, pp, sp, s, row], [ca.vertcat(*defects), ise])


def _ipopt_options(settings: BoundSettings) -> dict[str, Any]:
    """IPOPT's options for the bound's NLP."""
    return {
        "ipopt.tol": settings.tol,
        "ipopt.max_iter": settings.max_iter,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.mu_strategy": "adaptive",
        "ipopt.linear_solver": settings.linear_solver,
        # the rows are scaled already; MUMPS's own scaling triples the factorisation time
        "ipopt.mumps_scaling": 0,
        "ipopt.mumps_permuting_scaling": 0,
        "print_time": False,
    }


@lru_cache(maxsize=4)
def problem(n_steps: int, dt: float, settings: BoundSettings) -> Problem:
    import casadi as ca

    t0 = time.perf_counter()
    d, ne = settings.degree, settings.elements
    nx = N_STATES
    tau = radau(d)[0]
    element = _element(settings, dt)
    ix = layout(settings, n_steps)
    n_el = ix["n_el"]
    w = ca.SX.sym("w", ix["n_w"])
    # NLP parameters: the state scales (21) and row scales (21), scaled x0 (21), u0, lag
    # decay, lag mean, rho*dt, then per interval the setpoint (N) and the packed plant
    # parameters (N x N_PARAMS)
    n_head = 3 * nx + 4
    par = ca.SX.sym("par", n_head + n_steps + n_steps * N_PARAMS)
    s_par, row_par, zx0 = par[:nx], par[nx : 2 * nx], par[2 * nx : 3 * nx]
    u0, decay, lagmean, rho_dt = (par[3 * nx + i] for i in range(4))
    spv = par[n_head : n_head + n_steps]
    P = ca.reshape(par[n_head + n_steps :], N_PARAMS, n_steps)
    Zall = ca.reshape(w[: ix["n_z"]], nx, n_el * d)
    U = w[ix["u"] : ix["u"] + n_steps]
    V = w[ix["v"] : ix["v"] + n_steps]  # lagged coolant at the start of each interval
    starts = ca.horzcat(zx0, Zall[:, d - 1 : n_el * d - 1 : d])
    ueff = U + (V - U) * lagmean
    rep = np.repeat(np.arange(n_steps), ne).tolist()
    mapped = element.map(n_el, "serial")
    defect, ise_el = mapped(
        starts,
        Zall,
        ca.transpose(ueff[rep]),
        P[:, rep],
        ca.transpose(spv[rep]),
        ca.repmat(s_par, 1, n_el),
        ca.repmat(row_par, 1, n_el),
    )
    prev = ca.vertcat(u0, U[:-1])
    moves = U - prev
    lag = V - ca.vertcat(u0, U[:-1] + (V[:-1] - U[:-1]) * decay)
    g = ca.vertcat(ca.vec(defect), lag, moves)
    f = ca.sum2(ise_el) + rho_dt * ca.sumsqr(moves)
    nlp = {"x": w, "p": par, "f": f, "g": g}
    solver = ca.nlpsol("bound", "ipopt", nlp, _ipopt_options(settings))
    return Problem(
        solver, n_steps, dt, settings, ix["n_w"], int(g.shape[0]), tau, time.perf_counter() - t0
    )


def pack(data: EpisodeData, prob: Problem, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The NLP's initial point from commands ``u`` and its parameter vector."""
    cfg = data.config
    off = np.zeros(N_STATES)
    off[T_INDEX] = T_OFFSET
    ix = layout(prob.settings, prob.n_steps)
    u = np.clip(u, cfg.u_low, cfg.u_high)
    pts = simulate_points(data, u, prob.tau, prob.settings.elements)
    s, row = episode_scales(data, pts, cfg.dt / prob.settings.elements)
    decay, lagmean = lag(data)
    v = np.empty(prob.n_steps)
    v[0] = data.u0
    for k in range(1, prob.n_steps):
        v[k] = u[k - 1] + (v[k - 1] - u[k - 1]) * decay
    w0 = np.concatenate([((pts - off) / s).reshape(-1), u, v])
    assert w0.size == ix["n_w"]
    par = np.concatenate(
        [
            s,
            row,
            (data.x0 - off) / s,
            [data.u0, decay, lagmean, cfg.rho * cfg.dt],
            data.episode.setpoint[: prob.n_steps],
            interval_params(data).reshape(-1),
        ]
    )
    return w0, par


def episode_scales(data: EpisodeData, pts: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The state scales (21,) and collocation-row scales (21,) of one start: each state's
    largest magnitude along the start's trajectory ``pts`` (10 K for T; the nominal steady
    state's value for a state that is zero all along), and each row as its state's response
    over an element of length ``h`` [s], from the relaxation rate |J_ii| at the episode's
    initial state.

    The episode's own magnitudes, not the nominal steady state's: in the kLaV starvation regime
    (``stress``, and ``shifted``'s hardest episodes) the concentrations leave the nominal ones
    by up to 21 decades (the propyl ion 1e12 times above, isobutane 1e-21 below), and with
    nominal scales IPOPT did not converge within 80 iterations from any start; with these it
    converges in 12-16.
    """
    s0, _ = nominal_scales()
    s = np.abs(pts).max(axis=0)
    s = np.where((s > 0) & np.isfinite(s), s, s0)
    s[T_INDEX] = T_SCALE
    rate = np.abs(np.diag(_k.jac_kernel(data.x0, float(data.u0), data.episode.packed_params(0))))
    return s, s * np.maximum(1.0, h * rate)


def bounds(data: EpisodeData, prob: Problem) -> dict[str, np.ndarray]:
    cfg = data.config
    s, _ = nominal_scales()
    ix = layout(prob.settings, prob.n_steps)
    n = prob.n_steps
    lbw = np.full(ix["n_w"], -np.inf)
    ubw = np.full(ix["n_w"], np.inf)
    zT = np.arange(ix["n_z"]) % N_STATES == T_INDEX
    lo, hi = cfg.safe_band
    lbw[: ix["n_z"]][zT] = (lo - T_OFFSET) / s[T_INDEX]
    ubw[: ix["n_z"]][zT] = (hi - T_OFFSET) / s[T_INDEX]
    lbw[ix["u"] : ix["u"] + n] = cfg.u_low
    ubw[ix["u"] : ix["u"] + n] = cfg.u_high
    step = data.episode.rate_limit * cfg.dt
    n_eq = prob.n_g - n
    lbg = np.concatenate([np.zeros(n_eq), np.full(n, -step)])
    ubg = np.concatenate([np.zeros(n_eq), np.full(n, step)])
    return {"lbx": lbw, "ubx": ubw, "lbg": lbg, "ubg": ubg}
