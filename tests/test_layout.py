"""The agents' layout: the old module paths still import (with one warning), the documented
commands still run, one registry of algorithms, the mixture parsed once, one run request."""

from __future__ import annotations

import importlib
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from agents import moved, registry
from agents.cli import build_parser
from agents.env.mixture import Mixture, split_scenarios
from agents.online.request import TrainRequest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("old", sorted(moved.MOVED))
def test_an_old_module_path_gives_the_names_at_its_new_path(old):
    new = importlib.import_module(moved.MOVED[old])
    moved._warned.discard(old)
    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = importlib.import_module(old)
        sys.modules.pop(old, None)
        importlib.import_module(old)  # a second import: no second warning
    public = [n for n in vars(new) if not n.startswith("_")]
    assert public and all(getattr(got, n) is getattr(new, n) for n in public)
    # the module at the new path keeps its own name and spec (importlib.reload finds it)
    assert new.__name__ == new.__spec__.name == moved.MOVED[old]
    deprecations = [w for w in caught if issubclass(w.category, DeprecationWarning)]
    assert len(deprecations) == (0 if old in moved.COMMANDS else 1), [
        str(w.message) for w in caught
    ]


_OLD_IMPORTS = [
    ("agents.training", "main", "agents.cli", "main"),
    ("agents.datasets", "main", "agents.offline.datasets_cli", "main"),
    ("agents.callbacks", "reference_costs", "agents.common.callbacks", "ratio_base_costs"),
    ("agents.privileged", "SIGNALS", "agents.env.signals", "SIGNALS"),
    ("agents.imitation.privileged", "PrivilegedSignals", "agents.env.signals", "PrivilegedSignals"),
    ("agents.offline.policy", "load_offline", "agents.files.offline_policy", "load_offline"),
]


@pytest.mark.parametrize(("old", "name", "module", "attr"), _OLD_IMPORTS, ids=lambda v: str(v))
def test_a_name_that_moved_on_is_found_through_its_old_path(old, name, module, attr):
    """``from agents.training import main``: a name that left its module when the module moved
    (to ``agents.cli``) is found through the old path all the same."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        got = getattr(importlib.import_module(old), name)
    assert got is getattr(importlib.import_module(module), attr)
    with warnings.catch_warnings(), pytest.raises(AttributeError, match="has no attribute 'nope'"):
        warnings.simplefilter("ignore", DeprecationWarning)
        importlib.import_module(old).nope


def test_a_name_set_through_an_old_path_is_set_at_the_new_one(monkeypatch):
    import agents.online.training as new

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import agents.training as old
    marker = object()
    monkeypatch.setattr(old, "check_algo", marker)
    assert new.check_algo is marker
    monkeypatch.undo()
    assert new.check_algo is not marker


def test_reloading_a_module_after_an_old_import_reloads_it_under_its_name():
    """After ``import agents.designs``, ``importlib.reload(agents.env.designs)`` runs the module
    again and keeps its name (in a fresh interpreter: a reload replaces the module's classes)."""
    code = (
        "import importlib, warnings\n"
        "warnings.simplefilter('ignore', DeprecationWarning)\n"
        "import agents.designs as old\n"
        "import agents.env.designs as new\n"
        "before = new.Design\n"
        "got = importlib.reload(new)\n"
        "print(got.__name__, got is new, new.Design is not before, old.Design is new.Design)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["agents.env.designs", "True", "True", "True"]


def test_the_documented_commands_still_run():
    for module in ("agents.datasets", "agents.export", "agents.compare", "agents.sweep"):
        done = subprocess.run(
            [sys.executable, "-m", module, "--help"], cwd=ROOT, capture_output=True, text=True
        )
        assert done.returncode == 0, (module, done.stderr[-2000:])
        assert "usage: python -m" in done.stdout, module


def test_a_registered_algorithm_reaches_the_command_line():
    algo = registry.Algorithm(
        "a2c_test", "online", sb3_class="stable_baselines3:A2C", policy="MlpPolicy"
    )
    registry.register(algo)
    try:
        assert "a2c_test" in registry.ALGOS and registry.MLP_POLICY.get("ppo") == "MlpPolicy"
        assert registry.ALGOS["a2c_test"].__name__ == "A2C"
        help_text = " ".join(build_parser().format_help().split())
        assert "a2c_test" in help_text
        with pytest.raises(ValueError, match="registered already"):
            registry.register(algo)
    finally:
        del registry.ALGORITHMS["a2c_test"]
    with pytest.raises(ValueError, match="kind must be one of"):
        registry.register(registry.Algorithm("x", "bandit"))
    with pytest.raises(ValueError, match="needs sb3_class and policy"):
        registry.register(registry.Algorithm("y", "online"))
    with pytest.raises(ValueError, match="did you mean 'ppo'"):
        registry.get("ppx")


def test_the_mixture_is_parsed_once_and_keeps_its_text():
    m = Mixture.parse(" nominal, load ,")
    assert m.parts == ("nominal", "load") and str(m) == "nominal,load"
    assert m.label == "nominal-load" and Mixture.parse(m) is m
    assert split_scenarios(m) == ["nominal", "load"] and split_scenarios("") == []
    assert Mixture.parse(["docs/examples/throughput_push.yaml"]).label == "throughput_push"
    with pytest.raises(ValueError, match="no scenario"):
        Mixture.parse(" , ")


def test_the_library_takes_a_mixture_and_splits_no_text():
    """Below the command line a mixture is a Mixture: one scenario is a mixture of one, and a
    text with commas is refused with what to call instead of being split again."""
    from agents.common.callbacks import ValidationCallback
    from agents.env.mixture import as_mixture
    from agents.env.vec_env import AlkylationSB3VecEnv

    m = Mixture.parse("nominal,load")
    assert as_mixture(m) is m and as_mixture("load") == Mixture(("load",))
    for call in (
        lambda: AlkylationSB3VecEnv(2, "nominal,load"),
        lambda: ValidationCallback(ROOT, "nominal,load", {"eval_freq": 0, "eval_episodes": 1}),
        lambda: as_mixture(["nominal", "load"]),
    ):
        with pytest.raises(TypeError, match=r"Mixture.parse\("):
            call()
    env = AlkylationSB3VecEnv(2, m)
    assert [str(s) for s in env.scenarios] == ["nominal", "load"]
    env.close()


def test_the_former_positional_train_call_warns_and_means_the_same_request(monkeypatch):
    from agents.online import training

    def fake_check_algo(algo):
        raise RuntimeError("stop")  # the request is built before anything else runs

    monkeypatch.setattr(training, "check_algo", fake_check_algo)
    with pytest.warns(DeprecationWarning, match="TrainRequest"), pytest.raises(RuntimeError):
        training.train("ppo", "nominal,load", 3, 1000, "runs", verbose=0)
    request, options = training._legacy_request("ppo", ("nominal,load", 3, 1000), {"verbose": 0})
    assert request == TrainRequest("ppo", "nominal,load", 3, 1000)
    assert options == {"verbose": 0}
    assert request.overrides() == {"n_timesteps": 1000}
    with pytest.raises(TypeError, match="unexpected"):
        training._legacy_request("ppo", (), {"bogus": 1})
