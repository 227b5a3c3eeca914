"""The physical challenger (agents/env/physical.py, agents/imitation/physical.py): features from the plant's declarations only.

The design's filter must be the ``nmpc``'s, configured from the same declarations; deployment
must read nothing hidden (the same actions whatever the true plant, for the same observations
and declarations); the training distribution must hold what its file declares; a DAgger run
over it must be reproducible, also when resumed.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

pytest.importorskip("casadi")

from agents.env.designs import make_design
from agents.env.physical import (
    DELAY_SCALE,
    LAG_SCALE,
    NOISE_SCALE,
    RATE_SCALE,
    PhysicalDesign,
    declared_properties,
)
from agents.files.policy import AgentPolicy, load_policy
from agents.imitation.dagger import student_model
from agents.imitation.physical import (
    DISTRIBUTION_FILE,
    draw_plant,
    load_distribution,
    train_physical,
)
from alkyl_gym import yaml_io
from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.evaluation import rollout
from alkyl_gym.scenarios.distributions import RandInt
from alkyl_gym.scenarios.profiles import TARGETS
from baselines.registry import make_policy
from tests.test_features import PRIVILEGED_KEYS, assert_acts_without_privileged_info, strip


def _random_student(seed: int = 0) -> AgentPolicy:
    """An untrained physical student (its weights are random, so every feature moves it)."""
    design = make_design({"name": "physical", "scale": 5.0}, history=2)
    model = student_model("nominal", design, seed, 1)
    return AgentPolicy(model, design, None, name="student")


@pytest.mark.parametrize("family", ["delayed", "cascade"])
def test_the_filter_is_the_nmpcs_under_the_same_declarations(family: str) -> None:
    """Configured for the env, the design's EKF rows equal those of an ``nmpc`` built for the
    same env (its declared delay and lag), step by step, on an env whose info is stripped."""
    env = AlkylationVectorEnv(num_envs=2, scenario=family, split="train")
    nmpc = make_policy("nmpc", env)
    design = PhysicalDesign().for_env(env)
    assert design.ekf.delay == nmpc.delay and design.ekf_settings["lag_tau"] == nmpc.lag_tau
    assert design.rate_limit == nmpc.rate_limit
    obs, info = env.reset(seed=[21, 22])
    state, s_n = design.init_state(2), None
    width = design.ekf.width
    for t in range(40):
        fresh = np.full(2, t == 0)
        design.observe(state, obs, fresh)
        action, s_n = nmpc.predict(obs, s_n, fresh)
        np.testing.assert_allclose(
            state[:, design.state_width - width :], s_n[:, :width], rtol=0, atol=1e-12
        )
        obs, _, _, _, info = env.step(action)
        assert not set(strip(info)) & set(PRIVILEGED_KEYS)
    env.close()


def test_the_declared_features_are_the_scenarios_declarations() -> None:
    """On ``cascade`` (lag 10-60 s, rate limit 0.1-0.5 K/s, no delay, no noise) and ``noisy``
    (noise 0.05-0.3 K) the four declared columns are read off the declared ranges."""
    for family, expected in (
        ("cascade", [0.0, 35.0 / LAG_SCALE, RATE_SCALE / 0.1, 0.0]),
        ("noisy", [0.0, 0.0, 0.0, 0.175 / NOISE_SCALE]),
        ("delayed", [2.0 / DELAY_SCALE, 0.0, 0.0, 0.0]),
    ):
        env = AlkylationVectorEnv(num_envs=1, scenario=family, split="train")
        design = PhysicalDesign(history=1).for_env(env)
        obs, _ = env.reset(seed=[5])
        features = design.observe(design.init_state(1), obs, np.ones(1, dtype=bool))
        # the features are float32, as the policy reads them
        np.testing.assert_allclose(features[0, -4:], expected, rtol=1e-7, atol=1e-12)
        assert features.shape == (1, design.obs_size)
        assert design.obs_size == 3 * 2 + 2 + 4 + 4
        env.close()


def test_deployment_reads_nothing_hidden() -> None:
    """The same observations and declarations give the same actions whatever the hidden plant:
    the policy configured for an env whose episodes, true parameters and state are scrambled
    acts exactly as the one configured for the original env. A changed declaration (the
    control) changes them."""
    policy = _random_student()
    env = AlkylationVectorEnv(num_envs=3, scenario="stress", split="train")
    obs, _ = env.reset(seed=[1, 2, 3])
    stream = [obs]
    bound = policy.for_env(env)
    state, actions = None, []
    for t in range(30):
        action, state = bound.predict(obs, state, np.full(3, t == 0))
        actions.append(action)
        obs, *_ = env.step(action)
        stream.append(obs)
    # the hidden truth scrambled: other episodes (true kinetics, delays, lags, noise drawn
    # anew), and the plant state moved
    other = copy.deepcopy(env)
    other.reset(seed=[901, 902, 903])
    other.step(np.zeros((3, 1), dtype=np.float32))
    assert declared_properties(other) == declared_properties(env)
    rebound = policy.for_env(other)
    state = None
    for t in range(30):
        action, state = rebound.predict(stream[t], state, np.full(3, t == 0))
        np.testing.assert_array_equal(action, actions[t])
    # the control: a plant that declares another dead time is read differently
    delayed = AlkylationVectorEnv(num_envs=3, scenario=env.scenario.replace(delay=RandInt(6, 8)))
    assert declared_properties(delayed)["delay"] == 7 != declared_properties(env)["delay"]
    moved, state = policy.for_env(delayed), None
    differs = False
    for t in range(30):
        action, state = moved.predict(stream[t], state, np.full(3, t == 0))
        differs |= not np.array_equal(action, actions[t])
    assert differs
    env.close()


def test_a_deployed_student_needs_no_info() -> None:
    """Configured for ``delayed``, the student takes no info and requests on an env whose info
    has no privileged key what it requests on the leaderboard's path (rollout)."""
    policy = _random_student(1)
    env = AlkylationVectorEnv(num_envs=2, scenario="delayed", split="train")
    assert_acts_without_privileged_info(policy.for_env(env), "delayed", [7, 8])
    env.close()


