"""Scenarios: file round-trips, validation and its errors, build-time ranges, one safe band, and
scenarios in the env (the families and their reproducibility: tests/test_scenario_families.py)."""

from __future__ import annotations

import importlib.util
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scenario_helpers import (
    CASE_IDS,
    CASES,
    DT,
    assert_same_episode,
    custom_scenario,
    draw,
)

from alkyl_gym.config import EnvConfig
from alkyl_gym.physics.operating import SAFE_BAND
from alkyl_gym.scenarios import (
    SCENARIO_FAMILIES,
    Fixed,
    Scenario,
    Step,
    Uniform,
    episode_from_values,
    episode_seeds,
    resolve_scenario,
    step_interval,
)

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"
HAS_ENV = importlib.util.find_spec("alkyl_gym.env") is not None


# --------------------------------------------------------------------------- files


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json"])
@pytest.mark.parametrize(
    ("name", "split"), [*CASES, ("custom", "custom")], ids=[*CASE_IDS, "custom"]
)
def test_file_round_trip_is_exact(tmp_path: Path, suffix: str, name: str, split: str) -> None:
    scenario = custom_scenario() if name == "custom" else resolve_scenario(name, split)
    path = scenario.save(tmp_path / f"s{suffix}")
    loaded = Scenario.load(path)
    assert loaded == scenario
    assert loaded.to_dict() == scenario.to_dict()
    assert hash(loaded) == hash(scenario)
    assert_same_episode(draw(loaded, 3), draw(scenario, 3))
    # and through the env's front door, by path and by str
    assert resolve_scenario(path) == scenario == resolve_scenario(str(path))


def test_dict_round_trip_and_replace() -> None:
    scenario = custom_scenario()
    assert Scenario.from_dict(scenario.to_dict()) == scenario
    assert Scenario.from_dict({}) == Scenario()
    assert scenario.replace(noise_std=0.2).noise_std == Fixed(0.2)
    assert scenario.nominal_params.kLaV == 8e-4


def test_file_with_splits(tmp_path: Path) -> None:
    path = tmp_path / "fam.yaml"
    path.write_text(
        "name: mine\nnoise_std: 0.1\nsplits:\n  train: {delay: 1}\n  test: {delay: 3, noise_std: 0.3}\n"
    )
    train, test = resolve_scenario(path), resolve_scenario(path, split="test")
    assert (train.split, train.delay, train.noise_std) == ("train", Fixed(1), Fixed(0.1))
    assert (test.split, test.delay, test.noise_std) == ("test", Fixed(3), Fixed(0.3))
    with pytest.raises(ValueError, match="did you mean 'test'"):
        resolve_scenario(path, split="tset")


def _docs_yaml() -> str:
    blocks = re.findall(r"```yaml\n(.*?)```", DOCS.read_text(encoding="utf-8"), flags=re.S)
    assert blocks, "docs/scenarios.md lost its YAML example"
    return blocks[0]


def test_docs_example_loads(tmp_path: Path) -> None:
    path = tmp_path / "my_plant.yaml"
    path.write_text(_docs_yaml())
    scenario = resolve_scenario(path)
    assert scenario.name == "my_plant" and len(scenario.profiles) == 5
    ep = draw(scenario, 0)
    assert ep.schedule is not None and ep.noise is not None and ep.lag_tau == 30.0
    assert ep.params.kLaV == 8e-4 and ep.rate_limit == 0.5
    assert ep.setpoint[239] == 283.0 and ep.setpoint[240] == 284.0


# --------------------------------------------------------------------------- errors


def test_unknown_name_lists_known_and_suggests() -> None:
    with pytest.raises(ValueError, match="did you mean 'load'") as err:
        resolve_scenario("laod")
    for name in SCENARIO_FAMILIES:
        assert name in str(err.value)
    with pytest.raises(ValueError, match="did you mean 'stress'"):
        resolve_scenario("stres/test")
    with pytest.raises(ValueError, match="unknown split 'tst'; did you mean 'test'"):
        resolve_scenario("load", split="tst")
    with pytest.raises(FileNotFoundError):
        resolve_scenario("no/such/file.yaml")
    with pytest.raises(ValueError, match="got int"):  # a wrong value: ValueError (bad_input.md)
        resolve_scenario(42)  # type: ignore[arg-type]


