"""The derived transfer functions of the paper's controller against state space and simulation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from alkyl_gym.env import AlkylationVectorEnv, EnvConfig
from alkyl_gym.physics.params import DEFAULT_PARAMS
from baselines import analysis as an
from baselines.controllers import ObserverPI, nominal_heat_generation
from baselines.reproduce import PAPER_SCENARIO

GAINS = [(-0.02, 0.5), (-0.02, 5.0), (-0.05, 0.1)]
IDS = [f"Kc{kc}-L{L}" for kc, L in GAINS]


def _same_tf(num: np.ndarray, den: np.ndarray, tf: scipy.signal.TransferFunction) -> None:
    """Same rational function (compare cross-multiplied polynomials, robust to leading zeros)."""
    lhs = np.polymul(np.trim_zeros(np.atleast_1d(num), "f"), tf.den)
    rhs = np.polymul(tf.num, den)
    n = max(lhs.size, rhs.size)
    lhs, rhs = np.pad(lhs, (n - lhs.size, 0)), np.pad(rhs, (n - rhs.size, 0))
    np.testing.assert_allclose(
        lhs, rhs, rtol=1e-9, atol=1e-10 * max(np.abs(lhs).max(), np.abs(rhs).max())
    )


@pytest.mark.parametrize(("Kc", "L"), GAINS, ids=IDS)
def test_transfer_functions_match_state_space(Kc: float, L: float) -> None:
    A, B, C, D = an.loop_observer_ss(Kc, L)
    num_y, den = scipy.signal.ss2tf(A, B, C, D, input=0)
    _same_tf(num_y[0], den, an.estimator_tf(Kc, L))
    _same_tf(num_y[1], den, an.controller_tf(Kc, L))
    num_tin, _ = scipy.signal.ss2tf(A, B, C, D, input=1)
    np.testing.assert_allclose(num_tin[0], 0.0, atol=1e-12)  # η̂ does not see T_in in the loop
    num_r, _ = scipy.signal.ss2tf(A, B, C, D, input=2)
    _same_tf(num_r[0], den, an.setpoint_tf(Kc, L))
    Ao, Bo, Co, Do = an.open_observer_ss(L)
    num_d, den_o = scipy.signal.ss2tf(Ao, Bo, Co, Do, input=2)
    _same_tf(num_d[0], den_o, an.disturbance_tf(L))


@pytest.mark.parametrize(("Kc", "L"), GAINS, ids=IDS)
def test_time_constants_positive_and_eq8_is_not(Kc: float, L: float) -> None:
    poles = np.roots(an.estimator_tf(Kc, L).den)
    nonzero = poles[np.abs(poles) > 1e-12]
    assert nonzero.size == 1 and np.all(nonzero.real < 0)
    tau_E = -1.0 / nonzero[0].real
    assert tau_E == pytest.approx(1.0 / (2 * L))
    assert an.paper_eq8(Kc, L).tau_E < 0  # the printed τ_E = 1/(γ + θ − g1)
    np.testing.assert_allclose(
        an.closed_loop_poles(Kc, L),
        np.sort_complex(np.array([-L, -L, Kc], dtype=complex)),
        atol=1e-6,
    )
    pi = an.pi_form(Kc, L)
    w = np.array([1e-3, 0.1, 3.0])
    c = pi["P"] + pi["I"] / (1j * w) + pi["R"] / (1j * w - pi["pole"])
    np.testing.assert_allclose(c, an.freq(an.controller_tf(Kc, L), w), rtol=1e-12)


@pytest.mark.parametrize(("Kc", "L", "omega"), [(-0.02, 0.5, 0.05), (-0.02, 5.0, 1.0)])
def test_frequency_response_matches_simulated_sine(Kc: float, L: float, omega: float) -> None:
    eta_gain, u_gain = an.simulate_observer_sine(omega, Kc, L)
    np.testing.assert_allclose(eta_gain, an.freq(an.estimator_tf(Kc, L), omega), rtol=1e-8)
    np.testing.assert_allclose(u_gain, an.freq(an.controller_tf(Kc, L), omega), rtol=1e-8)


def _drive_observer_pi(policy: ObserverPI, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feed ObserverPI the measurements ``y`` (setpoint 283) and its own (clipped) coolant back."""
    cfg = policy.config
    state, u_prev = None, cfg.u_mid
    eta, u = np.empty_like(y), np.empty_like(y)
    for k, yk in enumerate(y):
        obs = np.array(
            [
                (yk - 283.0) / 10.0,
                0.0,
                (np.clip(u_prev, cfg.u_low, cfg.u_high) - cfg.u_mid) / cfg.u_half,
            ],
            dtype=np.float32,
        )
        action, state = policy.predict(obs[None], state, np.array([k == 0]))
        u[k] = cfg.action_to_coolant(action)[0]
        eta[k] = ObserverPI.eta_hat(state)[0]
        u_prev = u[k]
    return eta, u


