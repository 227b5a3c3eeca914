"""The Rodas3 engine: the stored Radau reference, the ISE quadrature, batches, failures, bad input."""

from __future__ import annotations

import make_reference as ref
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from alkyl_gym.physics import model
from alkyl_gym.physics.integrator import (
    OK,
    STATUS_NAMES,
    IntegrationError,
    SolverOptions,
    advance,
    advance_batch,
)
from alkyl_gym.physics.kinetics import N_SPECIES, N_STATES, STATE_NAMES, T_INDEX, species_index
from alkyl_gym.physics.params import DEFAULT_PARAMS, N_PARAMS, ReactorParams

NOMINAL_U = model.NOMINAL_COOLANT
IONS = slice(species_index("C3+"), species_index("iC10+") + 1)
DT = ref.DT
T_TOL = (
    1e-3  # [K] the accuracy target of the engine: well below the 1 K band the controller must hold
)
SPECIES_RTOL, SPECIES_ATOL = 1e-4, 1e-9  # [-], [mol/m³]
TIGHT = SolverOptions(rtol=1e-9, atol=1e-12)


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(ref.REFERENCE_PATH) as data:
        return {k: data[k] for k in data.files}


def _assert_close_to(
    states: np.ndarray, expected: np.ndarray, t_tol: float, rtol: float, atol: float
):
    """Temperature within ``t_tol`` K, each species within ``rtol`` relative plus ``atol``."""
    dT = np.abs(states[..., T_INDEX] - expected[..., T_INDEX])
    assert dT.max() <= t_tol, f"T off by {dT.max():.3g} K at row {np.argmax(dT)}"
    excess = np.abs(states[..., :N_SPECIES] - expected[..., :N_SPECIES]) / (
        rtol * np.abs(expected[..., :N_SPECIES]) + atol
    )
    k, i = np.unravel_index(np.argmax(excess), excess.shape)
    assert excess.max() <= 1.0, (
        f"{STATE_NAMES[i]} at row {k}: {states[k, i]!r} vs {expected[k, i]!r} "
        f"({excess.max():.3g} x tolerance)"
    )


def _advance_chain(
    x0: np.ndarray, coolant: np.ndarray, params: ReactorParams = DEFAULT_PARAMS
) -> np.ndarray:
    """The env's use of the engine: one call per interval, warm-started with ``h_next``."""
    states = np.empty((len(coolant) + 1, N_STATES))
    states[0] = x0
    h = None
    for k, u in enumerate(coolant):
        step = advance(states[k], u, params, DT, h0=h)
        states[k + 1], h = step.x, step.h_next
    return states


# --- the stored reference trajectory -------------------------------------------------------------


def test_reference_was_made_from_the_current_defaults(reference: dict[str, np.ndarray]) -> None:
    np.testing.assert_array_equal(
        reference["params"], DEFAULT_PARAMS.packed, err_msg="default parameters changed"
    )
    np.testing.assert_array_equal(
        reference["coolant"], ref.coolant_sequence(int(reference["seed"]))
    )
    assert reference["states"].shape == (ref.N_INTERVALS + 1, N_STATES)
    np.testing.assert_allclose(
        reference["states"][0], model.steady_state(float(reference["u0"])), rtol=1e-9, atol=1e-22
    )
    T = reference["states"][:, T_INDEX]
    assert T.max() - T.min() > 5.0, "the coolant moves must excite the reactor"


@pytest.mark.parametrize("k", [0, 1, 2, 179, 359], ids=lambda k: f"interval{k}")
def test_radau_reproduces_reference_interval(k: int, reference: dict[str, np.ndarray]) -> None:
    """The same SciPy call on the current model lands on the stored state: dynamics unchanged."""
    states, coolant = reference["states"], reference["coolant"]
    got = ref.radau_interval(states[k], coolant[k])
    _assert_close_to(got[None], states[k + 1][None], t_tol=1e-8, rtol=1e-8, atol=1e-15)


def test_advance_matches_reference_over_the_hour(reference: dict[str, np.ndarray]) -> None:
    states = _advance_chain(reference["states"][0], reference["coolant"])
    _assert_close_to(states, reference["states"], T_TOL, SPECIES_RTOL, SPECIES_ATOL)


def test_advance_batch_matches_reference_over_the_hour(reference: dict[str, np.ndarray]) -> None:
    x = reference["states"][:1].copy()
    h = np.full(1, DT)
    states = [x[0].copy()]
    for u in reference["coolant"]:
        res = advance_batch(x, u, DEFAULT_PARAMS.packed, DT, h=h)
        assert res.status[0] == OK
        x = res.x
        states.append(x[0].copy())
    _assert_close_to(np.array(states), reference["states"], T_TOL, SPECIES_RTOL, SPECIES_ATOL)


