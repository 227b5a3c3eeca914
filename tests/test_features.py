"""Estimator features (agents/env/features.py): the agent's filter is the NMPC's, fed the same stream."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

pytest.importorskip("casadi")

from agents.env.designs import make_design
from agents.env.features import EstimatorDesign, ekf_defaults
from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.evaluation import rollout
from baselines.registry import make_policy

#: What a privileged controller reads from ``info``; a deployed agent must need none of it.
PRIVILEGED_KEYS = ("state", "params", "heat_generation", "temperature")


def strip(info: dict, keys: tuple[str, ...] = PRIVILEGED_KEYS) -> dict:
    """``info`` without the plant's hidden truth (``keys``)."""
    return {k: v for k, v in info.items() if k not in keys}


def assert_acts_without_privileged_info(
    policy,
    scenario: str,
    seeds: list[int],
    keys: tuple[str, ...] = PRIVILEGED_KEYS,
    atol: float = 1e-4,
) -> None:
    """``policy``'s interface takes no info, and on an env whose info has had every privileged
    key (``keys``) deleted it requests the coolant it requests on the leaderboard's path (to
    ``atol`` K)."""
    assert not getattr(policy, "uses_info", False)
    assert "info" not in inspect.signature(policy.predict).parameters
    ref = rollout(policy, scenario, "train", seeds)
    n = len(seeds)
    env = AlkylationVectorEnv(num_envs=n, scenario=scenario, split="train")
    obs, info = env.reset(seed=seeds)
    state = None
    requested = np.full((n, env.config.n_steps), np.nan)
    for t in range(env.config.n_steps):
        info = strip(info, keys)
        assert not set(info) & set(keys)
        action, state = policy.predict(obs, state, np.full(n, t == 0))
        requested[:, t] = env.config.action_to_coolant(action).ravel()
        obs, _, term, trunc, info = env.step(action)
        assert not (term | trunc).any() or t == env.config.n_steps - 1
    env.close()
    # the same requests as on the leaderboard's path, which leaves info as the env makes it
    np.testing.assert_allclose(requested, ref.traces["coolant_requested"], rtol=0, atol=atol)


@pytest.mark.parametrize("family", ["noisy", "load"])
def test_the_designs_filter_is_the_nmpcs_step_by_step(family: str) -> None:
    """Driven by the NMPC on an env whose info is stripped, the design's EKF rows equal the
    NMPC's own (z and P) at every step: the agent reads exactly the NMPC's estimate."""
    env = AlkylationVectorEnv(num_envs=2, scenario=family, split="train")
    nmpc = make_policy("nmpc", env, delay=0, lag_tau=0.0)
    design = EstimatorDesign()
    assert (
        design.ekf_settings["r"] == nmpc.spec["r"]
        and design.ekf_settings["q_d"] == nmpc.spec["q_d"]
    )
    obs, info = env.reset(seed=[11, 12])
    state = design.init_state(2)
    s_n = None
    width = design.ekf.width
    for t in range(40):
        fresh = np.full(2, t == 0)
        features = design.observe(state, obs, fresh)
        action, s_n = nmpc.predict(obs, s_n, fresh)
        rows = state[:, design.state_width - width :]  # the filter is the last memory
        np.testing.assert_allclose(rows, s_n[:, :width], rtol=0, atol=1e-12)
        # the η̂ feature is the NMPC's own η̂, on the design's scale
        np.testing.assert_allclose(
            features[:, -2] * design.eta_scale, nmpc.eta_hat(s_n), rtol=1e-5, atol=1e-9
        )
        obs, _, term, trunc, info = env.step(action)
        info = strip(info)
        assert not (set(info) & set(PRIVILEGED_KEYS))
        assert not (term | trunc).any()
    env.close()


def test_the_estimate_tracks_a_hidden_load() -> None:
    """On a plant whose heat generation is off the nominal (``uncertain``), the offset
    feature moves away from zero: the filter sees what the observation alone shows."""
    env = AlkylationVectorEnv(num_envs=2, scenario="uncertain", split="train")
    design = make_design("estimator")
    pi = make_policy("observer_pi", env)
    obs, _ = env.reset(seed=[3, 4])
    state, s_pi = design.init_state(2), None
    d_hat = []
    for t in range(120):
        fresh = np.full(2, t == 0)
        features = design.observe(state, obs, fresh)
        d_hat.append(features[:, -3])
        action, s_pi = pi.predict(obs, s_pi, fresh)
        obs, *_ = env.step(action)
    d_hat = np.array(d_hat)
    assert np.all(d_hat[0] == 0.0)  # starts at d = 0
    assert np.all(np.abs(d_hat[-1]) > 1e-3)
    assert np.all(np.isfinite(d_hat))
    env.close()