def test_name_with_split_and_objects() -> None:
    assert resolve_scenario("load/test") is SCENARIO_FAMILIES["load"]["test"]
    mine = Scenario(name="mine")
    assert resolve_scenario(mine, split="test") is mine


INVALID = [
    ({"noise_std": -0.1}, r"`noise_std` must be >= 0.0"),
    ({"noise_std": {"uniform": [0.0, 20.0]}}, r"`noise_std` must be <= 10.0"),
    ({"delay": {"uniform": [0, 2]}}, r"`delay` must be an integer"),
    ({"delay": 1.5}, r"`delay` must be an integer"),
    ({"lag_tau": -1.0}, r"`lag_tau` must be >= 0.0"),
    ({"rate_limit": 0.0}, r"`rate_limit` must be > 0.0"),
    (
        {"initial_temperature": {"uniform": [280.0, 500.0]}},
        r"`initial_temperature` must be <= 303.0",
    ),
    ({"initial_temperature": 10.0}, r"`initial_temperature` must be >= 263.0"),
    (
        {"setpoint": {"uniform": [290.0, 280.0]}},
        r"`setpoint`: uniform: low must be <= high, got low=290.0 > high=280.0",
    ),
    ({"setpoint": {"gaussian": [283, 1]}}, r"`setpoint`: unknown distribution 'gaussian'"),
    ({"setpoint": "hot"}, r"`setpoint` must be a number"),
    ({"noise": 0.1}, r"`noise` is not a scenario field \(did you mean 'noise_std'\?\)"),
    (
        {"split": "tset"},
        r"`split` must be one of train, test, custom, got 'tset' \(did you mean 'test'\?\)",
    ),
    ({"name": "a/b"}, r"`name` must be 1\.\.64 printable characters without '/'"),
    ({"params": {"theta": -1.0}}, r"`params.theta` must be > 0"),
    ({"params": {"kLa": 1e-3}}, r"`params.kLa` is not a scenario field \(did you mean 'kLaV'\?\)"),
    (
        {"uncertainty": {"kLaV_factor": {"uniform": [-1.0, 1.0]}}},
        r"`uncertainty.kLaV_factor` must be >= 0.001",
    ),
    (
        {"uncertainty": {"gamma_factor": {"loguniform": [0.0, 1.0]}}},
        r"`uncertainty.gamma_factor`: loguniform: low must be > 0",
    ),
    (
        {"uncertainty": {"A_factor": [1.0, 2.0]}},
        r"`uncertainty.A_factor` per reaction must have 17 entries",
    ),
    (
        {"uncertainty": {"A_factor": [1.0] * 16 + [-2.0]}},
        r"`uncertainty.A_factor\[16\]` must be >= 0.001",
    ),
    (
        {"uncertainty": {"beta": 1.1}},
        r"`uncertainty.beta` is not a scenario field \(did you mean 'beta_factor'\?\)",
    ),
    (
        {"profiles": [{"type": "step", "target": "x12", "t0": 60.0}]},
        r"`profiles\[0\].target` must be one of .* \(did you mean 'x12_in'\?\)",
    ),
    (
        {"profiles": [{"type": "pulse", "target": "x12_in"}]},
        r"`profiles\[0\].type` must be one of step, ramp, sinusoid, random_walk",
    ),
    (
        {"profiles": [{"type": "step", "target": "x12_in", "t0": -5.0}]},
        r"`profiles\[0\].t0` must be >= 0.0",
    ),
    (
        {"profiles": [{}, {"type": "step", "target": "theta", "amplitude": -1.2}]},
        r"`profiles\[0\].type`",
    ),
    (
        {"profiles": [{"type": "step", "target": "theta", "amplitude": -1.2}]},
        r"`profiles\[0\].amplitude` is a relative offset on theta and must be > -1",
    ),
    (
        {"profiles": [{"type": "step", "target": "HX", "amplitude": 1.5, "random_sign": True}]},
        r"`profiles\[0\].amplitude` .* must be > -1",
    ),
    (
        {"profiles": [{"type": "ramp", "target": "T_in", "duration": 0.0}]},
        r"`profiles\[0\].duration` must be >= 0.001",
    ),
    (
        {"profiles": [{"type": "sinusoid", "target": "x_h", "period": {"uniform": [-1.0, 5.0]}}]},
        r"`profiles\[0\].period` must be >= 0.001",
    ),
    (
        {"profiles": [{"type": "random_walk", "target": "x_h", "sigma": -1.0}]},
        r"`profiles\[0\].sigma` must be >= 0.0",
    ),
    (
        {"profiles": [{"type": "step", "target": "T_in", "t1": 5.0}]},
        r"`profiles\[0\].t1` is not a field of a step profile",
    ),
    (
        {"profiles": [{"type": "step", "target": "T_in", "random_sign": "yes"}]},
        r"`profiles\[0\].random_sign` must be true or false",
    ),
    ({"profiles": [{"type": "step"}]}, r"`profiles\[0\].target` is required"),
]


