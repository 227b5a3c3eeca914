"""The asymmetric actor-critic (agents/files/privileged.py): the critic reads the true plant, the actor
and every saved policy only the design's features; a trained run deploys on a stripped info."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from agents import load_policy
from agents.cli import main
from agents.env.mixture import Mixture
from agents.env.signals import INFO_KEYS, SIGNALS, PrivilegedSignals
from agents.env.vec_env import AlkylationSB3VecEnv
from agents.files.policy import read_run_config
from agents.files.privileged import PrivilegedCriticPolicy, actor_only
from agents.files.safe_io import ObsNormalizer, read_spec
from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.physics.params import DEFAULT_PARAMS
from tests.test_features import assert_acts_without_privileged_info

#: Every info key that tells more than the observation (tests/test_features.py's and the
#: signals' own): the deployed policy must run without any of them.
HIDDEN = ("state", "params", "heat_generation", "temperature", "coolant", *INFO_KEYS)


def _model(design: str = "residual", n_envs: int = 3) -> tuple[PPO, AlkylationSB3VecEnv]:
    env = AlkylationSB3VecEnv(
        n_envs, Mixture.parse("nominal,uncertain,cascade"), design=design, privileged=True
    )
    n_actor = env.design.obs_size
    kwargs = {"n_actor": n_actor, "net_arch": [32, 32], "log_std_init": -1.0}
    model = PPO(
        PrivilegedCriticPolicy, env, n_steps=16, batch_size=16, policy_kwargs=kwargs, seed=0
    )
    return model, env


def _rows(env: AlkylationSB3VecEnv, steps: int = 30) -> np.ndarray:
    """Observation rows (with their privileged columns) from a short rollout."""
    env.seed(3)
    rows = [env.reset()]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        rows.append(env.step(rng.uniform(-1, 1, (env.num_envs, 1)))[0])
    return np.concatenate(rows)


def test_the_signals_are_the_true_plant_relative_to_the_nominal() -> None:
    """On the nominal plant every parameter signal is 0; on ``uncertain`` they are not; at the
    steady state of the setpoint the heat generation is the nominal one; a stripped info is
    refused with the missing keys named."""
    for family, nonzero in (("nominal", False), ("uncertain", True)):
        env = AlkylationVectorEnv(num_envs=4, scenario=family, split="train")
        signals = PrivilegedSignals(env.nominal_params)
        _, info = env.reset(seed=[1, 2, 3, 4])
        x = signals(info)
        assert x.shape == (4, len(SIGNALS)) and x.dtype == np.float32
        params = x[:, SIGNALS.index("theta") :]
        assert bool(np.any(np.abs(params) > 1e-3)) is nonzero
        if not nonzero:
            np.testing.assert_array_equal(params, 0.0)
        env.close()
    nominal = PrivilegedSignals()
    info = {"temperature": [283.0], "setpoint": [283.0], "heat_generation": [nominal.eta_nom]}
    info |= {"coolant": [270.0], "coolant_command": [270.0], "params": [DEFAULT_PARAMS.packed]}
    np.testing.assert_allclose(nominal(info)[0, :3], [0.0, 1.0, 0.0], atol=1e-6)
    with pytest.raises(KeyError, match="params"):
        nominal({k: v for k, v in info.items() if k != "params"})


def test_the_actor_ignores_the_privileged_columns_and_the_critic_reads_them() -> None:
    """Whatever the privileged columns hold, and however large the actor's weights on them,
    its action distribution is the same; the critic's value moves with them."""
    model, env = _model()
    policy = model.policy
    n = env.design.obs_size
    rows = _rows(env)
    other = rows.copy()
    other[:, n:] = np.random.default_rng(1).normal(0, 5, other[:, n:].shape)
    # weights on the privileged inputs that would dominate the actor if it read them
    with th.no_grad():
        policy.mlp_extractor.policy_net[0].weight[:, n:] = 100.0

    def mean_std(x: np.ndarray) -> tuple[th.Tensor, th.Tensor]:
        # SB3's distribution object is the policy's own, updated in place: copy its numbers
        d = policy.get_distribution(th.as_tensor(x)).distribution
        return d.mean.clone(), d.stddev.clone()

    with th.no_grad():
        (m1, s1), (m2, s2) = mean_std(rows), mean_std(other)
        np.testing.assert_array_equal(m1, m2)
        np.testing.assert_array_equal(s1, s2)
        zero = th.zeros(len(rows), 1)
        logp1 = policy.evaluate_actions(th.as_tensor(rows), zero)[1]
        logp2 = policy.evaluate_actions(th.as_tensor(other), zero)[1]
        np.testing.assert_array_equal(logp1, logp2)
        v1, v2 = (
            policy.predict_values(th.as_tensor(rows)),
            policy.predict_values(th.as_tensor(other)),
        )
        moved = rows.copy()
        moved[:, :n] += 0.5
        m3, _ = mean_std(moved)
    assert float(th.max(th.abs(v1 - v2))) > 1e-3
    # the design's columns do move the actor (the check above could see a change)
    assert float(th.max(th.abs(m3 - m1))) > 1e-4
    env.close()