def test_the_design_round_trips_through_its_record() -> None:
    design = make_design("estimator", history=2, scale=3.0, q_d=2e-4, delay=2, lag_tau=30.0)
    again = make_design(design.describe())
    assert again.describe() == design.describe()
    assert isinstance(again, EstimatorDesign)
    assert design.obs_size == 3 * 3 + 2 + EstimatorDesign.N_ESTIMATE
    assert design.ekf.delay == 2
    assert design.ekf_settings == {**ekf_defaults(), "q_d": 2e-4, "delay": 2, "lag_tau": 30.0}


@pytest.mark.parametrize(
    ("setting", "value"), [("delay", -1), ("delay", 1.5), ("lag_tau", -3.0), ("q_d", 0.0)]
)
def test_bad_filter_settings_are_refused(setting: str, value: float) -> None:
    with pytest.raises(ValueError, match=setting):
        make_design("estimator", **{setting: value})


@pytest.mark.parametrize(("delay", "lag_tau"), [(0, 0.0), (2, 30.0)])
def test_the_batched_filter_is_the_row_by_row_one(delay: int, lag_tau: float) -> None:
    """EKF.predict_batch / correct_batch (what the design runs) against predict / correct on
    each row (what the NMPC runs): equal to rounding on 50 steps of 7 filters."""
    design = make_design("estimator", delay=delay, lag_tau=lag_tau)
    assert isinstance(design, EstimatorDesign)
    ekf, q = design.ekf, design.model.nominal.vector()
    rng = np.random.default_rng(1)
    n = 7
    batch = np.zeros((n, ekf.width))
    for i in range(n):
        ekf.init(batch[i], 283.0 + rng.normal(0, 0.5), 278.0 + rng.normal(0, 2))
    rows = batch.copy()
    for _ in range(50):
        u = 275.0 + rng.uniform(-5, 5, n)
        y = 283.0 + rng.normal(0, 0.3, n)
        ekf.predict_batch(batch, u, q)
        ekf.correct_batch(batch, y)
        for i in range(n):
            ekf.predict(rows[i], float(u[i]), q)
            ekf.correct(rows[i], float(y[i]))
        np.testing.assert_allclose(batch, rows, rtol=1e-12, atol=1e-14)
    assert np.abs(batch[:, 1]).max() > 0  # the offset estimate moved: a real test


def test_a_bank_of_filters_adds_their_features_and_keeps_the_first() -> None:
    """A bank adds four features per filter, the first filter's are the single design's, and
    the bank's filters are filters of their own (a 10x faster q_d estimates another offset)."""
    one = make_design("estimator", history=2)
    bank = make_design("estimator", history=2, bank=[{"q_d": 1e-3}, {"r": 0.3}])
    assert isinstance(bank, EstimatorDesign) and isinstance(one, EstimatorDesign)
    assert bank.obs_size == one.obs_size + 8
    assert make_design(bank.describe()).describe() == bank.describe()
    env = AlkylationVectorEnv(num_envs=2, scenario="load", split="train")
    obs, _ = env.reset(seed=[900_001, 900_002])
    s1, s3 = one.init_state(2), bank.init_state(2)
    policy = make_policy("observer_pi", env)
    state = None
    d_slow, d_fast = [], []
    for t in range(120):
        f1 = one.observe(s1, obs, np.full(2, t == 0))
        f3 = bank.observe(s3, obs, np.full(2, t == 0))
        np.testing.assert_array_equal(f3[:, : one.obs_size], f1)
        k = one.obs_size
        d_slow.append(f3[:, k - 3])
        d_fast.append(f3[:, k + 1])
        action, state = policy.predict(obs, state, np.full(2, t == 0))
        obs, *_ = env.step(action)
    env.close()
    d_slow_a, d_fast_a = np.array(d_slow), np.array(d_fast)
    assert (
        np.abs(d_fast_a).max() > 0
        and np.abs(d_fast_a - d_slow_a).max() > 1e-3 * np.abs(d_slow_a).max()
    )
    with pytest.raises(ValueError, match="bank"):
        make_design("estimator", bank=[{"q_x": 1.0}])
