"""One's own controller on the command-line leaderboard: ``evaluate.py --policies
module:factory`` and ``--policies path/to/file.py:factory``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from alkyl_gym import leaderboard as lb

pytestmark = pytest.mark.usefixtures("leaderboard_policies")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import evaluate  # noqa: E402

#: a controller that is the tuned observer-PI under another name: its row must equal that one
SAME_AS_OBSERVER_PI = """
import baselines


def make(env):
    return baselines.make_policy("observer_pi", env)
"""


@pytest.fixture
def clean_path(monkeypatch):
    """sys.path and sys.modules restored after the test (the entries import user modules)."""
    monkeypatch.setattr(sys, "path", list(sys.path))
    before = set(sys.modules)
    yield
    for name in set(sys.modules) - before:
        if name.startswith(("my_", "observer_pi", "ctl_")):
            del sys.modules[name]


@pytest.mark.parametrize(
    "text, expected",
    [
        ("my_controller:make", True),
        ("pkg.sub:factories.make", True),
        ("ctl/my_pi.py:make", True),
        ("observer_pi", False),
        ("runs/sac_load/best", False),
        ("my_controller:", False),
        ("my controller:make", False),
        ("C:\\runs\\x", False),
    ],
)
def test_entry_strings_are_told_from_names_and_paths(text, expected):
    assert lb.is_user_entry(text) is expected


def test_a_file_controller_gets_a_row_equal_to_the_policy_it_wraps(tmp_path, clean_path, capsys):
    ctl = tmp_path / "ctl"
    ctl.mkdir()
    (ctl / "my_twin.py").write_text(SAME_AS_OBSERVER_PI)
    out = tmp_path / "out"
    rc = evaluate.main(
        [
            "--policies",
            f"{ctl / 'my_twin.py'}:make",
            "--scenarios",
            "nominal",
            "--episodes",
            "2",
            "--workers",
            "1",
            "--no-plots",
            "--no-progress",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    record = json.loads((out / "leaderboard.json").read_text())
    rows = {r["policy"]: r for r in record["rows"]}
    assert set(rows) == {"my_twin", "observer_pi", "clairvoyant"}
    assert rows["my_twin"]["kind"] == "baseline"
    assert rows["my_twin"]["isec_mean"] == rows["observer_pi"]["isec_mean"]
    assert rows["my_twin"]["isec_ratio"] == 1.0
    assert record["meta"]["policies"]["my_twin"]["kind"] == "baseline"
    assert "| my_twin |" in (out / "leaderboard.md").read_text()


def test_a_module_is_found_in_the_current_folder(tmp_path, clean_path, monkeypatch):
    (tmp_path / "my_cwd_controller.py").write_text(SAME_AS_OBSERVER_PI)
    monkeypatch.chdir(tmp_path)
    name = lb.register_user_policy("my_cwd_controller:make")
    assert name == "my_cwd_controller"
    assert lb.known_policies()[name].entry_point == "my_cwd_controller:make"


@pytest.mark.parametrize(
    "entry, source, message",
    [
        ("my_missing_module:make", None, "cannot import 'my_missing_module'"),
        ("{tmp}/my_ctl.py:nope", "def make(env): pass\n", "module 'my_ctl' has no 'nope'"),
        ("{tmp}/my_absent.py:make", None, "no Python file at"),
        ("{tmp}/my_broken.py:make", "import no_such_dependency_x\n", "cannot import 'my_broken'"),
        (
            "{tmp}/my_nopredict.py:make",
            "def make(env):\n    return 3\n",
            "must return a controller",
        ),
        ("{tmp}/my_raises.py:make", "def make(env):\n    1 / 0\n", "ZeroDivisionError"),
        ("{tmp}/observer_pi.py:make", SAME_AS_OBSERVER_PI, "registered baseline 'observer_pi'"),
        ("{tmp}/json.py:make", SAME_AS_OBSERVER_PI, "rename the file"),
    ],
    ids=["module", "factory", "file", "import", "predict", "raises", "clash", "shadowed"],
)
def test_a_bad_entry_exits_2_with_one_line(entry, source, message, tmp_path, clean_path, capsys):
    entry = entry.replace("{tmp}", str(tmp_path))
    if source is not None:
        Path(entry.rsplit(":", 1)[0]).write_text(source)
    out = tmp_path / "out"
    rc = evaluate.main(["--policies", entry, "--scenarios", "nominal", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err
    assert err.startswith("evaluate.py: error: --policies ")
    assert err.strip().count("\n") == 0, err
    assert not out.exists()


def test_an_agents_path_is_recorded_relative_to_the_repository(tmp_path, monkeypatch) -> None:
    from alkyl_gym.leaderboard.record import recorded_path
    from alkyl_gym.provenance import git

    shipped = ROOT / "agents" / "trained" / "ppo_mixed"
    assert recorded_path(str(shipped), ROOT) == "agents/trained/ppo_mixed"
    if git("rev-parse", "--show-toplevel", cwd=ROOT):  # a checkout, not an unpacked archive
        # from another folder: relative to the checkout that holds it
        assert recorded_path(str(shipped), tmp_path) == "agents/trained/ppo_mixed"
    outside = tmp_path / "runs" / "x"
    outside.mkdir(parents=True)
    assert recorded_path(str(outside), tmp_path) == "runs/x"
    assert recorded_path(str(outside), ROOT) == str(outside)  # in no checkout: as given
    assert recorded_path(None) is None
