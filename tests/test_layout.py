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
def test_an_old_module_path_gives_the_module_at_its_new_path(old):
    new = importlib.import_module(moved.MOVED[old])
    moved._warned.discard(old)
    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = importlib.import_module(old)
        sys.modules.pop(old, None)
        importlib.import_module(old)  # a second import: no second warning
    assert got is new
    deprecations = [w for w in caught if issubclass(w.category, DeprecationWarning)]
    assert len(deprecations) == (0 if old in moved.COMMANDS else 1), [
        str(w.message) for w in caught
    ]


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
