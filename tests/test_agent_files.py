"""Agent files that run no code when loaded, and pickled ones that load only when trusted.

The shipped agents are ``policy.pt`` (weights, read with ``torch.load(weights_only=True)``) and
``policy.json`` (the policy's description and normalisation as numbers). SB3's ``model.zip``
and ``vecnormalize.pkl`` are pickles: a file built to create a file on load is refused without
``trust`` and, refused, has not run.
"""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from numerics import assert_float32_close

import agents
import evaluate
from agents.files.policy import load_policy
from agents.files.safe_io import SPEC_FILE, WEIGHTS_FILE, ObsNormalizer, load_safe, write_safe
from agents.registry import ALGOS, MLP_POLICY

DATA = Path(__file__).parent / "data"


class _Payload:
    """Unpickled, it creates the file ``marker`` (what a hostile agent file would do)."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _hostile_run(folder: Path, marker: Path) -> Path:
    """A run folder whose model.zip and vecnormalize.pkl create ``marker`` when unpickled."""
    folder.mkdir(parents=True)
    (folder / "config.yml").write_text("algo: ppo\nname: evil\nnormalize: {norm_obs: true}\n")
    blob = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    data = {"policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": blob}}
    with zipfile.ZipFile(folder / "model.zip", "w") as z:
        z.writestr("data", json.dumps(data))
    (folder / "vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    return folder


def test_a_pickled_payload_is_refused_without_trust_and_does_not_run(tmp_path, capsys):
    marker = tmp_path / "PWNED"
    run = _hostile_run(tmp_path / "run", marker)
    with pytest.raises(ValueError, match="runs any code"):
        load_policy(run)
    with pytest.raises(ValueError, match="runs any code"):
        load_policy(run / "model.zip")
    with pytest.raises(SystemExit) as exc:
        evaluate.main(["--policies", str(run), "--out", str(tmp_path / "out"), "--no-plots"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--trust" in err and "pickle" in err
    assert not marker.exists()
    # the payload is live: trusted, SB3 unpickles it (and the file appears): that is the risk
    with pytest.raises(ValueError):
        load_policy(run, trust=True)
    assert marker.exists()


def test_weights_file_holding_a_pickled_object_is_refused_and_does_not_run(tmp_path):
    import torch

    marker = tmp_path / "PWNED"
    folder = tmp_path / "agent"
    shutil.copytree(agents.shipped_agents()["ppo_mixed"], folder)
    torch.save({"x": _Payload(marker)}, folder / WEIGHTS_FILE)
    with pytest.raises(ValueError, match="not a weights file"):
        load_safe(folder)
    assert not marker.exists()
    torch.load(folder / WEIGHTS_FILE, weights_only=False)  # the payload is live: it runs
    assert marker.exists()


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("policy_class", "os.system", "not a class an agent file may name"),
        ("kwargs", {"activation_fn": "builtins.eval"}, "not a class an agent file may name"),
        ("format", "sb3", "not an agent description"),
        (
            "observation_space",
            {"shape": [3], "low": [0], "high": [1], "dtype": "float32"},
            "low must be a list",
        ),
    ],
    ids=["policy-class", "activation", "format", "space"],
)
def test_policy_json_names_only_allowed_classes(tmp_path, field, value, message):
    folder = tmp_path / "agent"
    shutil.copytree(agents.shipped_agents()["ppo_mixed"], folder)
    spec = json.loads((folder / SPEC_FILE).read_text())
    if field == "kwargs":
        spec["kwargs"].update(value)
    else:
        spec[field] = value
    (folder / SPEC_FILE).write_text(json.dumps(spec))
    with pytest.raises(ValueError, match=message):
        load_safe(folder)


def test_shipped_agents_act_as_their_pickled_originals_to_float32_resolution():
    """``tests/data/shipped_agent_actions.npz``: 300 observations and the actions the shipped
    pickled SB3 models gave on them (loaded with SB3, before their re-export, on an AVX-512 Intel
    CPU), in batches of 30 carrying the design's state; the re-exported agents must give the same
    actions to float32 resolution. Bit for bit holds on that machine only: on an AMD CPU MKL's
    other code path moved 178 of ppo_all's 300 actions by up to 6e-8 (half an ulp at 1.0); a
    wrong weight, design or normaliser moves them by orders of magnitude more."""
    data = np.load(DATA / "shipped_agent_actions.npz")
    obs = data["obs"]
    shipped = agents.shipped_agents()
    for name in ("ppo_all", "ppo_mixed", "sac_mixed", "generalist"):
        policy = load_policy(shipped[name])
        state, got = None, []
        for t in range(0, len(obs), 30):
            a, state = policy.predict(obs[t : t + 30], state, None, True)
            got.append(a)
        assert_float32_close(np.concatenate(got), data[name], err_msg=name)
        assert np.unique(data[name]).size > 100, name  # the actions vary: a real comparison


def test_the_float32_comparison_is_not_blind():
    """One ulp-scale tolerance would still catch a real change: a weight nudged by 1e-4 moves
    the shipped actions far beyond it (1e-4 on the action head's weights)."""
    import torch

    data = np.load(DATA / "shipped_agent_actions.npz")
    policy = load_policy(agents.shipped_agents()["ppo_mixed"])
    with torch.no_grad():
        policy.model.policy.action_net.weight.add_(1e-4)
    got, _ = policy.predict(data["obs"][:30], None, None, True)
    with pytest.raises(AssertionError):
        assert_float32_close(got, data["ppo_mixed"][:30])


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_written_policy_acts_as_the_sb3_model(tmp_path, algo):
    """A fresh SB3 model through write_safe/load_safe: identical actions, no pickle read."""
    from gymnasium import spaces
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env("Pendulum-v1", n_envs=1, seed=0)
    kw = {"policy_kwargs": {"net_arch": [16, 16]}, "seed": 0, "device": "cpu"}
    if algo in ("sac", "td3"):
        kw["learning_starts"] = 0
    model = ALGOS[algo](MLP_POLICY[algo], env, **kw)
    rng = np.random.default_rng(1)
    stats = ObsNormalizer(rng.normal(size=3), rng.uniform(0.5, 2, 3), 1e-8, 10.0)
    write_safe(model.policy, algo, stats, tmp_path)
    got_algo, policy, normalizer = load_safe(tmp_path)
    assert got_algo == algo and isinstance(policy.observation_space, spaces.Box)
    assert normalizer is not None
    np.testing.assert_array_equal(normalizer.mean, stats.mean)
    obs = rng.normal(size=(300, 3)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    actual, _ = policy.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actual, expected)


def test_obs_normalizer_matches_vecnormalize():
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    vn = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), clip_obs=2.0)
    rng = np.random.default_rng(2)
    vn.obs_rms.mean, vn.obs_rms.var = rng.normal(size=3), rng.uniform(0.1, 3, 3)
    features = rng.normal(scale=3, size=(200, 3))
    np.testing.assert_array_equal(
        ObsNormalizer.from_vecnormalize(vn).normalize_obs(features), vn.normalize_obs(features)
    )
