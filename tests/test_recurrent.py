"""RecurrentPPO (``--algo recurrent_ppo``): train.py on a tiny budget, the exported policy against
SB3's own ``predict``, the LSTM state carried per env and reset at an episode's start, resume, and
a deployed policy that reads nothing privileged."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecNormalize

from agents import load_policy
from agents.cli import main
from agents.common.callbacks import episode_costs, validation_seeds
from agents.env.vec_env import AlkylationSB3VecEnv
from agents.files.policy import read_run_config
from alkyl_gym.env import AlkylationVectorEnv
from alkyl_gym.evaluation import rollout
from tests.test_features import assert_acts_without_privileged_info

#: A few LSTM units that are not sb3-contrib's default (256): the agent file must say so.
HIDDEN = 8
TINY = [
    "--algo",
    "recurrent_ppo",
    "--scenario",
    "nominal,load",
    "--n-envs",
    "2",
    "--timesteps",
    "128",
    "--no-progress",
    "--verbose",
    "0",
    "--hyperparams",
    "n_steps=32",
    "batch_size=32",
    "n_epochs=2",
    "eval_freq=64",
    "eval_episodes=2",
    "checkpoint_freq=0",
    f"policy_kwargs={{lstm_hidden_size: {HIDDEN}, net_arch: [16]}}",
]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two updates of 2 envs x 32 steps, validated after each (at 64 and 128 steps)."""
    out = tmp_path_factory.mktemp("rppo")
    assert main([*TINY, "--out", str(out), "--name", "r"]) == 0
    return out / "r"


def test_a_run_keeps_its_best_model_and_the_lstm(run: Path) -> None:
    config = read_run_config(run)
    assert config["algo"] == "recurrent_ppo" and config["design"]["name"] == "residual"
    assert config["hyperparams"]["policy"] == "MlpLstmPolicy" and config["num_timesteps"] == 128
    rows = (run / "logs" / "validation.csv").read_text().splitlines()[1:]
    assert [r.split(",")[0] for r in rows] == ["64", "128"]
    for best in (False, True):
        policy = load_policy(run, best=best)
        assert policy.lstm_shape == (1, HIDDEN)
        assert policy.describe() == {"algo": "RecurrentPPO", "history": 8, "lstm": f"1x{HIDDEN}"}
        assert policy.state_width == policy.design.state_width + 2 * HIDDEN


def test_the_exported_policy_acts_as_sb3s_recurrent_ppo(run: Path) -> None:
    """Over a whole episode of two envs: the policy loaded from policy.pt + policy.json, on the
    plain env, requests exactly what SB3's RecurrentPPO.predict (model.zip, its VecNormalize,
    the training VecEnv's design, the LSTM state threaded SB3's way) requests."""
    from sb3_contrib import RecurrentPPO

    seeds = [5, 6]
    exported = rollout(load_policy(run), "load", "train", seeds)
    assert not exported.terminated.any()
    model = RecurrentPPO.load(run / "model.zip", device="cpu")  # made by this test: trusted
    config = read_run_config(run)
    venv = AlkylationSB3VecEnv(2, "load", design=config["design"])
    env = VecNormalize.load(str(run / "vecnormalize.pkl"), venv)
    env.training, env.norm_reward = False, False
    env.seed(seeds[0])
    obs = env.reset()
    lstm, starts = None, np.ones(2, dtype=bool)
    requested = np.empty((2, venv.config.n_steps))
    for t in range(venv.config.n_steps):
        action, lstm = model.predict(obs, lstm, starts, deterministic=True)
        env.step_async(action)
        assert venv._actions is not None  # the env action the design made of the model's
        requested[:, t] = venv.config.action_to_coolant(venv._actions).ravel()
        obs, _, dones, _ = env.step_wait()
        starts = dones
    np.testing.assert_array_equal(requested, exported.traces["coolant_requested"])
    # the memory matters: the same model with its LSTM reset at every step requests otherwise
    forgetful = load_policy(run)
    lstm_cols = slice(forgetful.design.state_width, None)
    state = None
    obs2, _ = (penv := AlkylationVectorEnv(num_envs=2, scenario="load")).reset(seed=seeds)
    diffs = []
    for t in range(60):
        action, state = forgetful.predict(obs2, state, np.full(2, t == 0))
        state[:, lstm_cols] = 0.0
        diffs.append(penv.config.action_to_coolant(action).ravel() - requested[:, t])
        obs2, *_ = penv.step(action)
    assert np.max(np.abs(diffs[1:])) > 1e-4
    penv.close()