def test_rollout_configures_the_policy_for_its_env() -> None:
    """Unconfigured, the student would assume no delay; rollout configures it, so its requests
    on ``delayed`` are those of the policy configured by hand, not the unconfigured one's."""
    policy = _random_student(2)
    seeds = [3, 4]
    env = AlkylationVectorEnv(num_envs=2, scenario="delayed", split="train")
    by_hand = policy.for_env(env)
    r = rollout(policy, "delayed", "train", seeds)
    assert by_hand.design.ekf.delay == 2 and policy.design.ekf.delay == 0
    obs, _ = env.reset(seed=seeds)
    state, unconfigured, s_u = None, [], None
    for t in range(env.config.n_steps):
        action, state = by_hand.predict(obs, state, np.full(2, t == 0))
        a_u, s_u = policy.predict(obs, s_u, np.full(2, t == 0))
        unconfigured.append(np.array_equal(a_u, action))
        np.testing.assert_allclose(
            env.config.action_to_coolant(action).ravel(),
            r.traces["coolant_requested"][:, t],
            rtol=0,
            atol=1e-4,
        )
        obs, *_ = env.step(action)
    assert not all(unconfigured)
    env.close()


def test_the_distribution_holds_what_its_file_declares() -> None:
    """Every profile type and target of the schema is in the template; drawn plants declare
    delays 0-8, lags 0-120 s, rate limits from 0.05 K/s or none, noise 0-0.3 K; a draw
    repeats from its generator."""
    dist = load_distribution()
    profiles = yaml_io.load(DISTRIBUTION_FILE.read_text())["scenario"]["profiles"]
    assert {p["type"] for p in profiles} == {"step", "ramp", "sinusoid", "random_walk"}
    assert {p["target"] for p in profiles} == set(TARGETS)
    assert {p["target"] for p in profiles if p["type"] in ("step", "ramp")} >= {"setpoint"}
    none = 0
    for k in range(200):
        plant = draw_plant(dist, np.random.default_rng(k))
        lo, hi = plant.delay.support
        assert 0 <= lo <= hi <= 8
        lo, hi = plant.lag_tau.support
        assert 0.0 <= lo <= hi <= 120.0
        if plant.rate_limit is None:
            none += 1
        else:
            assert plant.rate_limit.support[0] >= 0.05
        assert 0.0 <= plant.noise_std.support[1] <= 0.3
    assert 20 < none < 80  # about one plant in four declares no rate limit
    a = draw_plant(dist, np.random.default_rng(3)).to_dict()
    assert a == draw_plant(dist, np.random.default_rng(3)).to_dict()


