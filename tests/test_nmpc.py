"""NMPC with an EKF: the reduced model, offset-free control, the oracle, failures."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")

import baselines
from alkyl_gym.env import AlkylationEnv, AlkylationVectorEnv, EnvConfig
from alkyl_gym.episode import Episode
from alkyl_gym.evaluation import rollout
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import DEFAULT_PARAMS, P_GAMMA, P_X12IN
from baselines.estimation import ReducedModel, quasi_steady_fit
from baselines.nmpc import NMPC, NMPCOracle

#: the leaderboard's policies, registered as evaluate.py does
pytestmark = pytest.mark.usefixtures("leaderboard_policies")
T_REF = SETPOINT


def _episode(n: int, step_at: int | None = None, gamma_factor: float = 1.0) -> Episode:
    """Nominal start at 283 K; from ``step_at`` on +30 % propylene; γ scaled throughout."""
    sched = np.tile(DEFAULT_PARAMS.packed, (n, 1))
    sched[:, P_GAMMA] *= gamma_factor
    if step_at is not None:
        sched[step_at:, P_X12IN] *= 1.30
    return Episode(
        "offset",
        "custom",
        DEFAULT_PARAMS,
        setpoint=np.full(n, T_REF),
        schedule=sched,
        initial_temperature=T_REF,
    )


def _run(policy, cfg: EnvConfig, episode: Episode) -> dict[str, np.ndarray]:
    env = AlkylationEnv(config=cfg)
    obs, info = env.reset(options={"episode": episode})
    state = None
    T, u = [], []
    for k in range(cfg.n_steps):
        kw = {}
        if policy.uses_info:
            kw = {
                "info": {"state": info["state"][None], "heat_generation": [info["heat_generation"]]}
            }
        action, state = policy.predict(obs, state, np.array([k == 0]), True, **kw)
        obs, _, term, _, info = env.step(action)
        assert not term
        T.append(info["temperature"])
        u.append(info["coolant_command"])
    return {"T": np.asarray(T), "u": np.asarray(u), "state": state}


def test_quasi_steady_heat_generation_matches_the_full_model():
    """η_ss(T) reproduces the steady states it was not fitted on (between the fit points)."""
    from alkyl_gym.physics.model import coolant_for_temperature, heat_generation

    model = ReducedModel(DEFAULT_PARAMS, 10.0)
    for T in (272.5, 283.0, 291.5):
        _, x = coolant_for_temperature(T, DEFAULT_PARAMS)
        assert model.eta_ss(T) == pytest.approx(heat_generation(x, DEFAULT_PARAMS), rel=1e-5)
    c0, c1, _ = quasi_steady_fit(DEFAULT_PARAMS)
    assert 0.09 < c0 < 0.1 and abs(c1) < 1e-4  # η is set by the feed, barely by T


def test_reduced_model_predicts_the_full_plant():
    """Open loop over 5 min of coolant moves from rest: the reduced model within 0.02 K."""
    cfg = EnvConfig(action_units="kelvin", episode_length=300.0)
    env = AlkylationEnv(config=cfg)
    _, info = env.reset(options={"episode": _episode(cfg.n_steps)})
    model = ReducedModel(DEFAULT_PARAMS, cfg.dt)
    T, uj = info["temperature"], info["coolant"]
    moves = 273.7 + 4.0 * np.sin(np.arange(cfg.n_steps) / 3.0)
    q, lag = model.nominal.vector(), np.zeros(2)
    errs = []
    for u in moves:
        _, _, _, _, info = env.step(np.array([u]))
        T, uj = (float(v) for v in model.step(T, 0.0, uj, u, q, lag))
        errs.append(abs(T - info["temperature"]))
    assert max(errs) < 0.02, max(errs)
    assert max(errs) > 0.0


@pytest.mark.parametrize("name", ["nmpc", "nmpc_oracle"])
def test_offset_free_after_a_propylene_step_on_a_fouled_plant(name):
    """+30 % propylene at t = 10 min and γ −20 % all along: mean |e| over the last 10 min ≤ 0.05 K."""
    cfg = EnvConfig(action_units="kelvin", episode_length=2400.0)
    policy = baselines.make_policy(name, config=cfg)
    out = _run(policy, cfg, _episode(cfg.n_steps, step_at=60, gamma_factor=0.8))
    tail = round(600.0 / cfg.dt)
    err = np.abs(out["T"][-tail:] - T_REF)
    assert err.mean() <= 0.05, err.mean()
    assert policy.stats["failures"] == 0
    # the disturbance did move the loop (the test can fail): the step raised T by > 0.1 K
    assert np.abs(out["T"] - T_REF).max() > 0.1


def test_without_the_offset_state_the_loop_keeps_an_offset():
    """The same plant with the EKF's offset frozen (q_d tiny) leaves a steady error: the
    disturbance state is what makes the loop offset-free."""
    cfg = EnvConfig(action_units="kelvin", episode_length=2400.0)
    policy = NMPC(config=cfg, q_d=1e-12)
    policy.ekf.sigma_d0 = 1e-12
    out = _run(policy, cfg, _episode(cfg.n_steps, step_at=60, gamma_factor=0.8))
    assert np.abs(out["T"][-60:] - T_REF).mean() > 0.05


def test_eta_estimate_converges_to_the_true_heat_generation():
    cfg = EnvConfig(action_units="kelvin", episode_length=1800.0)
    policy = NMPC(config=cfg)
    env = AlkylationEnv(config=cfg)
    obs, info = env.reset(options={"episode": _episode(cfg.n_steps, step_at=30)})
    state = None
    for k in range(cfg.n_steps):
        action, state = policy.predict(obs, state, np.array([k == 0]))
        obs, _, _, _, info = env.step(action)
    assert policy.eta_hat(state)[0] == pytest.approx(info["heat_generation"], rel=1e-3)


def test_batch_rows_are_independent():
    """Two envs in one batch behave as each alone (per-row EKF and warm start)."""
    env = AlkylationVectorEnv(num_envs=2, scenario="nominal", split="train", episode_length=300.0)
    both = rollout(NMPC(env), seeds=[3, 4], env=env)
    env1 = AlkylationVectorEnv(num_envs=1, scenario="nominal", split="train", episode_length=300.0)
    one = rollout(NMPC(env1), seeds=[4], env=env1)
    np.testing.assert_allclose(both.traces["coolant"][1], one.traces["coolant"][0], atol=1e-6)


def test_rate_limit_starts_declared_and_is_learnt_from_the_applied_commands():
    """Cascade's test split declares 0.05–0.3 K/s: the NMPC plans within the lower end until a
    cut request shows the episode's own limit, and plans within that from then on."""
    env = AlkylationEnv(scenario="cascade", split="test", action_units="kelvin")
    policy = NMPC(env, lag_tau="declared")
    assert policy.rate_limit == pytest.approx(0.05) and policy.rate_high == pytest.approx(0.3)
    obs, _ = env.reset(seed=0)
    true_rate = env.episode.values["rate_limit"]
    assert true_rate > 0.055  # the test needs a limit above the declared lower end
    state, learnt = None, []
    for k in range(60):
        action, state = policy.predict(obs, state, np.array([k == 0]))
        obs, _, _, _, _ = env.step(action)
        learnt.append(state[0, policy.RATE])
        # the request never asks for more than the scenario's highest limit allows
        assert abs(float(action[0]) - state[0, policy.U_PREV]) <= 0.3 * env.dt + 1e-4
    assert learnt[0] == pytest.approx(0.05)
    assert learnt[-1] == pytest.approx(true_rate, rel=1e-4)
    assert policy.stats["failures"] == 0


