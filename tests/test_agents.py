"""Agents: the SB3 VecEnv adapter, train.py end to end on tiny budgets, loading and the shipped models."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3.common.vec_env import DummyVecEnv

import agents
import alkyl_gym
from agents import load_policy, shipped_agents
from agents.cli import main
from agents.env.designs import Design
from agents.env.mixture import Mixture
from agents.env.vec_env import AlkylationSB3VecEnv
from agents.files.policy import AgentPolicy
from agents.registry import ALGOS
from alkyl_gym.evaluation import rollout

# tiny budgets: one validation at the end, on two episodes
TINY = ["--n-envs", "2", "--no-progress", "--verbose", "0"]
TINY_HP = {
    "ppo": ["n_steps=32", "batch_size=32", "n_epochs=2"],
    "recurrent_ppo": ["n_steps=32", "batch_size=32", "n_epochs=2"],
    "sac": ["learning_starts=32", "batch_size=32"],
    "td3": ["learning_starts=32", "batch_size=32"],
}
COMMON_HP = ["eval_freq=0", "eval_episodes=2", "checkpoint_freq=64"]


def _train(tmp_path, algo: str, seed: int = 0, steps: int = 96, name: str | None = None) -> int:
    argv = ["--algo", algo, "--scenario", "nominal", "--seed", str(seed), "--timesteps", str(steps)]
    argv += ["--out", str(tmp_path), *TINY, "--hyperparams", *TINY_HP[algo], *COMMON_HP]
    if name:
        argv += ["--name", name]
    return main(argv)


# --- the VecEnv adapter --------------------------------------------------------------------------
def test_adapter_matches_dummy_vec_env_semantics():
    """Same seeds and actions: the batched adapter gives what SB3's DummyVecEnv over the single env
    gives, including terminal_observation, TimeLimit.truncated and the same-step reset."""
    n, steps = 3, 5
    kwargs = {"episode_length": 10.0 * steps}
    ours = AlkylationSB3VecEnv(n, "load", **kwargs)
    ref = DummyVecEnv(
        [lambda: gym.make("Alkylation-v1", scenario="load", max_episode_steps=steps, **kwargs)] * n
    )
    ours.seed(7)
    ref.seed(7)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(2 * steps + 2):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-6)
        np.testing.assert_allclose(r1, r2, rtol=1e-6)
        for a_info, b_info in zip(i1, i2):
            assert a_info["TimeLimit.truncated"] == b_info["TimeLimit.truncated"]
            assert ("terminal_observation" in a_info) == ("terminal_observation" in b_info)
            if "terminal_observation" in a_info:
                ended += 1
                np.testing.assert_allclose(
                    a_info["terminal_observation"], b_info["terminal_observation"], atol=1e-6
                )
                assert a_info["TimeLimit.truncated"]
    assert ended == 2 * n  # every sub-env ended twice, at steps 5 and 10


def test_adapter_window_and_mixture():
    env = AlkylationSB3VecEnv(4, Mixture.parse("nominal,startup"), history=2, episode_length=30.0)
    assert env.observation_space.shape == (9,)
    assert env.get_attr("scenario")[0].name == "nominal"
    assert env.get_attr("scenario")[3].name == "startup"
    env.seed(0)
    obs = env.reset()
    # at a start the window repeats the first frame
    np.testing.assert_array_equal(obs[:, :3], obs[:, 3:6])
    prev = obs.copy()
    obs, _, dones, infos = env.step(np.zeros((4, 1), dtype=np.float32))
    np.testing.assert_array_equal(obs[:, 3:6], prev[:, :3])  # the newest frame moved back
    obs, _, dones, infos = env.step(np.zeros((4, 1), dtype=np.float32))
    obs, _, dones, infos = env.step(np.zeros((4, 1), dtype=np.float32))
    assert dones.all()
    for i in range(4):
        term = infos[i]["terminal_observation"]
        assert term.shape == (9,) and not np.array_equal(term[:3], term[3:6])
        np.testing.assert_array_equal(obs[i, :3], obs[i, 6:9])  # fresh window after the reset


def test_observation_window_resets_masked_rows():
    w = Design(history=1)
    state = w.init_state(2)
    w.observe(state, np.array([[1, 1, 1], [2, 2, 2]], dtype=np.float32))
    v = w.observe(state, np.array([[3, 3, 3], [4, 4, 4]], dtype=np.float32), np.zeros(2, bool))
    np.testing.assert_array_equal(v, [[3, 3, 3, 1, 1, 1], [4, 4, 4, 2, 2, 2]])
    v = w.observe(state, np.array([[5, 5, 5], [6, 6, 6]], dtype=np.float32), np.array([0, 1], bool))
    np.testing.assert_array_equal(v, [[5, 5, 5, 3, 3, 3], [6, 6, 6, 6, 6, 6]])


# --- train.py end to end -------------------------------------------------------------------------
@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_train_save_load_predict(tmp_path, algo):
    assert _train(tmp_path, algo) == 0
    run = tmp_path / f"{algo}_nominal_s0"
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["algo"] == algo and config["seed"] == 0 and config["num_timesteps"] >= 96
    assert config["hyperparams"]["n_envs"] == 2 and "stable_baselines3" in config["versions"]
    assert (run / "command.txt").read_text().startswith("python train.py --algo " + algo)
    for f in ("model.zip", "vecnormalize.pkl", "best/model.zip", "logs/progress.csv"):
        assert (run / f).is_file(), f
    # beside SB3's pickles (for --resume), the files evaluation loads without running code
    for f in ("policy.pt", "policy.json", "best/policy.pt", "best/policy.json"):
        assert (run / f).is_file(), f
    assert len((run / "logs" / "validation.csv").read_text().splitlines()) >= 2
    assert list((run / "checkpoints").glob("*.zip"))
    policy = load_policy(run)
    assert isinstance(policy, AgentPolicy) and policy.obs_mean is not None
    r = rollout(policy, "nominal", "test", [10_000_000, 10_000_001])
    assert r.length.tolist() == [360, 360] or r.terminated.any()
    assert np.isfinite(r.traces["coolant"][:, : r.length.min()]).all()
    actions, state = policy.predict(np.zeros((3, 3), dtype=np.float32))
    assert actions.shape == (3, 1) and np.all(np.abs(actions) <= 1.0)
    assert state.shape == (3, policy.state_width)
    if algo == "recurrent_ppo":  # its YAML's residual design, then the LSTM's 2 x 64 states
        assert policy.design.name == "residual"
        assert policy.state_width == policy.design.state_width + 2 * 64
    else:
        assert policy.state_width == policy.design.state_width == (policy.history + 1) * 3
    # the run's best/ folder loads as the best model, the same as best=True
    obs = np.random.default_rng(0).uniform(-0.5, 0.5, (8, 3)).astype(np.float32)
    by_folder, _ = load_policy(run / "best").predict(obs)
    by_flag, _ = load_policy(run, best=True).predict(obs)
    np.testing.assert_array_equal(by_folder, by_flag)


def test_seeded_run_repeats_exactly(tmp_path):
    assert _train(tmp_path, "sac", seed=3, name="a") == 0
    assert _train(tmp_path, "sac", seed=3, name="b") == 0
    assert _train(tmp_path, "sac", seed=4, name="c") == 0
    pa, pb, pc = (load_policy(tmp_path / k) for k in "abc")
    sa, sb, sc = (p.model.policy.state_dict() for p in (pa, pb, pc))
    for key in sa:
        np.testing.assert_array_equal(sa[key].numpy(), sb[key].numpy(), err_msg=key)
    assert any(not np.array_equal(sa[k].numpy(), sc[k].numpy()) for k in sa)  # the seed matters
    np.testing.assert_array_equal(pa.obs_mean, pb.obs_mean)
    obs = np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32)
    np.testing.assert_array_equal(pa.predict(obs)[0], pb.predict(obs)[0])


def test_resume_continues_step_count(tmp_path):
    assert _train(tmp_path, "td3", steps=64, name="r") == 0
    run = tmp_path / "r"
    before = yaml.safe_load((run / "config.yml").read_text())["num_timesteps"]
    assert main(["--resume", str(run), "--timesteps", "64", "--no-progress", "--verbose", "0"]) == 0
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["num_timesteps"] == before + 64
    assert len((run / "command.txt").read_text().splitlines()) == 2
    assert len(config["resumes"]) == 1
    assert ALGOS["td3"].load(run / "model.zip").num_timesteps == before + 64


# --- errors -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--algo", "dqn"], "unknown algorithm 'dqn'"),
        (["--algo", "sac", "--scenario", "nominl"], "did you mean 'nominal'"),
        (["--resume", "{tmp}/nope", "--timesteps", "10"], "not a run folder"),
        (["--resume", "{tmp}", "--timesteps", "10"], "no config.yml"),
        (["--hyperparams", "gamma"], "key=value"),
    ],
    ids=["algo", "scenario", "resume-missing", "resume-not-run", "hyperparams"],
)
def test_bad_input_exits_non_zero(tmp_path, capsys, argv, message):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main([*argv, "--out", str(tmp_path), "--no-progress"]) != 0
    assert message in capsys.readouterr().err


def test_load_policy_rejects_corrupt_and_foreign_folders(tmp_path):
    assert _train(tmp_path, "ppo", steps=64, name="run") == 0
    run = tmp_path / "run"
    (run / "policy.pt").write_bytes(b"not a weights file")
    with pytest.raises(ValueError, match="not a weights file"):
        load_policy(run)
    (run / "policy.pt").unlink()  # then only SB3's pickled zip is left: read only with trust
    (run / "model.zip").write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="corrupt model file"):
        load_policy(run, trust=True)
    (run / "model.zip").write_bytes((run / "best" / "model.zip").read_bytes()[:200])
    with pytest.raises(ValueError, match="corrupt model file"):
        load_policy(run, trust=True)
    with pytest.raises(ValueError, match="not a run folder"):
        load_policy(tmp_path)
    with pytest.raises(ValueError, match="not a run folder"):
        load_policy(tmp_path / "missing")
    assert load_policy(run, best=True).history == 4  # the intact best model still loads


def test_policy_window_state_follows_episodes():
    class Echo:  # stands in for an SB3 model: returns the first entry of each window's oldest frame
        def predict(self, obs, deterministic=True):
            return obs[:, -3:-2], None

    p = AgentPolicy(Echo(), history=1)
    o = lambda v: np.full((2, 3), v, dtype=np.float32)  # noqa: E731
    a, s = p.predict(o(0.1), None, np.ones(2, dtype=bool))
    np.testing.assert_allclose(a[:, 0], 0.1)
    a, s = p.predict(o(0.2), s, np.zeros(2, dtype=bool))
    np.testing.assert_allclose(a[:, 0], 0.1)  # the older frame is the previous observation
    a, s = p.predict(o(0.3), s, np.array([False, True]))
    np.testing.assert_allclose(a[:, 0], [0.2, 0.3])  # a new episode forgets the old one


# --- shipped agents -----------------------------------------------------------------------------
def test_shipped_agents_load_and_control():
    shipped = shipped_agents()
    assert shipped, f"no agents listed in {agents.INDEX_FILE}"
    for name, run in shipped.items():
        policy = load_policy(run)
        config = yaml.safe_load((run / "config.yml").read_text())
        assert config["command"].startswith("python train.py"), name
        # an SB3 agent's policy.pt, or an offline agent's actor.pt (agents/files/offline_policy.py)
        weights = run / "policy.pt" if (run / "policy.pt").is_file() else run / "actor.pt"
        assert weights.stat().st_size < 2_000_000, name
        # shipped in the format that loads without running code, and nothing pickled beside it
        assert not list(run.glob("*.zip")) and not list(run.glob("*.pkl")), name
        r = rollout(policy, "nominal", "test", [10_000_000])
        assert not r.terminated.any() and r.length[0] == 360, name


def test_export_records_the_commit_in_the_index(tmp_path):
    """The index says at which code a shipped run's command repeats it: env version and commit."""
    from agents.files.export import ship

    assert _train(tmp_path, "ppo", steps=64, name="run") == 0
    trained = tmp_path / "trained"
    ship(str(tmp_path / "run"), "mine", trained_dir=trained)
    entry = yaml.safe_load((trained / "index.yml").read_text())["agents"]["mine"]
    config = yaml.safe_load((trained / "mine" / "config.yml").read_text())
    assert entry["commit"] == config["versions"]["commit"]
    assert entry["modified"] == config["versions"]["modified"]
    assert entry["env_id"] == config["env_id"] == alkyl_gym.ENV_ID
    assert entry["command"] == config["command"]


