"""Offline datasets (Minari) and offline agents: round trip, inversion, no env steps, train.py."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from agents import load_policy
from agents.env.designs import make_design
from agents.files.offline_policy import ACTOR_FILE, read_actor
from agents.offline import datasets as D
from agents.offline.learn import OfflineError, train_offline
from agents.offline.transitions import episode_features
from alkyl_gym.env import AlkylationEnv, PlantBatch

# the [offline] extra: Minari (and pyarrow, its storage) for the datasets, TorchRL for IQL
minari = pytest.importorskip("minari")
pytest.importorskip("torchrl")

FAMILY = "load"
EPISODES = 3


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Tiny datasets of three kinds, built once for the module."""
    path = tmp_path_factory.mktemp("datasets")
    for kind in ("historian", "step-tests", "random"):
        D.build(kind, FAMILY, EPISODES, path)
    return path


@pytest.mark.parametrize("kind", ["historian", "step-tests", "random"])
def test_round_trip(root: Path, kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    # minari itself, pointed at the local folder: nothing is downloaded
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    ds = minari.load_dataset(D.dataset_id(FAMILY, kind))
    env = AlkylationEnv(scenario=FAMILY, split="train")
    assert ds.spec.observation_space == env.observation_space
    assert ds.spec.action_space == env.action_space
    assert ds.total_episodes == EPISODES
    assert ds.recover_environment().unwrapped.scenario.name == env.scenario.name
    meta = ds.storage.get_episode_metadata(range(EPISODES))
    returns = []
    for ep, info in zip(ds.iterate_episodes(), meta):
        assert ep.observations.shape == (len(ep.actions) + 1, 3)
        assert info["seed"] == D.SEED_STARTS[kind] + ep.id
        rewards = D.replay(FAMILY, ep.actions, info["options"])
        np.testing.assert_allclose(rewards, ep.rewards, rtol=1e-9, atol=0)
        # the seed alone draws the same episode
        obs, _ = env.reset(seed=int(info["seed"]))
        np.testing.assert_array_equal(obs, ep.observations[0])
        returns.append(float(np.sum(ep.rewards)))
    refs = D.read_references()[FAMILY]
    score = minari.get_normalized_score(ds, np.array(returns))
    expected = (np.array(returns) - refs["random"]) / (refs["nmpc"] - refs["random"])
    np.testing.assert_allclose(score, expected, rtol=1e-12)


def test_build_is_deterministic(root: Path, tmp_path: Path) -> None:
    D.build("step-tests", FAMILY, 2, tmp_path)
    a = list(D.load_dataset(D.dataset_id(FAMILY, "step-tests"), root).iterate_episodes())
    b = list(D.load_dataset(D.dataset_id(FAMILY, "step-tests"), tmp_path).iterate_episodes())
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.actions, y.actions)
        np.testing.assert_array_equal(x.rewards, y.rewards)


def test_bad_ids_and_missing_dataset(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="did you mean 'historian'"):
        D.dataset_id(FAMILY, "historain")
    with pytest.raises(ValueError, match="a dataset id is"):
        D.parse_dataset_id("load/historian")
    with pytest.raises(ValueError, match="build it with"):
        D.load_dataset(D.dataset_id("nominal", "historian"), tmp_path)
    with pytest.raises(ValueError, match="exists"):
        D.build("historian", FAMILY, 1, tmp_path)
        D.build("historian", FAMILY, 1, tmp_path)


def test_residual_inversion(root: Path) -> None:
    """The residual design sees the historian's logs as a zero residual (the logger is its PI)
    and the step tests' logs as the test signal itself."""
    design = make_design("residual", history=2)
    seeds = [D.SEED_STARTS["step-tests"] + i for i in range(EPISODES)]
    for kind in ("historian", "step-tests"):
        ds = D.load_dataset(D.dataset_id(FAMILY, kind), root)
        for i, ep in enumerate(ds.iterate_episodes()):
            _, acts, clipped = episode_features(design, ep.observations, ep.actions)
            assert clipped == 0
            if kind == "historian":
                np.testing.assert_allclose(acts, 0.0, atol=1e-5)
            else:
                from alkyl_gym.env import AlkylationVectorEnv

                env = AlkylationVectorEnv(num_envs=EPISODES, scenario=FAMILY, split="train")
                signal = D.StepTestPolicy(env, seeds).signal[i]
                # the action went through float32: a few micro-kelvin
                np.testing.assert_allclose(acts[:, 0] * design.scale, signal, atol=1e-4)