@pytest.mark.parametrize("fault", ["infeasible", "nan"])
def test_solver_failure_falls_back_and_is_counted(fault, monkeypatch):
    """An infeasible bound or a NaN in the model: hold the last coolant, count, carry on."""
    cfg = EnvConfig(action_units="kelvin", episode_length=200.0)
    policy = NMPC(config=cfg)
    calls = {"n": 0}
    bad_steps = {5, 6, 7}
    if fault == "infeasible":
        original = policy._bounds

        def bounds(u_prev):
            calls["n"] += 1
            lo, hi = original(u_prev)
            return (hi + 1.0, lo) if calls["n"] in bad_steps else (lo, hi)

        monkeypatch.setattr(policy, "_bounds", bounds)
    else:
        original_q = policy._model_inputs

        def inputs(rows, info):
            calls["n"] += 1
            q = np.array(original_q(rows, info), dtype=float)
            if calls["n"] in bad_steps:
                q[:, 2] = np.nan
            return q

        monkeypatch.setattr(policy, "_model_inputs", inputs)
    env = AlkylationEnv(config=cfg)
    obs, info = env.reset(options={"episode": _episode(cfg.n_steps, step_at=2)})
    state = None
    cmds, applied = [], []
    for k in range(cfg.n_steps):
        last = float(info["coolant_command"])
        action, state = policy.predict(obs, state, np.array([k == 0]))
        obs, _, term, trunc, info = env.step(action)
        cmds.append(float(action[0]))
        applied.append(last)
        assert np.isfinite(action).all()
    assert trunc and not term
    assert policy.stats["failures"] == len(bad_steps)
    for k in bad_steps:
        assert cmds[k - 1] == pytest.approx(applied[k - 1], abs=1e-4)  # the fallback: hold
    assert policy.stats["solves"] == cfg.n_steps
    # the EKF skips a NaN prediction (keeps its last estimate) and counts it too
    assert policy.stats.get("estimator_failures", 0) == (len(bad_steps) if fault == "nan" else 0)