@pytest.mark.parametrize(("spec", "message"), INVALID, ids=[m[:40] for _, m in INVALID])
def test_invalid_fields_name_the_field_and_bound(spec: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario.from_dict(spec)


def test_invalid_file_names_the_file_and_field(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"uncertainty": {"beta_factor": -1}}))
    with pytest.raises(ValueError, match=r"bad.json: `uncertainty.beta_factor` must be >= 0.001"):
        resolve_scenario(path)
    with pytest.raises(ValueError, match="scenario files end in"):
        Scenario().save(tmp_path / "x.txt")


def test_relative_offsets_that_add_below_minus_one_are_refused() -> None:
    # at build time, naming the profiles (once only when an episode was drawn, far from the cause)
    with pytest.raises(ValueError, match=r"profiles\[0\], profiles\[1\] on theta add up to -1.2"):
        Scenario(
            profiles=(Step("theta", t0=0.0, amplitude=-0.6), Step("theta", t0=10.0, amplitude=-0.6))
        )


def test_sample_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="`n_steps` must be a positive integer"):
        Scenario().sample(np.random.default_rng(0), n_steps=0, dt=DT)
    with pytest.raises(ValueError, match="`dt` must be positive"):
        Scenario().sample(np.random.default_rng(0), n_steps=5, dt=-1.0)
    with pytest.raises(TypeError, match=r"numpy\.random\.Generator"):
        Scenario().sample(0, n_steps=5, dt=DT)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- in the env

needs_env = pytest.mark.skipif(not HAS_ENV, reason="alkyl_gym/env.py is not there yet")


@pytest.fixture(scope="module")
def gym():
    import gymnasium

    import alkyl_gym  # noqa: F401  (registers Alkylation-v1)

    return gymnasium


@needs_env
@pytest.mark.parametrize(("name", "split"), CASES, ids=CASE_IDS)
def test_env_makes_resets_and_steps(gym, name: str, split: str) -> None:
    env = gym.make("Alkylation-v1", scenario=name, split=split)
    seed = episode_seeds(split, 1)[0]
    obs, info = env.reset(seed=seed)
    assert info["scenario"] == f"{name}/{split}"
    assert info["scenario_values"]["scenario"] == f"{name}/{split}"
    assert env.observation_space.contains(obs)
    for _ in range(3):
        obs, reward, _, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        assert np.isfinite(reward) and np.all(np.isfinite(obs))
        assert info["scenario"] == f"{name}/{split}"
        assert not truncated
    env.close()


