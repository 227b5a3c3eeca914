"""DAgger (agents/imitation/dagger.py): tiny budgets through train.py, the label budget, the student's
files, the teacher's actions in the first iteration, and a student that reads no privileged key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("casadi")

from agents import load_policy
from agents.cli import main
from agents.env.designs import make_design
from agents.files.policy import read_run_config
from agents.imitation.dagger import DEFAULTS, TaughtPart, dagger_rollout, fit_student, student_model
from tests.test_features import assert_acts_without_privileged_info


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-iteration run taught by the privileged NMPC (2 envs x 360 steps = 720 labels)."""
    out = tmp_path_factory.mktemp("dagger")
    argv = [
        "--algo",
        "dagger",
        "--teacher",
        "nmpc_oracle",
        "--labels",
        "500",
        "--scenario",
        "nominal,noisy",
        "--n-envs",
        "2",
        "--design",
        "estimator",
        "--out",
        str(out),
        "--name",
        "d",
        "--no-progress",
        "--verbose",
        "0",
        "--hyperparams",
        "n_updates=20",
        "eval_episodes=1",
    ]
    assert main(argv) == 0
    return out / "d"


def test_a_run_records_its_teacher_and_label_budget(run: Path) -> None:
    config = read_run_config(run)
    assert config["algo"] == "dagger" and config["student"] == "ppo"
    assert config["teacher"] == "nmpc_oracle" and config["label_budget"] == 500
    # the budget is spent in whole iterations: one episode of each of the 2 envs
    assert config["labels_used"] == 720 and config["iterations"] == 1
    assert config["teacher_wall_s"] > 0
    assert config["design"]["name"] == "estimator"
    assert (run / "logs" / "validation.csv").read_text().count("\n") == 2
    assert "--teacher nmpc_oracle" in (run / "command.txt").read_text()


def test_the_student_loads_without_pickle_and_as_ppo(run: Path, tmp_path: Path) -> None:
    from stable_baselines3 import PPO

    from agents.files.runs import export

    for best in (False, True):
        policy = load_policy(run, best=best)
        assert policy.design.name == "estimator"
    shipped = export(run, tmp_path / "shipped")
    assert not (shipped / "model.zip").exists()  # the safe format only
    assert load_policy(shipped).design.describe() == policy.design.describe()
    # SB3's own file too, so that PPO can fine-tune the student
    model = PPO.load(run / "model.zip", device="cpu")
    assert model.observation_space.shape == (policy.design.obs_size,)


def test_the_deployed_student_reads_nothing_privileged(run: Path) -> None:
    """The loaded student's interface takes no info, and on an env whose info has had every
    privileged key deleted it acts exactly as on the leaderboard's env."""
    assert_acts_without_privileged_info(load_policy(run, best=True), "noisy", [900_003, 900_004])


def test_the_teacher_drives_the_first_iteration() -> None:
    """With beta = 1 the applied actions are the teacher's: taught by the observer-PI, the
    residual design's own PI reproduces it, so every label is a zero residual."""
    design = make_design("residual")
    parts = [TaughtPart("load", 2, design, "observer_pi")]
    model = student_model("load", design, 0, 2)
    vn = model.get_vec_normalize_env()
    X, Y, st = dagger_rollout(parts, model, vn, 1.0, np.random.default_rng(0), [[5, 6]])
    assert st["labels"] == 2 * 360 and len(X) == len(Y) == 720
    np.testing.assert_allclose(Y, 0.0, atol=1e-4)
    # driven by the student instead (its untrained output is not zero), the labels are not
    _, Y2, _ = dagger_rollout(parts, model, vn, 0.0, np.random.default_rng(0), [[5, 6]])
    assert np.max(np.abs(Y2)) > 1e-3


def test_the_regression_fits_the_labels() -> None:
    """The student's action mean learns a teacher's labels: far below their variance."""
    design = make_design("window")
    parts = [TaughtPart("load", 2, design, "observer_pi")]
    model = student_model("load", design, 0, 2)
    vn = model.get_vec_normalize_env()
    X, Y, _ = dagger_rollout(parts, model, vn, 1.0, np.random.default_rng(0), [[5, 6]])
    Xn = ((X - X.mean(0)) / np.sqrt(X.var(0) + 1e-8)).astype(np.float32)
    opt = torch.optim.Adam(model.policy.parameters(), lr=1e-3)
    hp = {**DEFAULTS, "n_updates": 400}
    loss = fit_student(model, opt, Xn, Y, hp, np.random.default_rng(0))
    assert loss < 0.05 * float(np.var(Y))


@pytest.mark.parametrize(
    "extra",
    [
        ["--labels", "0"],
        ["--timesteps", "1000"],
        ["--hyperparams", "beta=2"],
        ["--hyperparams", "n_steps=5"],
        ["--teacher", "nope"],
    ],
)
def test_bad_settings_are_refused_before_any_folder(tmp_path: Path, extra: list[str]) -> None:
    argv = ["--algo", "dagger", "--scenario", "nominal", "--out", str(tmp_path / "o"), *extra]
    assert main(argv) == 2
    assert not (tmp_path / "o").exists()


def test_teacher_flags_are_only_for_dagger(tmp_path: Path) -> None:
    assert main(["--algo", "ppo", "--labels", "10", "--out", str(tmp_path)]) == 2


def test_the_teacher_learns_the_rate_limit_from_the_executed_requests() -> None:
    """Under a student, the NMPC teacher's learnt rate limit stays within the declared range
    (it compares the applied coolant with what was executed, not with its own ignored plan)."""
    design = make_design("residual")
    parts = [TaughtPart("cascade", 2, design, "nmpc_oracle")]
    model = student_model("cascade", design, 0, 2)
    vn = model.get_vec_normalize_env()
    dagger_rollout(parts, model, vn, 0.0, np.random.default_rng(0), [[5, 6]])
    teacher, tstate = parts[0].teacher, parts[0].teacher_state
    assert tstate is not None
    low = teacher.rate_limit  # the declared range's lower end, where the teacher starts
    assert np.all(tstate[:, teacher.RATE] >= low - 1e-9)


def test_a_seeded_run_repeats(tmp_path: Path) -> None:
    """Two runs of the same command (two iterations, the second driven by the student) give
    the same student: every iteration's episodes are seeded."""
    weights = []
    for name in ("a", "b"):
        argv = [
            "--algo",
            "dagger",
            "--teacher",
            "observer_pi_paper",
            "--labels",
            "720",
            "--scenario",
            "load",
            "--n-envs",
            "1",
            "--design",
            "residual",
            "--out",
            str(tmp_path),
            "--name",
            name,
            "--verbose",
            "0",
            "--hyperparams",
            "n_updates=10",
            "eval_every=0",
        ]
        assert main(argv) == 0
        weights.append(torch.load(tmp_path / name / "policy.pt", weights_only=True))
        assert read_run_config(tmp_path / name)["training_seeds"].startswith("0..1 ")
    for key, value in weights[0].items():
        assert torch.equal(value, weights[1][key]), key


def test_the_loaded_student_says_how_it_was_trained(run: Path) -> None:
    """The leaderboard's settings column shows a PPO-shaped network trained by DAgger."""
    assert load_policy(run, best=True).describe() == {
        "algo": "PPO",
        "history": 0,
        "trained_by": "dagger",
    }