def test_oracle_needs_info():
    policy = NMPCOracle(config=EnvConfig())
    with pytest.raises(ValueError, match="heat_generation"):
        policy.predict(np.zeros(3, dtype=np.float32))


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="horizon"):
        NMPC(horizon=0)
    with pytest.raises(ValueError, match="moves"):
        NMPC(horizon=5, moves=6)
    with pytest.raises(ValueError, match="q_d"):
        NMPC(q_d=0.0)
    with pytest.raises(ValueError, match="delay"):
        NMPC(delay=-1)


def test_expensive_baselines_are_not_rolled_out_by_the_default_leaderboard():
    """No expensive baseline runs live in a default run (each is a cached row, if any)."""
    from alkyl_gym import leaderboard

    live = [s.name for s in leaderboard.resolve_policies(None) if s.kind == "baseline"]
    assert "nmpc" not in live and "nmpc_oracle" not in live
    named = [s.name for s in leaderboard.resolve_policies(["nmpc"])]
    assert "nmpc" in named


@pytest.mark.slow
@pytest.mark.parametrize("family", ["nominal", "load"])
def test_oracle_no_worse_than_the_tuned_observer_pi(family):
    """On test seeds of nominal and load: the oracle's mean ISEC ≤ the tuned observer-PI's."""
    seeds = [0, 1, 2, 3]
    cost = {}
    for name in ("observer_pi", "nmpc_oracle"):
        env = AlkylationVectorEnv(num_envs=len(seeds), scenario=family, split="test")
        ro = rollout(baselines.make_policy(name, env), seeds=seeds, env=env)
        cost[name] = float(np.nansum(ro.traces["isec"] + ro.traces["penalty"], axis=1).mean())
    assert cost["nmpc_oracle"] <= cost["observer_pi"], cost


# --- the cached leaderboard rows (baselines/cache.py) ---------------------------------------
def test_cached_row_replays_the_live_rollout(tmp_path, monkeypatch):
    """The cache stores an episode's requests; played back through the leaderboard's rollout
    they score exactly what the NMPC scores live on the same seed."""
    from alkyl_gym import leaderboard as lb
    from baselines import cache as rc

    monkeypatch.setenv("ALKYL_GYM_CACHE", str(tmp_path))
    monkeypatch.setattr(rc, "SHIPPED_DIR", tmp_path / "shipped")
    seeds = rc.cache_seeds(1)
    # a leaderboard run reads a built-in family's cache; it is built by its own command
    with pytest.raises(RuntimeError, match="shipped cache"):
        lb.run_job(lb.PolicySpec("nmpc", "cached"), "nominal", seeds)
    from baselines.cached_rows import get_row as _get

    rc.lookup(_get("nmpc"), "nominal", seeds, progress=False)
    cached = lb.run_job(lb.PolicySpec("nmpc", "cached"), "nominal", seeds)
    live = lb.run_job(lb.PolicySpec("nmpc", "baseline"), "nominal", seeds)
    assert cached.seeds == live.seeds == seeds
    np.testing.assert_allclose(cached.metrics["isec"], live.metrics["isec"], rtol=1e-12)
    np.testing.assert_allclose(cached.metrics["iae"], live.metrics["iae"], rtol=1e-9)
    assert list(tmp_path.glob("nmpc_nominal.json"))
    assert not cached.privileged
    from baselines.cached_rows import get_row

    assert get_row("nmpc_oracle").privileged


def test_default_leaderboard_scores_nmpc_from_the_cache():
    from alkyl_gym import leaderboard as lb

    kinds = {s.name: s.kind for s in lb.resolve_policies(None)}
    assert kinds["nmpc"] == kinds["nmpc_oracle"] == kinds["nmpc@family"] == "cached"