def test_shipped_index_records_each_agents_commit():
    index = yaml.safe_load(agents.INDEX_FILE.read_text())["agents"]
    for name, entry in index.items():
        config = yaml.safe_load((agents.TRAINED_DIR / entry["path"] / "config.yml").read_text())
        assert entry["commit"] == config["versions"]["commit"], name
        assert entry["env_id"] == config["env_id"], name


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--timesteps", "-1"], "`n_timesteps` (--timesteps) must be an integer in 1.."),
        (["--timesteps", "0"], "`n_timesteps` (--timesteps) must be an integer in 1.."),
        (["--n-envs", "0"], "`n_envs` (--n-envs) must be an integer in 1..1000"),
        (["--history", "-1"], "`history` (--history) must be an integer in 0..1000"),
        (["--history", "1000000000"], "`history` (--history) must be an integer in 0..1000"),
        (["--hyperparams", "learning_rate=abc"], "`learning_rate` must be a number or lin_"),
        (["--hyperparams", "batch_size=[1]"], "`batch_size` must be a number"),
        (["--hyperparams", "eval_episodes=2.5"], "`eval_episodes` must be an integer"),
        (["--hyperparams", "no_such_key=1"], "does not accept these hyperparameters"),
        (["--seed", "-3"], "`seed` must be an integer in 0..499"),
        (["--name", "a/b"], "`--name` must be a folder name"),
        (["--resume", "{tmp}/run", "--timesteps", "0"], "`n_timesteps` (--timesteps)"),
    ],
    ids=[
        "timesteps-neg",
        "timesteps-zero",
        "n-envs",
        "history-neg",
        "history-huge",
        "lr-string",
        "batch-list",
        "eval-float",
        "unknown-key",
        "seed",
        "name",
        "resume-zero",
    ],
)
def test_bad_arguments_exit_2_and_write_nothing(tmp_path, capsys, argv, message):
    """Every bad argument: one line naming it, exit 2, and no run folder."""
    run = tmp_path / "run"
    if "--resume" in argv:
        assert _train(tmp_path, "ppo", steps=32, name="run") == 0
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code = main(["--algo", "ppo", *TINY, *argv, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err and "Traceback" not in err
    assert err.count("\n") == 1  # one line
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    assert run.exists() == ("--resume" in argv)


def test_help_shows_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: sac)" in out and "(default: nominal)" in out and "(default: runs)" in out
    assert "sac 200000" in out and "ppo 32" in out  # the YAML's own, per algorithm


def test_hyperparameters_read_yaml_1_2_floats():
    from agents.common.hyperparams import parse_overrides

    hp = parse_overrides(["learning_rate=8e-4", "gamma=9.8e-1", "batch_size=64", "lr2=lin_1e-3"])
    assert hp == {"learning_rate": 8e-4, "gamma": 0.98, "batch_size": 64, "lr2": "lin_1e-3"}


def test_reward_balance_puts_each_family_on_the_observer_pi_scale():
    from agents.online.training import load_hyperparams, reward_scales

    assert reward_scales(Mixture.parse("nominal,startup"), load_hyperparams("ppo")) is None
    scales = reward_scales(
        Mixture.parse("nominal,startup"), load_hyperparams("ppo", {"reward_balance": True})
    )
    assert len(scales) == 2 and np.mean(scales) == pytest.approx(10.0)  # the config's scale
    assert scales[1] > 3 * scales[0]  # a startup costs the observer-PI several nominal episodes
    env = AlkylationSB3VecEnv(2, Mixture.parse("nominal,startup"), reward_scales=scales)
    assert [p.config.reward_scale for p in env.parts] == pytest.approx(scales)
    with pytest.raises(ValueError, match="one scale per scenario"):
        AlkylationSB3VecEnv(2, Mixture.parse("nominal,startup"), reward_scales=[1.0])


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("validation_score=best", "`validation_score` must be one of"),
        ("reward_balance=maybe", "`reward_balance` must be true or false"),
        ("design=residul", "did you mean 'residual'"),
    ],
)
def test_bad_design_and_validation_settings_exit_non_zero(tmp_path, capsys, override, message):
    argv = ["--algo", "ppo", "--out", str(tmp_path), "--no-progress", "--hyperparams", override]
    assert main(argv) != 0
    assert message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # nothing written