@pytest.mark.parametrize(("L", "dt", "omega"), [(0.5, 10.0, 0.02), (5.0, 1.0, 0.3)])
def test_observer_pi_matches_sampled_frequency_response(L: float, dt: float, omega: float) -> None:
    """The baseline's recursion, driven by sampled sines, against :func:`sampled_observer`."""
    amp = 0.01  # [K] small, so the coolant stays inside its bounds
    eta0 = nominal_heat_generation()
    policy = ObserverPI(config=EnvConfig(dt=dt), Kc=-0.02, L=L, eta_hat0=eta0)
    n_per = round(2 * np.pi / omega / dt)
    k = np.arange(12 * n_per)
    t = k * dt
    eta, u = _drive_observer_pi(policy, 283.0 + amp * np.sin(omega * t))
    assert np.all((u > policy.config.u_low) & (u < policy.config.u_high))
    keep = t > t[-1] / 2
    H, Hu = an.sampled_freq(an.sampled_observer(-0.02, L, dt), omega)
    fit_eta = an.fit_sinusoid(t[keep], eta[keep], omega) / (-1j * amp)
    fit_u = an.fit_sinusoid(t[keep], u[keep], omega) / (-1j * amp)
    np.testing.assert_allclose(fit_eta, H, rtol=1e-4)
    np.testing.assert_allclose(fit_u, Hu, rtol=1e-4)


def test_sampled_observer_tends_to_continuous() -> None:
    w = 0.05
    g = an.freq(an.estimator_tf(-0.02, 0.5), w)
    errs = []
    for dt in (0.1, 0.01):
        H = an.sampled_freq(an.sampled_observer(-0.02, 0.5, dt), w)[0]
        errs.append(abs(H / g - 1))
    assert errs[1] < errs[0] / 5 and errs[1] < 5e-3


def test_sampled_loop_spectral_radius() -> None:
    rho10 = {L: an.spectral_radius(-0.02, L, 10.0) for L in (0.5, 1.0, 5.0)}
    assert rho10[0.5] < 0.95
    assert 0.99 < rho10[1.0] < 1.0
    # with the observer settled within each interval the loop is exactly marginal: det = φ + a(1−φ)/a
    assert rho10[5.0] == pytest.approx(1.0, abs=1e-9)
    assert an.spectral_radius(-0.05, 20.0, 10.0) == pytest.approx(1.0, abs=1e-9)
    for L in (0.5, 1.0, 5.0):
        assert an.spectral_radius(-0.02, L, 1.0) < 0.99


def _env_run(dt: float, Ls: tuple[float, ...], eta_hat0: float, n_steps: int) -> np.ndarray:
    cfg = EnvConfig(dt=dt, episode_length=n_steps * dt)
    env = AlkylationVectorEnv(num_envs=len(Ls), scenario=PAPER_SCENARIO, config=cfg)
    pols = [ObserverPI(env, Kc=-0.02, L=L, eta_hat0=eta_hat0) for L in Ls]
    obs, info = env.reset(seed=0)
    T = [info["temperature"]]
    states: list = [None] * len(Ls)
    for k in range(n_steps):
        acts = []
        for i, p in enumerate(pols):
            a, states[i] = p.predict(obs[i : i + 1], states[i], np.array([k == 0]))
            acts.append(a)
        obs, _, _, _, info = env.step(np.vstack(acts))
        T.append(info["temperature"])
    return np.array(T).T


def test_sampled_loop_predicts_env() -> None:
    """The linear sampled loop follows the 21-state env; L = 0.5 settles at 10 s, L = 5 does not."""
    eta = nominal_heat_generation(DEFAULT_PARAMS)
    Ls = (0.5, 5.0)
    T = _env_run(10.0, Ls, 1.02 * eta, 180)
    for i, L in enumerate(Ls):
        lin = an.simulate_sampled_loop(180, L=L, dt=10.0, eta=eta, eta_hat0=1.02 * eta)["T"]
        dev = np.abs(T[i, :30] - 283.0).max()
        assert np.abs(T[i, :30] - lin[:30]).max() < 0.01 * dev
    early = np.abs(T[:, :60] - 283.0).max(axis=1)
    late = np.abs(T[:, -60:] - 283.0).max(axis=1)
    assert late[0] < 1e-3 * early[0]  # L = 0.5 settles
    assert late[1] > 0.8 * early[1]  # L = 5 keeps oscillating
    T1 = _env_run(1.0, (0.5, 1.0, 5.0), 1.02 * eta, 900)
    early1 = np.abs(T1[:, :100] - 283.0).max(axis=1)
    late1 = np.abs(T1[:, -100:] - 283.0).max(axis=1)
    assert np.all(late1 < 1e-3 * early1)  # at dt = 1 s all settle


def test_zoh_is_the_exact_discretisation() -> None:
    """``zoh`` (scipy's cont2discrete) against the closed form of a first-order lag and against
    the block-matrix exponential it replaced, on the observer's own matrices."""
    import scipy.linalg

    a, b, dt = 0.03, 2.0, 10.0
    Ad, Bd = an.zoh(np.array([[-a]]), np.array([[b]]), dt)
    assert Ad[0, 0] == pytest.approx(np.exp(-a * dt), rel=1e-13)
    assert Bd[0, 0] == pytest.approx(b * (1 - np.exp(-a * dt)) / a, rel=1e-13)
    A0, B0, _, _ = an.open_observer_ss(0.5, DEFAULT_PARAMS)
    n, m = A0.shape[0], B0.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A0, B0
    E = scipy.linalg.expm(M * dt)
    Phi, Gam = an.zoh(A0, B0, dt)
    np.testing.assert_allclose(Phi, E[:n, :n], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Gam, E[:n, n:], rtol=1e-12, atol=1e-15)