PERTURBED = [
    pytest.param(DEFAULT_PARAMS.scaled_kinetics(2.0), id="kinetics_x2"),
    pytest.param(DEFAULT_PARAMS.scaled_kinetics(0.5), id="kinetics_div2"),
    pytest.param(DEFAULT_PARAMS.replace(gamma=0.7 * DEFAULT_PARAMS.gamma), id="gamma-30%"),
]


@pytest.mark.parametrize("params", PERTURBED)
def test_advance_matches_radau_at_perturbed_parameters(
    params: ReactorParams, reference: dict[str, np.ndarray]
) -> None:
    """One hour from the perturbed model's own steady state, Radau rtol 1e-10 computed here."""
    coolant = reference["coolant"]
    x0 = model.steady_state(ref.U0, params)
    expected = ref.radau_trajectory(x0, coolant, params)
    _assert_close_to(
        _advance_chain(x0, coolant, params), expected, T_TOL, SPECIES_RTOL, SPECIES_ATOL
    )


@pytest.mark.slow
def test_reference_is_converged(reference: dict[str, np.ndarray]) -> None:
    """The stored Radau run agrees with one at rtol 1e-12 far inside the engine's tolerance."""
    sol = [reference["states"][0]]
    for u in reference["coolant"]:
        s = solve_ivp(
            model.rhs,
            (0.0, DT),
            sol[-1],
            method="Radau",
            jac=model.jacobian,
            args=(float(u), DEFAULT_PARAMS),
            rtol=1e-12,
            atol=1e-18,
        )
        assert s.success
        sol.append(s.y[:, -1])
    _assert_close_to(np.array(sol), reference["states"], t_tol=1e-8, rtol=1e-7, atol=1e-15)


# --- steady states and the engine agree ----------------------------------------------------------


def test_steady_state_stays_put(nominal_state: np.ndarray) -> None:
    step = advance(nominal_state, NOMINAL_U, DEFAULT_PARAMS, 1000.0)
    np.testing.assert_allclose(step.x, nominal_state, rtol=1e-7, atol=1e-20)


def test_long_run_reaches_the_new_steady_state(nominal_state: np.ndarray) -> None:
    u = 280.0
    opts = SolverOptions(rtol=1e-8, atol=1e-12, max_steps=10**5)
    x = advance(nominal_state, u, DEFAULT_PARAMS, 50.0 / DEFAULT_PARAMS.theta, options=opts).x
    np.testing.assert_allclose(x, model.steady_state(u), rtol=1e-6, atol=1e-18)


def test_warm_start_does_not_change_the_answer(nominal_state: np.ndarray) -> None:
    cold = advance(nominal_state, 265.0, DEFAULT_PARAMS, DT, options=TIGHT)
    warm = advance(nominal_state, 265.0, DEFAULT_PARAMS, DT, options=TIGHT, h0=cold.h_next)
    _assert_close_to(warm.x[None], cold.x[None], t_tol=1e-6, rtol=1e-7, atol=1e-15)


# --- the ISE integral ------------------------------------------------------------------------------


def _radau_ise(x0: np.ndarray, u: float, dt: float, t_ref: float) -> float:
    """∫ (T - t_ref)² dt by Radau on the state augmented with the integral."""

    def f(t: float, z: np.ndarray) -> np.ndarray:
        return np.append(model.rhs(t, z[:N_STATES], u), (z[T_INDEX] - t_ref) ** 2)

    def jac(t: float, z: np.ndarray) -> np.ndarray:
        J = np.zeros((N_STATES + 1, N_STATES + 1))
        J[:N_STATES, :N_STATES] = model.jacobian(t, z[:N_STATES], u)
        J[N_STATES, T_INDEX] = 2.0 * (z[T_INDEX] - t_ref)
        return J

    atol = np.full(N_STATES + 1, 1e-16)
    atol[T_INDEX] = atol[N_STATES] = 1e-12
    sol = solve_ivp(
        f, (0.0, dt), np.append(x0, 0.0), method="Radau", jac=jac, rtol=1e-12, atol=atol
    )
    assert sol.success, sol.message
    return float(sol.y[N_STATES, -1])


ISE_CASES = [
    pytest.param(263.15, 283.0, DT, id="cool_step"),
    pytest.param(288.15, 283.0, DT, id="warm_step"),
    pytest.param(NOMINAL_U, 290.0, DT, id="offset_setpoint"),
    pytest.param(263.15, 283.0, 60.0, id="cool_step_60s"),
]


