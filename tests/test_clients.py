"""The real clients: TorchRL's wrappers and spec check, rl-baselines3-zoo's train.

Skipped where a client is not installed (both are in the ``dev`` extra).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

import alkyl_gym  # noqa: F401  (registers Alkylation-v1)

ROOT = Path(__file__).resolve().parents[1]


def test_torchrl_gym_env_and_its_spec_check() -> None:
    """TorchRL probes with ``frameskip=`` and drops it only on Python's own TypeError wording."""
    pytest.importorskip("torchrl")
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv("alkyl_gym:Alkylation-v1", episode_length=50.0)
    check_env_specs(env)
    td = env.rollout(3)
    assert td["next", "reward"].shape == (3, 1)


def test_torchrl_wraps_the_vector_env() -> None:
    """``autoreset_mode`` as an attribute, and the DISABLED mode with ``reset_mask`` that
    TorchRL prefers; a rollout across episode ends resets only the ended sub-envs."""
    pytest.importorskip("torchrl")
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    vec = gym.make_vec(
        "Alkylation-v1",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        autoreset_mode="Disabled",
        episode_length=50.0,
    )
    assert vec.autoreset_mode == gym.vector.AutoresetMode.DISABLED
    env = GymWrapper(vec)
    check_env_specs(env)
    td = env.rollout(12, break_when_any_done=False)
    assert td["next", "reward"].shape == (3, 12, 1)
    assert int(td["next", "done"].sum()) == 6  # 5-step episodes: every sub-env ended twice


@pytest.mark.timeout(300)
def test_rl_zoo3_trains_with_gym_packages(tmp_path: Path) -> None:
    pytest.importorskip("rl_zoo3")
    conf = tmp_path / "ppo.yml"
    conf.write_text(
        "Alkylation-v1:\n  n_timesteps: 64\n  policy: MlpPolicy\n  n_envs: 2\n"
        "  n_steps: 32\n  batch_size: 32\n  n_epochs: 1\n"
    )
    argv = ["--algo", "ppo", "--env", "Alkylation-v1", "--gym-packages", "alkyl_gym"]
    argv += ["--conf-file", str(conf), "-f", str(tmp_path / "logs"), "--seed", "0"]
    argv += ["--eval-freq", "-1", "--log-interval", "-1", "-n", "64"]
    proc = subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert list((tmp_path / "logs" / "ppo").glob("Alkylation-v1_*/Alkylation-v1.zip"))
