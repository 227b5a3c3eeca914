"""Agent designs (agents/env/designs.py): the transforms, their offsets, and training = deployment."""

from __future__ import annotations

import numpy as np
import pytest

from agents.env.designs import DESIGNS, IncrementalDesign, IntegralDesign, make_design
from agents.env.vec_env import AlkylationSB3VecEnv
from agents.files.policy import AgentPolicy
from alkyl_gym.env import EnvConfig
from alkyl_gym.evaluation import rollout
from alkyl_gym.scenarios import Scenario
from baselines.registry import make_policy

CONFIG = EnvConfig()


class Constant:
    """Stands in for an SB3 model: the same output for every observation."""

    def __init__(self, a: float) -> None:
        self.a = a

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        return np.full((obs.shape[0], 1), self.a, dtype=np.float32), None


class Squash:
    """A fixed nonlinear map of the features: a deterministic stand-in for a trained policy."""

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        w = np.linspace(-1.0, 1.0, obs.shape[1])
        return np.tanh(obs @ w)[:, None].astype(np.float32), None


def _obs(y: float, ref: float, u: float) -> np.ndarray:
    """An env observation for measurement ``y``, setpoint ``ref`` and last coolant ``u`` [K]."""
    return np.array(
        [[(y - 283.0) / 10.0, (ref - 283.0) / 10.0, (u - CONFIG.u_mid) / CONFIG.u_half]],
        dtype=np.float32,
    )


#: A sustained upset built here, nowhere in training: +35 % propylene at 900 s on a plant whose
#: heat transfer is 25 % below the nominal model's.
PROPYLENE_STEP = Scenario.from_dict(
    {
        "name": "propylene_step_fouled",
        "initial_temperature": 283.0,
        "setpoint": 283.0,
        "profiles": [{"type": "step", "target": "x12_in", "t0": 900.0, "amplitude": 0.35}],
        "uncertainty": {"gamma_factor": 0.75},
    }
)


def _steady_offset(policy: AgentPolicy) -> float:
    """Mean |T - T_ref| over the last 10 minutes of the hour [K]."""
    r = rollout(policy, PROPYLENE_STEP, "custom", [1])
    return float(np.mean(np.abs(r.traces["temperature"][0, -60:] - 283.0)))


def test_naive_residual_leaves_the_predicted_offset_and_the_rejected_one_none():
    """A constant residual Δu: fed the applied coolant, the observer-PI settles at
    e = -γ Δu / Kc; fed its own share, η̂ absorbs Δu and the loop is offset-free."""
    naive = make_design("residual", CONFIG, observer_input="applied")
    rejected = make_design("residual", CONFIG, observer_input="pi_share")
    a = 0.5
    du = a * naive.scale
    predicted = -naive.pi.gamma * du / naive.pi.Kc  # [K], the nominal γ the observer uses
    assert predicted > 0.2  # large enough to be told from zero
    e_naive = _steady_offset(AgentPolicy(Constant(a), naive))
    e_rejected = _steady_offset(AgentPolicy(Constant(a), rejected))
    assert e_naive == pytest.approx(predicted, rel=0.02)
    assert e_rejected < 0.005
    # with no residual the two are the observer-PI, and it holds the setpoint too
    assert _steady_offset(AgentPolicy(Constant(0.0), naive)) < 0.005


@pytest.mark.parametrize("scenario", ["load", "cascade", "startup"])
def test_residual_with_zero_output_is_the_tuned_observer_pi(scenario):
    seeds = [900_010, 900_011, 900_012]
    agent = rollout(
        AgentPolicy(Constant(0.0), make_design("residual", CONFIG)), scenario, "train", seeds
    )
    pi = rollout(make_policy("observer_pi"), scenario, "train", seeds)
    np.testing.assert_array_equal(agent.traces["coolant"], pi.traces["coolant"])


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_training_env_and_deployed_policy_act_alike(name):
    """The VecEnv (training) and AgentPolicy on the plain env (the leaderboard) are one design."""
    seeds = [900_020, 900_021]
    design = make_design(name, CONFIG, history=2)
    model = Squash()
    env = AlkylationSB3VecEnv(2, "load", design=design)
    env.seed(seeds[0])
    feats = env.reset()
    isec = []
    for _ in range(50):
        action, _ = model.predict(feats)
        feats, _, _, infos = env.step(action)
        isec.append([i["isec"] for i in infos])
    r = rollout(AgentPolicy(model, make_design(name, CONFIG, history=2)), "load", "train", seeds)
    np.testing.assert_allclose(np.array(isec).T, r.traces["isec"][:, :50], rtol=1e-12)