@pytest.mark.parametrize(("u", "t_ref", "dt"), ISE_CASES)
def test_ise_is_the_integral_of_the_squared_error(
    u: float, t_ref: float, dt: float, nominal_state: np.ndarray
) -> None:
    expected = _radau_ise(nominal_state, u, dt, t_ref)
    # tight tolerances isolate the quadrature from the step error
    tight = advance(nominal_state, u, DEFAULT_PARAMS, dt, t_ref=t_ref, options=TIGHT).ise
    assert tight == pytest.approx(expected, rel=1e-6)
    # at the defaults the ISE is as good as T (1e-3 K on errors of a few K)
    default = advance(nominal_state, u, DEFAULT_PARAMS, dt, t_ref=t_ref).ise
    assert default == pytest.approx(expected, rel=1e-3)


def test_ise_at_rest_is_exact(nominal_state: np.ndarray) -> None:
    e = nominal_state[T_INDEX] - 283.0
    ise = advance(nominal_state, NOMINAL_U, DEFAULT_PARAMS, DT, t_ref=283.0).ise
    assert ise == pytest.approx(e * e * DT, rel=1e-9)


# --- batches ---------------------------------------------------------------------------------------


def _batch_inputs(
    n: int, seed: int
) -> tuple[np.ndarray, np.ndarray, list[ReactorParams], np.ndarray]:
    rng = np.random.default_rng(seed)
    variants = [
        DEFAULT_PARAMS,
        DEFAULT_PARAMS.scaled_kinetics(2.0),
        DEFAULT_PARAMS.scaled_kinetics(0.5),
        DEFAULT_PARAMS.replace(gamma=0.007),
        DEFAULT_PARAMS.replace(kLaV=5e-4),
        DEFAULT_PARAMS.replace(T_in=290.0, x12_in=120.0),
    ]
    params = [variants[i % len(variants)] for i in range(n)]
    x = np.stack([model.steady_state(rng.uniform(265.0, 285.0), p) for p in params])
    u = rng.uniform(ref.U_LOW, ref.U_HIGH, n)
    t_ref = rng.uniform(280.0, 286.0, n)
    return x, u, params, t_ref


@pytest.mark.parametrize("n", [1, 8, 37], ids=lambda n: f"N{n}")
def test_batch_equals_single_calls(n: int) -> None:
    x, u, params, t_ref = _batch_inputs(n, seed=n)
    h = np.full(n, DT)
    res = advance_batch(x, u, np.stack([p.packed for p in params]), DT, t_ref=t_ref, h=h)
    assert res.x.shape == (n, N_STATES) and res.ise.shape == res.status.shape == (n,)
    np.testing.assert_array_equal(res.status, OK)
    for i in range(n):
        one = advance(x[i], u[i], params[i], DT, t_ref=t_ref[i])
        np.testing.assert_allclose(res.x[i], one.x, rtol=1e-13, atol=1e-30)
        assert res.ise[i] == pytest.approx(one.ise, rel=1e-12)
        assert res.steps[i] == one.steps
        assert h[i] == pytest.approx(one.h_next, rel=1e-12)


def test_batch_with_shared_parameters(nominal_state: np.ndarray) -> None:
    x = np.stack([nominal_state] * 4)
    u = np.array([263.15, 270.0, 280.0, 288.15])
    res = advance_batch(x, u, DEFAULT_PARAMS.packed, DT)
    for i in range(4):
        np.testing.assert_allclose(
            res.x[i], advance(x[i], u[i], DEFAULT_PARAMS, DT).x, rtol=1e-13, atol=1e-30
        )
    np.testing.assert_array_equal(x, np.stack([nominal_state] * 4))  # inputs untouched


# --- failures are reported, never NaN ---------------------------------------------------------------


@pytest.fixture
def far_state(nominal_state: np.ndarray) -> np.ndarray:
    """The nominal state with every ion removed: a nanosecond transient to resolve."""
    x = np.array(nominal_state)
    x[IONS] = 0.0
    return x


def test_far_state_needs_many_steps(far_state: np.ndarray) -> None:
    step = advance(far_state, NOMINAL_U, DEFAULT_PARAMS, DT)
    assert step.steps > 5 and np.all(np.isfinite(step.x))


def test_failure_raises_with_a_reason(far_state: np.ndarray) -> None:
    with pytest.raises(IntegrationError, match="too many steps") as info:
        advance(far_state, NOMINAL_U, DEFAULT_PARAMS, DT, options=SolverOptions(max_steps=1))
    assert info.value.status != OK
    assert info.value.reason == STATUS_NAMES[info.value.status] == "too many steps"


def test_batch_failure_is_a_status(far_state: np.ndarray, nominal_state: np.ndarray) -> None:
    x = np.stack([nominal_state, far_state, nominal_state])
    res = advance_batch(x, NOMINAL_U, DEFAULT_PARAMS.packed, DT, options=SolverOptions(max_steps=1))
    assert res.status[0] == OK and res.status[2] == OK
    assert STATUS_NAMES[int(res.status[1])] == "too many steps"
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.ise))