def test_the_deployed_actor_acts_as_the_training_actor_on_the_design_columns() -> None:
    """:func:`actor_only` on the design's columns gives the training actor's actions, and cuts
    the normalisation statistics to those columns."""
    model, env = _model()
    model.learn(48)  # weights off their initial values
    n = env.design.obs_size
    rows = _rows(env)
    width = rows.shape[1]
    norm = ObsNormalizer(np.arange(width, dtype=float), np.ones(width), 1e-8, 10.0)
    actor, cut = actor_only(model.policy, norm)
    assert not isinstance(actor, PrivilegedCriticPolicy)
    assert actor.observation_space.shape == (n,)
    assert cut is not None and cut.mean.shape == (n,)
    np.testing.assert_array_equal(cut.mean, norm.mean[:n])
    full, _ = model.policy.predict(rows, deterministic=True)
    mine, _ = actor.predict(rows[:, :n], deterministic=True)
    np.testing.assert_allclose(mine, full, rtol=0, atol=1e-6)
    env.close()


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short privileged-critic run on the estimator design (two validations)."""
    pytest.importorskip("casadi")
    out = tmp_path_factory.mktemp("pc")
    argv = [
        "--algo",
        "ppo",
        "--design",
        "estimator",
        "--history",
        "2",
        "--scenario",
        "nominal,load",
        "--timesteps",
        "2048",
        "--n-envs",
        "4",
        "--out",
        str(out),
        "--name",
        "pc",
        "--no-progress",
        "--verbose",
        "0",
        "--hyperparams",
        "privileged_critic=true",
        "n_steps=128",
        "batch_size=128",
        "n_epochs=2",
        "eval_freq=1024",
        "eval_episodes=1",
        "checkpoint_freq=0",
        "design_kwargs={scale: 5.0}",
    ]
    assert main(argv) == 0
    return out / "pc"


def test_a_run_records_the_signals_and_saves_the_actor_alone(run: Path) -> None:
    config = read_run_config(run)
    assert config["privileged_signals"] == list(SIGNALS)
    assert config["hyperparams"]["privileged_critic"] is True
    n = load_policy(run).design.obs_size
    for folder in (run, run / "best"):
        spec = read_spec(folder)
        assert spec["observation_space"]["shape"] == [n]
        assert "PrivilegedCritic" not in spec["policy_class"]
        assert len(spec["normalize"]["mean"]) == n
    # SB3's own file keeps the whole model (for --resume): the critic's extra columns
    model = PPO.load(run / "model.zip", device="cpu")
    assert isinstance(model.policy, PrivilegedCriticPolicy)
    assert model.observation_space.shape == (n + len(SIGNALS),)


def test_the_deployed_policy_reads_nothing_privileged(run: Path) -> None:
    """The loaded actor runs on an env whose info has had every privileged key deleted, and
    requests what it requests on the leaderboard's path."""
    policy = load_policy(run, best=True)
    assert_acts_without_privileged_info(policy, "load", [900_003, 900_004], keys=HIDDEN)


def test_the_pickled_model_and_the_export_load_as_the_same_actor(run: Path, tmp_path: Path) -> None:
    """SB3's model.zip + vecnormalize.pkl (trusted) load as the actor alone too, and so does
    the exported agent, acting as the run's safe files do."""
    from agents.files.runs import export

    pickled_dir = tmp_path / "pickled"
    pickled_dir.mkdir()
    for name in ("config.yml", "model.zip", "vecnormalize.pkl"):
        shutil.copy2(run / name, pickled_dir / name)
    safe = load_policy(run)
    obs = np.random.default_rng(0).normal(0, 0.3, (5, 3)).astype(np.float32)
    expected, _ = safe.predict(obs)
    shipped = export(run, tmp_path / "shipped", best=False)
    for policy in (load_policy(pickled_dir, trust=True), load_policy(shipped)):
        assert policy.model.observation_space.shape == (policy.design.obs_size,)
        action, _ = policy.predict(obs)
        np.testing.assert_allclose(action, expected, rtol=0, atol=1e-6)


def test_a_run_resumes_with_its_critic(run: Path, tmp_path: Path) -> None:
    copy = tmp_path / "pc"
    shutil.copytree(run, copy)
    argv = ["--resume", str(copy), "--timesteps", "512", "--no-progress", "--verbose", "0"]
    assert main(argv) == 0
    assert read_run_config(copy)["num_timesteps"] == 2048 + 512
    assert isinstance(PPO.load(copy / "model.zip", device="cpu").policy, PrivilegedCriticPolicy)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--algo", "sac", "--hyperparams", "privileged_critic=true"], "is for ppo"),
        (["--algo", "ppo", "--hyperparams", "privileged_critic=1"], "true or false"),
        (
            [
                "--algo",
                "ppo",
                "--hyperparams",
                "privileged_critic=true",
                "policy_kwargs={share_features_extractor: true}",
            ],
            "separate feature extractors",
        ),
    ],
)
def test_bad_privileged_settings_are_refused_before_any_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert main([*argv, "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