def _hold_coolant_rollout(gym, scenario: Scenario, n: int, **reset: object) -> list[dict]:
    env = gym.make("Alkylation-v1", scenario=scenario, action_units="kelvin")
    _, info = env.reset(**reset)
    u0 = info["coolant"]
    infos = [info]
    for _ in range(n):
        infos.append(env.step(np.array([u0], dtype=np.float32))[-1])
    env.close()
    return infos


@needs_env
def test_propylene_step_shows_in_heat_generation_at_the_stated_time(gym) -> None:
    t0, amp = 605.0, 0.2
    scenario = Scenario(
        name="propylene_step",
        initial_temperature=283.0,
        profiles=(Step("x12_in", t0=t0, amplitude=amp),),
    )
    k = step_interval(t0, DT)  # 60: the interval [600, 610) s
    infos = _hold_coolant_rollout(gym, scenario, k + 3, seed=0)
    eta = np.array([i["heat_generation"] for i in infos])
    assert [i["time"] for i in infos[k : k + 2]] == [600.0, 610.0]
    # up to t = 600 s the plant sits at its steady state ...
    np.testing.assert_allclose(eta[: k + 1], eta[0], rtol=1e-6)
    # ... then the 20 % propylene step shows within the interval [600, 610) s
    assert eta[k + 1] > eta[0] * (1 + 0.5 * amp)


@needs_env
def test_env_replays_an_episode_from_info(gym) -> None:
    scenario = SCENARIO_FAMILIES["stress"]["train"]
    first = _hold_coolant_rollout(gym, scenario, 20, seed=123)
    episode = episode_from_values(json.loads(json.dumps(first[0]["scenario_values"])))
    again = _hold_coolant_rollout(gym, scenario, 20, seed=999, options={"episode": episode})
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a["state"], b["state"])
        assert a["heat_generation"] == b["heat_generation"]


@needs_env
def test_env_takes_a_scenario_file(gym, tmp_path: Path) -> None:
    path = tmp_path / "my_plant.yaml"
    path.write_text(_docs_yaml())
    env = gym.make("Alkylation-v1", scenario=str(path))
    _, info = env.reset(seed=1)
    assert info["scenario"] == "my_plant/custom"
    env.step(np.zeros(1, dtype=np.float32))
    env.close()


