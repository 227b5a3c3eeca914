"""The classical baselines: the paper's observer-PI, its rivals, the registry and the tuner."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import baselines
from alkyl_gym.env import AlkylationEnv, EnvConfig
from alkyl_gym.episode import Episode
from alkyl_gym.evaluation import rollout
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import DEFAULT_PARAMS, P_X12IN
from baselines import (
    ConstantCoolant,
    LinearizingController,
    ObserverPI,
    PIController,
    identify_fopdt,
    make_policy,
    simc_gains,
)
from baselines.tune import StackedPolicy, sampled_spectral_radius

T_REF = SETPOINT


def run_episode(policy, cfg, setpoint, schedule=None, T0=T_REF):
    """One custom episode on the single env; per-step traces."""
    env = AlkylationEnv(config=cfg)
    ep = Episode(
        "test",
        "custom",
        DEFAULT_PARAMS,
        setpoint=np.asarray(setpoint, dtype=float),
        schedule=schedule,
        initial_temperature=T0,
    )
    obs, info = env.reset(options={"episode": ep})
    state = None
    out = {k: [] for k in ("T", "eta_hat", "eta", "u", "saturated")}
    for k in range(cfg.n_steps):
        kw = {"info": {"state": info["state"][None, :]}} if policy.uses_info else {}
        action, state = policy.predict(obs, state, np.array([k == 0]), True, **kw)
        obs, _, term, trunc, info = env.step(action)
        # the episode ends (truncates) at its last interval and not before
        assert not term and trunc == (k == cfg.n_steps - 1), f"episode ended at step {k}"
        out["T"].append(info["temperature"])
        out["eta"].append(info["heat_generation"])
        out["u"].append(info["coolant"])
        out["saturated"].append(info["saturated"])
        if isinstance(policy, ObserverPI):
            out["eta_hat"].append(ObserverPI.eta_hat(state)[0])
    return {k: np.asarray(v) for k, v in out.items()}


# --- the observer-PI ---------------------------------------------------------------------
@pytest.mark.parametrize("name", ["observer_pi_paper", "observer_pi"])
def test_nominal_settles_at_setpoint(name):
    r = rollout(make_policy(name), "nominal", "train", seeds=[0, 1, 2])
    assert np.all(r.traces["setpoint"] == T_REF)
    assert not r.terminated.any()
    # start 279–287 K; after an hour every episode is within 0.05 K for the last ten minutes
    assert np.max(np.abs(r.initial_temperature - T_REF)) > 0.5
    tail = r.traces["temperature"][:, -60:]
    assert np.max(np.abs(tail - T_REF)) < 0.05


def test_observer_is_exact_over_an_interval():
    """One step of the discretised observer equals the ODE integrated with (y, u) held."""
    ctrl = ObserverPI(Kc=-0.02, L=0.3)
    y, u, z0 = 284.2, 270.5, np.array([283.1, 0.05])
    p = DEFAULT_PARAMS

    def f(t, z):
        x2, eta = z
        dx2 = p.theta * (p.T_in - y) + eta - p.gamma * (y - u) + ctrl.g1 * (y - x2)
        return [dx2, ctrl.g2 * (y - x2)]

    ref = solve_ivp(f, (0, ctrl.dt), z0, rtol=1e-12, atol=1e-12).y[:, -1]
    b = ctrl._b0 + ctrl._by * y + ctrl._bu * u
    z1 = ctrl.Phi @ z0 + ctrl.Gamma @ b
    np.testing.assert_allclose(z1, ref, rtol=1e-9, atol=1e-9)


def test_r_form_matches_paper_rule():
    a = ObserverPI(Kc=-0.02, r=10.0)
    assert (a.g1, a.g2) == pytest.approx((0.4, 0.04))
    b = ObserverPI(Kc=-0.02, L=0.2)
    np.testing.assert_allclose(a.Phi, b.Phi)
    with pytest.raises(ValueError, match="Kc"):
        ObserverPI(Kc=0.02)
    with pytest.raises(ValueError, match="L"):
        ObserverPI(L=-1.0)


def test_constant_load_disturbance_leaves_no_offset():
    """A +20 % propylene feed step at 10 min: the estimator is the integral action."""
    cfg = EnvConfig()
    n = cfg.n_steps
    sched = np.repeat(DEFAULT_PARAMS.packed[None, :], n, axis=0)
    sched[60:, P_X12IN] *= 1.2
    sp = np.full(n, T_REF)
    obs_pi = run_episode(ObserverPI(Kc=-0.02, L=0.3, eta_hat0="nominal"), cfg, sp, sched)
    const = run_episode(ConstantCoolant(), cfg, sp, sched)
    # the disturbance is real: the constant coolant drifts away
    assert abs(const["T"][-1] - T_REF) > 0.5
    assert obs_pi["eta"][-1] > 1.1 * obs_pi["eta"][0]
    # the observer-PI comes back, and its estimate converges to the new heat generation
    assert np.max(np.abs(obs_pi["T"][-60:] - T_REF)) < 0.01
    assert obs_pi["eta_hat"][-1] == pytest.approx(obs_pi["eta"][-1], rel=1e-2)


def test_long_saturation_recovers_without_windup():
    """A setpoint out of reach (300 K) for 20 min, then back to 283 K."""
    cfg = EnvConfig()
    sp = np.full(cfg.n_steps, T_REF)
    sp[30:150] = 300.0
    runs = {
        aw: run_episode(ObserverPI(Kc=-0.02, L=0.5, eta_hat0="nominal", anti_windup=aw), cfg, sp)
        for aw in (True, False)
    }
    good, naive = runs[True], runs[False]
    # the coolant really saturates at its upper bound for most of the 20 minutes
    assert good["saturated"][30:150].sum() > 100
    assert good["T"][149] < 300.0 - 2.0
    # with the applied coolant in the observer, η̂ stays bounded near the true η ...
    assert np.max(np.abs(good["eta_hat"] - good["eta"])) < 0.5
    # ... and the temperature is back within 0.5 K four minutes after the setpoint returns
    after = np.abs(good["T"][150:] - T_REF)
    assert np.all(after[24:] < 0.5)
    # the naive variant (requested coolant in the observer) winds up and pays for it
    assert np.min(naive["eta_hat"]) < -1.0
    assert np.min(naive["T"][150:]) < np.min(good["T"][150:]) - 2.0
    assert np.sum(np.abs(naive["T"][150:] - T_REF) > 0.5) > 2 * np.sum(after > 0.5)


def test_dt_to_zero_converges():
    """The closed loop at dt = 10, 1, 0.1 s: differences shrink at least as first order."""
    L, T0, horizon = 0.2, 285.0, 600.0
    traces = {}
    for dt in (10.0, 1.0, 0.1):
        cfg = EnvConfig(dt=dt, episode_length=horizon)
        r = run_episode(
            ObserverPI(Kc=-0.02, L=L, config=cfg), cfg, np.full(cfg.n_steps, T_REF), T0=T0
        )
        stride = round(10.0 / dt)
        traces[dt] = r["T"][stride - 1 :: stride]  # at t = 10, 20, ..., 600 s
    d1 = np.max(np.abs(traces[10.0] - traces[1.0]))
    d2 = np.max(np.abs(traces[1.0] - traces[0.1]))
    assert d2 < d1
    order = math.log10(d1 / d2)
    assert order > 0.8, f"observed order {order:.2f} (d10-1 = {d1:.3g}, d1-0.1 = {d2:.3g})"


def test_sampled_loop_stability_vs_L():
    """At 10 s, Kc = -0.02: L = 0.5 is well damped, L ≥ 1 is (nearly) undamped; at 1 s all damp."""
    rho10 = {L: sampled_spectral_radius(-0.02, L, 10.0) for L in (0.5, 1.0, 5.0)}
    rho1 = {L: sampled_spectral_radius(-0.02, L, 1.0) for L in (0.5, 1.0, 5.0)}
    assert rho10[0.5] < 0.95
    assert rho10[1.0] > 0.995 and rho10[5.0] > 0.9999
    assert max(rho1.values()) < 0.99


# --- predict plumbing ---------------------------------------------------------------------
@pytest.mark.parametrize("name", ["observer_pi", "observer_pi_paper", "pi_simc", "constant"])
def test_predict_batched_and_unbatched(name):
    env = AlkylationEnv()
    obs, _ = env.reset(seed=3)
    policy = make_policy(name, env)
    a1, s1 = policy.predict(obs)
    assert a1.shape == (1,) and a1.dtype == np.float32
    batch = np.stack([obs, obs, obs])
    a3, s3 = policy.predict(batch, None, np.ones(3, dtype=bool))
    assert a3.shape == (3, 1)
    np.testing.assert_allclose(a3[:, 0], a1[0])
    # continuing rows keep their memory; a row flagged as starting is re-initialised
    obs2, *_ = env.step(a1)
    b = np.stack([obs2, obs2, obs2])
    a_cont, _ = policy.predict(b, s3, np.array([False, True, False]))
    a_new, _ = policy.predict(obs2)
    a_one, _ = policy.predict(obs2[None, :], s1, np.array([False]))
    np.testing.assert_allclose(a_cont[[0, 2], 0], a_one[0, 0], rtol=1e-6)
    np.testing.assert_allclose(a_cont[1, 0], a_new[0], rtol=1e-6)
    # the caller's state is not modified
    a_again, _ = policy.predict(obs2[None, :], s1, np.array([False]))
    np.testing.assert_array_equal(a_again, a_one)


def test_stacked_policy_equals_separate_rollouts():
    pols = [ObserverPI(L=0.3), PIController(tau_c=20.0)]
    stacked = rollout(StackedPolicy(pols, 1), "load", "train", seeds=[0, 0])
    for j, p in enumerate(pols):
        alone = rollout(p, "load", "train", seeds=[0])
        np.testing.assert_allclose(stacked.traces["temperature"][j], alone.traces["temperature"][0])


# --- rivals ------------------------------------------------------------------------------
def test_simc_identification_is_sensible():
    m = identify_fopdt()
    p = DEFAULT_PARAMS
    # the temperature balance alone gives K = γ/(θ+γ), τ = 1/(θ+γ); kinetics shift them a little
    assert m["K"] == pytest.approx(p.gamma / (p.theta + p.gamma), rel=0.05)
    assert m["tau"] == pytest.approx(1.0 / (p.theta + p.gamma), rel=0.15)
    assert 0.0 <= m["delay"] < 10.0
    assert m["delay_total"] == pytest.approx(m["delay"] + 5.0)
    Kp, tau_i = simc_gains(m["K"], m["tau"], m["delay_total"], tau_c=20.0)
    assert Kp == pytest.approx(m["tau"] / (m["K"] * (20.0 + m["delay_total"])))
    assert tau_i == pytest.approx(min(m["tau"], 4 * (20.0 + m["delay_total"])))
    assert Kp > 0 and tau_i > 0


def test_pi_rejects_load_and_recovers_from_saturation():
    cfg = EnvConfig()
    n = cfg.n_steps
    sched = np.repeat(DEFAULT_PARAMS.packed[None, :], n, axis=0)
    sched[60:, P_X12IN] *= 1.2
    r = run_episode(PIController(tau_c=20.0), cfg, np.full(n, T_REF), sched)
    assert np.max(np.abs(r["T"][-60:] - T_REF)) < 0.01
    sp = np.full(n, T_REF)
    sp[30:150] = 300.0
    good = run_episode(PIController(tau_c=20.0), cfg, sp)
    naive = run_episode(PIController(tau_c=20.0, anti_windup=False), cfg, sp)
    assert good["saturated"][30:150].sum() > 100
    off_good = np.abs(good["T"][150:] - T_REF) > 0.5
    assert not off_good[30:].any()
    # without back-calculation the integral winds up: far longer away from the setpoint
    off_naive = np.abs(naive["T"][150:] - T_REF) > 0.5
    assert off_naive.sum() > 2 * off_good.sum()


def test_linearizing_needs_info_and_settles_on_the_nominal_plant():
    cfg = EnvConfig()
    pol = LinearizingController(Kc=-0.02)
    env = AlkylationEnv()
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="state"):
        pol.predict(obs)
    r = run_episode(pol, cfg, np.full(cfg.n_steps, T_REF), T0=286.0)
    # exact linearisation: e(t) ≈ e(0) exp(Kc t) on the nominal plant (up to the hold)
    assert abs(r["T"][-1] - T_REF) < 1e-3
    t = 10.0 * np.arange(1, cfg.n_steps + 1)
    np.testing.assert_allclose(r["T"][:30] - T_REF, 3.0 * np.exp(-0.02 * t[:30]), atol=0.1)


def test_constant_coolant_default_holds_setpoint():
    cfg = EnvConfig()
    r = run_episode(ConstantCoolant(), cfg, np.full(cfg.n_steps, T_REF), T0=T_REF)
    assert np.max(np.abs(r["T"] - T_REF)) < 1e-3
    assert np.all(r["u"] == pytest.approx(273.7, abs=0.1))


# --- registry and tuned defaults ------------------------------------------------------------
def test_registry():
    names = baselines.available()
    assert set(names) >= {"observer_pi", "observer_pi_paper", "pi_simc", "linearizing", "constant"}
    for entry in baselines.POLICIES.values():
        assert entry.description
        assert callable(entry.factory)
    paper = make_policy("observer_pi_paper")
    assert (paper.Kc, paper.L, paper.eta_hat0) == (-0.02, 0.5, 0.0)
    assert make_policy("observer_pi", L=0.7).L == 0.7
    assert make_policy("linearizing").uses_info
    with pytest.raises(ValueError, match="did you mean 'observer_pi'"):
        make_policy("observer_p")
    with pytest.raises(ValueError, match="known: observer_pi"):
        make_policy("mpc")


def test_tuned_json_is_the_argmin_of_its_table():
    data = json.loads(baselines.registry.TUNED_PATH.read_text())
    assert data["dt"] == EnvConfig().dt
    assert {"nominal", "load", "uncertain"} <= set(data["families"])
    for name, rows in data["tables"].items():
        best = min(rows, key=lambda r: r["mean_isec"])
        if best["params"]:
            assert data["defaults"][name] == best["params"]
    assert make_policy("observer_pi").describe()["L"] == data["defaults"]["observer_pi"]["L"]
    # the table shows the sampling instability it claims: L >= 1 never settles at 10 s
    rows = {
        (r["params"]["Kc"], r["params"]["L"]): r
        for r in data["tables"]["observer_pi"]
        if r["params"]["eta_hat0"] == 0.0
    }
    assert rows[(-0.02, 0.5)]["nominal_tail_coolant_std"] < 0.01
    assert rows[(-0.02, 1.0)]["nominal_tail_coolant_std"] > 1.0


def test_tune_end_to_end_tiny(tmp_path, monkeypatch):
    from baselines import tune

    monkeypatch.setattr(
        tune,
        "GRID",
        {"observer_pi": {"Kc": [-0.02], "L": [0.5, 1.0], "eta_hat0": [0.0]}, "constant": {}},
    )
    out = tmp_path / "tuned.json"
    assert (
        tune.main(["--episodes", "1", "--families", "nominal", "--out", str(out), "--quiet"]) == 0
    )
    data = json.loads(out.read_text())
    assert data["command"].startswith("python -m baselines.tune")
    assert data["defaults"]["observer_pi"]["L"] in (0.5, 1.0)
    assert len(data["tables"]["observer_pi"]) == 2