def test_zero_temperature_is_refused(nominal_state: np.ndarray) -> None:
    x = np.array(nominal_state)
    x[T_INDEX] = 0.0
    with pytest.raises(ValueError, match="temperature"):
        advance(x, NOMINAL_U, DEFAULT_PARAMS, DT)
    with pytest.raises(ValueError, match="temperature"):
        advance_batch(x[None, :], [NOMINAL_U], DEFAULT_PARAMS.packed, DT)


# --- bad input -------------------------------------------------------------------------------------


def _nominal() -> np.ndarray:
    return model.steady_state(NOMINAL_U)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"u": float("nan")},
        {"u": float("inf")},
        {"x": np.zeros(N_STATES - 1)},
        {"x": np.zeros((1, N_STATES))},
        {"x": np.full(N_STATES, np.nan)},
        {"dt": 0.0},
        {"dt": -10.0},
        {"dt": float("nan")},
        {"dt": float("inf")},
    ],
    ids=[
        "u_nan",
        "u_inf",
        "x_short",
        "x_2d",
        "x_nan",
        "dt_zero",
        "dt_negative",
        "dt_nan",
        "dt_inf",
    ],
)
def test_advance_refuses_bad_input(kwargs: dict) -> None:
    args = {"x": _nominal(), "u": NOMINAL_U, "params": DEFAULT_PARAMS, "dt": DT} | kwargs
    with pytest.raises(ValueError):
        advance(**args)


BATCH_BAD = [
    pytest.param({"u": np.array([NOMINAL_U, np.nan])}, id="u_nan"),
    pytest.param({"u": np.full(3, NOMINAL_U)}, id="u_wrong_length"),
    pytest.param({"x": np.zeros(N_STATES)}, id="x_1d"),
    pytest.param({"x": np.zeros((2, N_STATES - 1))}, id="x_short_rows"),
    pytest.param({"params": np.zeros((2, N_PARAMS - 1))}, id="params_short_rows"),
    pytest.param({"params": np.zeros((3, N_PARAMS))}, id="params_wrong_count"),
]
BATCH_BAD += [
    pytest.param({"dt": 0.0}, id="dt_zero"),
    pytest.param({"dt": -10.0}, id="dt_negative"),
    pytest.param({"dt": float("nan")}, id="dt_nan"),
    pytest.param({"x": np.full((2, N_STATES), np.nan)}, id="x_nan"),
    pytest.param({"h": np.zeros(1)}, id="h_wrong_length"),
]


@pytest.mark.parametrize("kwargs", BATCH_BAD)
def test_advance_batch_refuses_bad_input(kwargs: dict) -> None:
    x = np.stack([_nominal()] * 2)
    args = {"x": x, "u": np.full(2, NOMINAL_U), "params": DEFAULT_PARAMS.packed, "dt": DT} | kwargs
    with pytest.raises(ValueError):
        advance_batch(**args)


@pytest.mark.parametrize(
    "kwargs",
    [{"rtol": 0.0}, {"rtol": float("nan")}, {"atol": -1e-9}, {"max_steps": 0}],
    ids=["rtol_zero", "rtol_nan", "atol_negative", "max_steps_zero"],
)
def test_solver_options_refuse_bad_values(kwargs: dict) -> None:
    (name,) = kwargs
    with pytest.raises(ValueError, match=f"`{name}`"):
        SolverOptions(**kwargs)


def test_zero_error_estimate_is_the_best_step_not_a_division_by_zero() -> None:
    """A shut-down plant (no feed, empty reactor at the coolant temperature) integrates.

    Nothing moves, so the embedded error estimate is exactly 0: the step-size rule divided by it.
    """
    x0 = np.zeros(N_STATES)
    x0[T_INDEX] = 283.0
    shut = DEFAULT_PARAMS.replace(x12_in=0.0, x_h=0.0, T_in=283.0)
    res = advance(x0, 283.0, shut, 10.0)
    np.testing.assert_array_equal(res.x, x0)
    assert res.ise == pytest.approx(0.0, abs=1e-20)  # the Hermite weights sum to 1 within rounding
    batch = advance_batch(x0[None], 283.0, shut.packed, 10.0)
    assert batch.status.tolist() == [OK]
    np.testing.assert_array_equal(batch.x[0], x0)
    # a warmer feed: T moves towards the feed/coolant balance, the species stay empty
    res = advance(x0, 283.0, shut.replace(T_in=290.0), 10.0)
    assert 283.0 < res.x[T_INDEX] < 290.0 and np.all(res.x[:N_SPECIES] == 0.0)