# --- build-time ranges, file forms and YAML 1.2 numbers ------------------------------


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (
            {"profiles": [{"type": "step", "target": "setpoint", "amplitude": 500.0}]},
            "`setpoint` with profiles[0] reaches 283..783 K: it must stay within 263.0..303.0",
        ),
        (
            {
                "setpoint": {"uniform": [280.0, 290.0]},
                "profiles": [
                    {"type": "sinusoid", "target": "setpoint", "amplitude": 10.0},
                    {"type": "random_walk", "target": "setpoint", "bound": 5.0},
                ],
            },
            "`setpoint` with profiles[0], profiles[1] reaches 265..305 K",
        ),
        (
            {"profiles": [{"type": "ramp", "target": "T_in", "amplitude": -300.0}]},
            "`params.T_in` with profiles[0] reaches -17..283 K: the feed temperature must stay within 0..1000 K",
        ),
    ],
    ids=["setpoint-step", "setpoint-sum", "T_in-ramp"],
)
def test_profiled_ranges_are_checked_when_the_scenario_is_built(spec: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        Scenario.from_dict(spec)


def test_profile_ranges_allow_what_stays_legal() -> None:
    ok = {"profiles": [{"type": "step", "target": "setpoint", "amplitude": {"uniform": [-5, 5]}}]}
    assert Scenario.from_dict(ok).profiles[0].target == "setpoint"


@pytest.mark.parametrize("text", ["8e-4", "8E-4", "1e-3", "1.0e-3", "+8e-4", ".8e-3"])
def test_yaml_reads_exponent_floats(tmp_path: Path, text: str) -> None:
    """``kLaV: 8e-4`` was a string under PyYAML's YAML 1.1 float rule."""
    path = tmp_path / "s.yaml"
    path.write_text(f"params:\n  kLaV: {text}\ninitial_temperature: 2.83e2\n")
    scen = resolve_scenario(path)
    assert dict(scen.params)["kLaV"] == pytest.approx(float(text))
    assert scen.initial_temperature.support == (283.0, 283.0)


def test_yaml_keeps_integers_strings_and_dates_as_they_were() -> None:
    from alkyl_gym import yaml_io

    doc = yaml_io.load("a: 1\nb: '8e-4'\nc: 0x10\nd: abc\ne: 1_000\nf: .inf\ng: 1.5\n")
    assert doc == {"a": 1, "b": "8e-4", "c": 16, "d": "abc", "e": 1000, "f": math.inf, "g": 1.5}
    assert type(doc["a"]) is int


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"\xff\xfe\x00binary", "not a text file in UTF-8"),
        ("name: caf\u00e9\n".encode("latin-1"), "not a text file in UTF-8"),
        (b"uncertainty: 5\n", "`uncertainty` must be a mapping of factors"),
        (b"params: [1, 2]\n", "`params` must map parameter names to numbers"),
        (b"[" * 5000 + b"]" * 5000, "nested too deeply"),
        (b"[]\n", "a scenario file holds a mapping of fields (name: ..., params: ...), got list"),
        (b"0\n", "got int 0"),
        (b"false\n", "got bool False"),
        (b"''\n", "got str ''"),
        (b"", "got an empty file"),
        (b"splits:\n  train: [1]\n", "`splits.train` must be a mapping of fields"),
        (b"a: [\n", "not valid YAML"),
    ],
    ids=[
        "binary",
        "latin-1",
        "uncertainty-int",
        "params-list",
        "deep",
        "list",
        "zero",
        "false",
        "empty-string",
        "empty-file",
        "split-list",
        "syntax",
    ],
)
def test_bad_scenario_files_are_one_line_naming_the_file(
    tmp_path: Path, content: bytes, message: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=re.escape(message)) as err:
        resolve_scenario(path)
    assert str(err.value).startswith(str(path))


def test_a_shut_down_plant_scenario_resets_and_steps() -> None:
    """No feed at all is a legal plant; its reset once crashed the integrator."""
    from alkyl_gym.env import AlkylationEnv

    env = AlkylationEnv(scenario=Scenario(params={"x12_in": 0.0, "x_h": 0.0}))
    _, info = env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(np.zeros(1))
    assert math.isfinite(reward) and not (terminated or truncated)
    assert np.all(np.isfinite(info["state"]))


# --- one safe band for the env and the scenario check -------------------------------------------


def test_the_scenario_check_uses_the_env_safe_band() -> None:
    """A scenario may start and hold anywhere in the band outside which the env terminates, and
    nowhere else: the check and the env's termination read the one definition (once the check's
    band was 263.15..303.15 K, 0.15 K inside the env's 263..303 K at each end)."""
    lo, hi = EnvConfig().safe_band
    assert (lo, hi) == SAFE_BAND
    edges = Uniform(lo, hi)
    Scenario(name="edges", initial_temperature=edges, setpoint=edges)
    Scenario(name="edges", setpoint=Fixed(hi - 1.0), profiles=(Step("setpoint", amplitude=1.0),))
    for bad in (Uniform(lo - 0.01, hi), Uniform(lo, hi + 0.01)):
        with pytest.raises(ValueError, match="`initial_temperature` must be"):
            Scenario(name="out", initial_temperature=bad)
        with pytest.raises(ValueError, match="`setpoint` must be"):
            Scenario(name="out", setpoint=bad)
    with pytest.raises(ValueError, match=f"within {lo}..{hi} K"):
        Scenario(name="out", setpoint=Fixed(hi - 1.0), profiles=(Step("setpoint", amplitude=1.01),))
