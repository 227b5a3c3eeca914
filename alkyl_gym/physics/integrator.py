"""The integration engine: advance one reactor, or a batch of N, over a control interval.

The coolant is held over the interval (zero-order hold). The method is Rodas3 (Sandu et al.
1997, as in KPP): a 4-stage, L-stable, stiffly accurate Rosenbrock method of order 3 with an
embedded order-2 error estimate, compiled with numba and fed the analytic Jacobian. L-stability
lets a step span the 10 s interval although the ions relax in nanoseconds (Jacobian eigenvalues
to ~1e8 1/s). Alongside the state it returns the exact-to-order integral of (T − T_ref)² over
the interval, from the cubic Hermite interpolant of T on each accepted step, for the ISE reward.

A failed step (too many steps, step-size underflow, non-finite state) is never returned as a
NaN: :func:`advance` raises :class:`IntegrationError`, :func:`advance_batch` returns a status
per reactor (``0`` ok) that the vector env turns into a truncation with the reason in ``info``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from alkyl_gym.physics import kernels as _k
from alkyl_gym.physics.kinetics import N_STATES
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import N_PARAMS, ReactorParams

OK = _k.OK
STATUS_NAMES = _k.STATUS_NAMES


class IntegrationError(RuntimeError):
    """The integrator could not advance the reactor; ``status`` is the kernel's code."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.reason = STATUS_NAMES.get(status, "unknown")


@dataclass(frozen=True)
class SolverOptions:
    """Error control of the integrator.

    The error test is the RMS over the 21 states of ``err_i / (atol + rtol * |x_i|)``: ``atol``
    [mol/m³] keeps the nanomolar ions from driving the step size (they are in quasi-steady state
    and their error is controlled through the species they feed).
    """

    rtol: float = 1e-6
    atol: float = 1e-9
    max_steps: int = 20_000  # per control interval

    def __post_init__(self) -> None:
        for name in ("rtol", "atol"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"`{name}` must be finite and > 0, got {v!r}")
        if int(self.max_steps) < 1:
            raise ValueError(f"`max_steps` must be >= 1, got {self.max_steps!r}")


DEFAULT_OPTIONS = SolverOptions()


class StepResult(NamedTuple):
    x: np.ndarray  # (21,) state at the end of the interval
    ise: float  # ∫ (T − T_ref)² dt over the interval [K² s]
    steps: int  # accepted Rosenbrock steps
    rejected: int  # rejected steps
    h_next: float  # suggested first step of the next interval [s]