def test_a_bad_distribution_is_refused(tmp_path) -> None:
    spec = yaml_io.load(DISTRIBUTION_FILE.read_text())
    bad = dict(spec, plant={k: v for k, v in spec["plant"].items() if k != "delay_low"})
    (tmp_path / "a.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(ValueError, match=r"missing \[.delay_low.\]"):
        load_distribution(tmp_path / "a.yaml")
    bad = dict(spec, scenario={**spec["scenario"], "delay": 3})
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(bad))
    with pytest.raises(ValueError, match=r"scenario\.delay"):
        load_distribution(tmp_path / "b.yaml")


def test_a_run_repeats_and_resumes(tmp_path) -> None:
    """Two iterations straight, and one iteration then a resume with the larger budget, give
    the same student to the bit; the run loads as a physical policy."""
    hp = {"n_envs": 1, "labels": 720, "n_updates": 20, "eval_every": 0, "history": 1}
    straight = train_physical(seed=3, out=tmp_path, name="straight", hyperparams=hp, verbose=0)
    train_physical(
        seed=3, out=tmp_path, name="resumed", hyperparams={**hp, "labels": 360}, verbose=0
    )
    resumed = train_physical(
        seed=3, out=tmp_path, name="resumed", verbose=0, hyperparams={**hp, "resume": True}
    )
    assert resumed == tmp_path / "resumed"
    a, b = load_policy(straight), load_policy(resumed)
    assert isinstance(a.design, PhysicalDesign)
    assert (straight / "policy.pt").read_bytes() == (resumed / "policy.pt").read_bytes()
    env = AlkylationVectorEnv(num_envs=2, scenario="delayed", split="train")
    obs, _ = env.reset(seed=[1, 2])
    np.testing.assert_array_equal(a.for_env(env).predict(obs)[0], b.for_env(env).predict(obs)[0])
    env.close()
    assert len((resumed / "logs" / "plants.jsonl").read_text().splitlines()) == 2


def test_a_teacher_per_plant_by_its_declared_delay() -> None:
    """``oracle_max_delay``: the oracle teaches the plants that declare at most that delay,
    the run's teacher the others."""
    from agents.imitation.physical import _plants

    dist = load_distribution()
    design = make_design({"name": "physical"}, history=0)
    parts, _, record = _plants(dist, 0, 0, 4, design, "nmpc", oracle_max_delay=4)
    assert {r["teacher"] for r in record} == {"nmpc", "nmpc_oracle"}  # both in these 4 draws
    for part, row in zip(parts, record):
        assert (row["teacher"] == "nmpc_oracle") == (row["delay"] <= 4)
        assert part.privileged == (row["teacher"] == "nmpc_oracle")
        assert part.design.ekf.delay == row["delay"]
        part.env.close()


def test_the_report_pairs_its_ratios() -> None:
    """The report's tables are paired ratios of mean costs (here exactly 2 and 0.5), by family
    and by the held-out plants' declarations."""
    from agents.sweep.physical_report import GROUPS, PHYSICAL, breakdown, held_out_plants, table
    from alkyl_gym.scenarios import SCENARIO_FAMILIES

    plants = held_out_plants(3)
    assert [p.to_dict() for p in plants] == [p.to_dict() for p in held_out_plants(3)]
    ref = {sc: [1.0, 2.0, 3.0] for sc in [*SCENARIO_FAMILIES, PHYSICAL]}
    costs = {
        "observer_pi": ref,
        "nmpc": {sc: [0.5 * c for c in v] for sc, v in ref.items()},
        "arm": {sc: [2.0 * c for c in v] for sc, v in ref.items()},
    }
    rows = table(costs, ["arm"]).splitlines()
    assert len(rows) == 2 + len(SCENARIO_FAMILIES) + 1
    assert (
        rows[2]
        == f"| arm | {next(iter(SCENARIO_FAMILIES))} | 2.000 [2.000, 2.000] | 4.000 [4.000, 4.000] |"
    )
    lines = breakdown(costs, plants).splitlines()
    assert len(lines) == 2 + len(GROUPS)
    assert "| observer_pi × nmpc | arm × nmpc |" in lines[0]