def test_incremental_moves_from_the_applied_coolant_and_hides_its_level():
    d = IncrementalDesign(CONFIG, history=1, du_max=2.0)
    s = d.init_state(1)
    f0 = d.observe(s, _obs(284.0, 283.0, 275.0))
    u = CONFIG.action_to_coolant(d.act(s, np.array([[0.5]]))).reshape(-1)
    assert u[0] == pytest.approx(276.0)
    f1 = d.observe(s, _obs(284.0, 283.0, 276.0), np.zeros(1, bool))
    assert f1[0, 1] == pytest.approx(0.5)  # the applied move, over du_max
    # the same errors and moves at another coolant level are the same input
    s2 = d.init_state(1)
    g0 = d.observe(s2, _obs(284.0, 283.0, 270.0))
    d.act(s2, np.array([[0.5]]))
    g1 = d.observe(s2, _obs(284.0, 283.0, 271.0), np.zeros(1, bool))
    np.testing.assert_allclose(f0, g0, atol=1e-6)
    np.testing.assert_allclose(f1, g1, atol=1e-6)
    # clipped at the coolant bounds
    s3 = d.init_state(1)
    d.observe(s3, _obs(284.0, 283.0, CONFIG.u_low + 0.5))
    assert CONFIG.action_to_coolant(d.act(s3, np.array([[-1.0]]))).reshape(-1)[0] == pytest.approx(
        CONFIG.u_low
    )


def test_integral_accumulates_clamps_and_holds_at_a_bound():
    d = IntegralDesign(CONFIG, history=0, i_max=50.0, i_scale=10.0)
    s = d.init_state(1)
    f = d.observe(s, _obs(284.0, 283.0, 275.0))
    assert f[0, -1] == 0.0  # an episode starts with no integral
    f = d.observe(s, _obs(284.0, 283.0, 275.0), np.zeros(1, bool))
    assert f[0, -1] == pytest.approx(1.0 * CONFIG.dt / 10.0)
    for _ in range(20):
        f = d.observe(s, _obs(284.0, 283.0, 275.0), np.zeros(1, bool))
    assert f[0, -1] == pytest.approx(50.0 / 10.0)  # clamped at i_max
    # too hot with the coolant at its lower bound: the integral holds
    s2 = d.init_state(1)
    d.observe(s2, _obs(284.0, 283.0, CONFIG.u_low))
    f = d.observe(s2, _obs(284.0, 283.0, CONFIG.u_low), np.zeros(1, bool))
    assert f[0, -1] == 0.0
    f = d.observe(s2, _obs(282.0, 283.0, CONFIG.u_low), np.zeros(1, bool))
    assert f[0, -1] == pytest.approx(-1.0 * CONFIG.dt / 10.0)  # unwinds the other way


@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_a_recorded_design_rebuilds_itself(name):
    d = make_design(name, CONFIG, history=3)
    again = make_design(d.describe(), CONFIG)
    assert again.describe() == d.describe()
    assert d.observation_space().shape == (d.obs_size,)


def test_bad_designs_are_refused_by_name():
    with pytest.raises(ValueError, match="did you mean 'residual'"):
        make_design("residul")
    with pytest.raises(ValueError, match="`scale` must be a positive number"):
        make_design("residual", scale=-1.0)
    with pytest.raises(ValueError, match="observer_input"):
        make_design("residual", observer_input="requested")
    with pytest.raises(ValueError, match="does not take these settings"):
        make_design("integral", du_max=1.0)
    with pytest.raises(ValueError, match="`history` must be an integer"):
        make_design("window", history=-1)