def advance(
    x: np.ndarray,
    u: float,
    params: ReactorParams,
    dt: float,
    *,
    t_ref: float = SETPOINT,
    options: SolverOptions = DEFAULT_OPTIONS,
    h0: float | None = None,
) -> StepResult:
    """Advance one reactor from ``x`` over ``dt`` seconds with the coolant held at ``u`` [K].

    Raises :class:`IntegrationError` on failure, ``ValueError`` on bad input.

    Args:
        x: the state (21,): the 20 concentrations [mol/m³], then T [K].
        u: the held coolant [K].
        params: the plant's physical parameters.
        dt: the interval [s].
        t_ref: the setpoint for the ISE integral [K].
        options: error control.
        h0: the first trial step [s] (pass the previous ``h_next`` to warm-start); by default
            the whole interval.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.shape != (N_STATES,):
        raise ValueError(f"state must have shape ({N_STATES},), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("state must be finite")
    if x[-1] <= 0:
        raise ValueError(f"temperature (the last state) must be > 0 K, got {x[-1]!r}")
    u = float(u)
    if not np.isfinite(u):
        raise ValueError(f"coolant temperature must be finite, got {u!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"`dt` must be positive, got {dt!r}")
    out = np.empty(N_STATES + 1)
    status, steps, rejected, h = _k.integrate(
        x,
        u,
        params.packed,
        float(dt),
        float(t_ref),
        options.rtol,
        options.atol,
        float(h0) if h0 else float(dt),
        int(options.max_steps),
        out,
    )
    if status != OK:
        raise IntegrationError(
            status,
            f"integration failed: {STATUS_NAMES[status]} after {steps} steps "
            f"(u={u:.3f} K, T={out[N_STATES - 1]:.3f} K)",
        )
    return StepResult(out[:N_STATES].copy(), float(out[N_STATES]), steps, rejected, h)


class BatchResult(NamedTuple):
    x: np.ndarray  # (N, 21) end states (the last good state where status != 0)
    ise: np.ndarray  # (N,) ∫ (T − T_ref)² dt [K² s]
    status: np.ndarray  # (N,) 0 ok, else a key of STATUS_NAMES
    steps: np.ndarray  # (N,) accepted steps


def advance_batch(
    x: np.ndarray,
    u: np.ndarray,
    params: np.ndarray,
    dt: float,
    *,
    t_ref: np.ndarray | float = SETPOINT,
    options: SolverOptions = DEFAULT_OPTIONS,
    h: np.ndarray | None = None,
) -> BatchResult:
    """Advance N reactors in parallel (numba threads), each with its own state, coolant, parameters.

    Args:
        x: (N, 21) states.
        u: (N,) held coolants [K].
        params: (N, N_PARAMS) packed parameters (``ReactorParams.packed`` rows), or (N_PARAMS,)
            shared by all.
        dt: the interval [s].
        t_ref: setpoint(s) for the ISE integral [K].
        options: error control.
        h: (N,) first trial steps, updated in place with the suggested next steps.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != N_STATES:
        raise ValueError(f"states must have shape (N, {N_STATES}), got {x.shape}")
    n = x.shape[0]
    if not np.all(np.isfinite(x)):
        raise ValueError(
            f"states must be finite; rows {np.nonzero(~np.isfinite(x).all(axis=1))[0].tolist()} are not"
        )
    if np.any(x[:, -1] <= 0):
        raise ValueError("temperatures (the last column) must be > 0 K")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"`dt` must be positive, got {dt!r}")
    u = np.ascontiguousarray(np.broadcast_to(np.asarray(u, dtype=np.float64), (n,)))
    if not np.all(np.isfinite(u)):
        raise ValueError("coolant temperatures must be finite")
    params = np.asarray(params, dtype=np.float64)
    if params.shape == (N_PARAMS,):
        params = np.broadcast_to(params, (n, N_PARAMS))
    if params.shape != (n, N_PARAMS):
        raise ValueError(f"params must have shape ({n}, {N_PARAMS}), got {params.shape}")
    # writable C arrays always, so that numba compiles one specialisation, not one per flag set
    params = np.require(params, np.float64, ["C", "W"])
    u = np.require(u, np.float64, ["C", "W"])
    t_ref = np.require(
        np.broadcast_to(np.asarray(t_ref, dtype=np.float64), (n,)), np.float64, ["C", "W"]
    )
    if h is None:
        h = np.full(n, float(dt))
    elif not (
        isinstance(h, np.ndarray)
        and h.shape == (n,)
        and h.dtype == np.float64
        and h.flags.c_contiguous
        and h.flags.writeable
    ):
        raise ValueError(
            f"`h` must be a writable float64 array of shape ({n},), updated in place; got {type(h).__name__} {getattr(h, 'shape', None)}"
        )
    out = np.empty((n, N_STATES + 1))
    status = np.empty(n, dtype=np.int64)
    steps = np.empty(n, dtype=np.int64)
    _k.prepare_parallel()
    _k.integrate_batch(
        x,
        u,
        params,
        float(dt),
        t_ref,
        options.rtol,
        options.atol,
        h,
        int(options.max_steps),
        out,
        status,
        steps,
    )
    return BatchResult(out[:, :N_STATES].copy(), out[:, N_STATES].copy(), status, steps)