def _observations(seed: int, n: int) -> np.ndarray:
    """(n, obs) of one observer-PI-driven episode: an observation stream to replay."""
    from baselines.registry import make_policy

    env = AlkylationVectorEnv(num_envs=1, scenario="load", split="train")
    pi = make_policy("observer_pi")
    obs, _ = env.reset(seed=[seed])
    out, state = [], None
    for t in range(n):
        out.append(obs[0].copy())
        action, state = pi.predict(obs, state, np.array([t == 0]))
        obs, *_ = env.step(action)
    env.close()
    return np.array(out)


def test_state_resets_at_episode_start_and_envs_do_not_leak(run: Path) -> None:
    """Env 0 plays episode A; env 1 plays k steps of episode B, then starts A afresh. Env 1
    then acts as env 0 did from A's first step (its design and LSTM reset), and env 0 acts as
    it does alone (nothing crosses between the rows of a batch)."""
    policy = load_policy(run)
    T, k = 40, 15
    a, b = _observations(11, T), _observations(12, k)
    lstm_cols = slice(policy.design.state_width, None)

    def play(stream: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        state, actions, states = None, [], []
        for t in range(stream.shape[1]):
            action, state = policy.predict(stream[:, t], state, starts[:, t])
            actions.append(action[:, 0])
            states.append(state.copy())
        return np.array(actions).T, np.array(states).swapaxes(0, 1)

    first = np.zeros((1, T), bool)
    first[0, 0] = True
    alone, alone_states = play(a[None], first)
    both_starts = np.zeros((2, T), bool)
    both_starts[:, 0] = True
    both_starts[1, k] = True
    both = np.stack([a, np.concatenate([b, a[: T - k]])])
    actions, states = play(both, both_starts)
    np.testing.assert_allclose(actions[0], alone[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(actions[1, k:], alone[0, : T - k], rtol=0, atol=1e-6)
    np.testing.assert_allclose(
        states[1, k:, lstm_cols], alone_states[0, : T - k, lstm_cols], rtol=0, atol=1e-6
    )
    # without the episode start env 1 carries episode B's memory into A and acts otherwise
    carried, _ = play(both, np.pad(both_starts[:, :1], ((0, 0), (0, T - 1))))
    assert np.max(np.abs(carried[1, k:] - alone[0, : T - k])) > 1e-4


def test_validation_scores_the_policy_as_deployed(run: Path) -> None:
    """The validation that kept best/ scored what best/ deploys: the exported policy's mean
    ISEC on the validation seeds, each family's rollout carrying its state per env."""
    rows = [r.split(",") for r in (run / "logs" / "validation.csv").read_text().splitlines()[1:]]
    row = [r for r in rows if r[5] == "1"][-1]
    policy = load_policy(run, best=True)
    seeds = validation_seeds(2)
    mean = np.mean([episode_costs(policy, sc, seeds)["mean_isec"] for sc in ("nominal", "load")])
    assert float(row[1]) == pytest.approx(mean, rel=1e-5)


def test_the_deployed_policy_reads_nothing_privileged(run: Path) -> None:
    """The loaded policy takes no info, and on an env whose info has had every privileged key
    deleted it requests exactly what it requests on the leaderboard's path."""
    policy = load_policy(run, best=True)
    assert_acts_without_privileged_info(policy, "load", [900_003, 900_004], atol=0.0)


def test_resume_continues_the_recurrent_run(run: Path, tmp_path: Path) -> None:
    copy = tmp_path / "r"
    shutil.copytree(run, copy)
    argv = ["--resume", str(copy), "--timesteps", "64", "--no-progress", "--verbose", "0"]
    assert main(argv) == 0
    config = read_run_config(copy)
    assert config["num_timesteps"] == 192 and len(config["resumes"]) == 1
    assert load_policy(copy).lstm_shape == (1, HIDDEN)


REFUSED = "recurrent_ppo does not accept these hyperparameters"


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("policy=MlpPolicy", REFUSED),
        ("policy_kwargs={n_lstm_layers: 0}", REFUSED),
        ("n_steps=zero", "`n_steps` must be a number"),
    ],
    ids=["feed-forward-policy", "no-lstm-layers", "not-a-number"],
)
def test_bad_hyperparameters_give_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], override: str, message: str
) -> None:
    argv = ["--algo", "recurrent_ppo", "--scenario", "nominal", "--out", str(tmp_path / "o")]
    assert main([*argv, "--no-progress", "--hyperparams", override]) == 2
    err = capsys.readouterr().err
    assert err.startswith("train.py: error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