def _count_steps(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls = [0]
    original = PlantBatch.step

    def counting(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return original(self, *args, **kwargs)

    monkeypatch.setattr(PlantBatch, "step", counting)
    return calls


@pytest.mark.parametrize("algo", ["bc", "iql"])
def test_no_env_steps_in_training(
    root: Path, tmp_path: Path, algo: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _count_steps(monkeypatch)
    hp = {"n_updates": 30, "batch_size": 64, "hidden": [32, 32], "eval_freq": 0}
    run = train_offline(
        algo, ["historian", "step-tests"], root, [FAMILY], out=tmp_path, hyperparams=hp
    )
    assert calls[0] == 0
    # the counter counts: validation does step the env
    hp["eval_freq"], hp["eval_episodes"] = 30, 1
    train_offline(algo, ["historian"], root, [FAMILY], out=tmp_path, hyperparams=hp)
    assert calls[0] > 0
    assert (run / "best" / ACTOR_FILE).is_file()


def test_train_py_end_to_end(root: Path, tmp_path: Path) -> None:
    from agents.cli import main
    from agents.files.export import ship

    out = tmp_path / "runs"
    rc = main(
        [
            "--algo",
            "iql",
            "--scenario",
            FAMILY,
            "--dataset",
            "historian",
            "step-tests",
            "--dataset-root",
            str(root),
            "--out",
            str(out),
            "--name",
            "tiny",
            "--history",
            "2",
            "--hyperparams",
            "n_updates=40",
            "batch_size=64",
            "hidden=[32, 32]",
            "eval_freq=20",
            "eval_episodes=2",
        ]
    )
    assert rc == 0
    run = out / "tiny"
    for f in (
        "config.yml",
        "command.txt",
        "actor.pt",
        "policy.json",
        "best/actor.pt",
        "logs/validation.csv",
        "logs/progress.csv",
    ):
        assert (run / f).is_file(), f
    trained = tmp_path / "trained"
    trained.mkdir()
    ship(str(run), "iql_tiny", trained_dir=trained)
    index = (trained / "index.yml").read_text()
    assert "alkyl_gym/load/step-tests-v0" in index and "command:" in index
    policy = load_policy(trained / "iql_tiny")
    env = AlkylationEnv(scenario=FAMILY, split="train")
    obs, _ = env.reset(seed=900_000)
    state = None
    for _ in range(5):
        action, state = policy.predict(obs[None], state)
        assert action.shape == (1, 1) and np.all(np.isfinite(action))
        obs, *_ = env.step(action[0])
    # the actor loads as plain tensors: torch refuses anything else with weights_only=True
    weights = torch.load(trained / "iql_tiny" / ACTOR_FILE, weights_only=True)
    assert all(isinstance(v, torch.Tensor) for v in weights.values())


class _Payload:
    """A class whose instance unpickles only by running code (import and construction)."""


def test_refuses_pickled_actor_and_bad_args(root: Path, tmp_path: Path) -> None:
    run = train_offline(
        "bc",
        ["historian"],
        root,
        [FAMILY],
        out=tmp_path,
        hyperparams={"n_updates": 5, "hidden": [8], "eval_freq": 0},
    )
    good = (run / ACTOR_FILE).read_bytes()
    read_actor(run)
    # any object beyond tensors and plain containers needs unpickling code: refused
    torch.save({"0.weight": torch.zeros(8, 3), "payload": _Payload()}, run / ACTOR_FILE)
    with pytest.raises(ValueError, match="corrupt offline model"):
        read_actor(run)
    (run / ACTOR_FILE).write_bytes(good)
    doc = json.loads((run / "policy.json").read_text())
    doc["obs_std"][0] = 0.0
    (run / "policy.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="bad normalisation"):
        read_actor(run)
    with pytest.raises(OfflineError, match="did you mean 'n_updates'"):
        train_offline(
            "bc", ["historian"], root, [FAMILY], out=tmp_path, hyperparams={"n_update": 5}
        )
    with pytest.raises(OfflineError, match="needs --dataset"):
        train_offline("bc", [], root, [FAMILY], out=tmp_path)
