"""The clairvoyant bound (baselines/bound/) and the cache of the expensive rows (baselines/cache.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from alkyl_gym.physics import kernels as _k  # noqa: E402
from alkyl_gym.physics.kinetics import N_STATES  # noqa: E402
from alkyl_gym.physics.model import coolant_for_temperature  # noqa: E402
from alkyl_gym.physics.params import DEFAULT_PARAMS  # noqa: E402
from alkyl_gym.scenarios import resolve_scenario  # noqa: E402
from baselines import bound  # noqa: E402
from baselines import cache as rc  # noqa: E402
from baselines.bound import episode as bound_episode  # noqa: E402
from baselines.bound import model, nlp  # noqa: E402
from baselines.bound.cli import main as bound_main  # noqa: E402
from baselines.cached_rows import bound_row  # noqa: E402

#: the leaderboard's policies, registered as evaluate.py does
pytestmark = pytest.mark.usefixtures("leaderboard_policies")
SEED = 10_000_000

# the roles the application registers (baselines/, agents/)
RATIO_BASE = "observer_pi"
BOUND = "clairvoyant"


# ------------------------------------------------------------------------------ the model


def test_casadi_rhs_matches_the_kernel():
    xs, us, ps = (
        ca.SX.sym("x", N_STATES),
        ca.SX.sym("u"),
        ca.SX.sym("p", DEFAULT_PARAMS.packed.size),
    )
    f = ca.Function("f", [xs, us, ps], [model.casadi_rhs(xs, us, ps)])
    rng = np.random.default_rng(0)
    for T in (276.0, 283.0, 291.0):
        _, x = coolant_for_temperature(T)
        x = x * rng.uniform(0.5, 1.5, N_STATES)
        x[-1] = T
        p = DEFAULT_PARAMS.replace(kLaV=5e-4, x12_in=160.0).scaled_kinetics(1.3, 200.0).packed
        got = np.asarray(f(x, 270.0, p)).reshape(-1)
        want = _k.rhs_kernel(x, 270.0, p)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-300)


def test_radau_tables_integrate_and_differentiate_polynomials():
    tau, C, B = model.radau(3)
    assert tau[-1] == pytest.approx(1.0)
    nodes = np.concatenate([[0.0], tau])
    # the quadrature is exact to degree 2d - 2 = 4 and the derivative matrix to degree d
    for deg in range(5):
        assert B @ tau**deg == pytest.approx(1.0 / (deg + 1))
    for deg in range(4):
        assert nodes**deg @ C == pytest.approx(deg * tau ** max(deg - 1, 0))


# ------------------------------------------------------------------------------ solving


@pytest.fixture(scope="module")
def nominal_bound():
    data = bound.episode_data(resolve_scenario("nominal", "test"), SEED)
    return data, bound.solve_episode(data)


def test_bound_converges_and_its_replay_agrees(nominal_bound):
    data, res = nominal_bound
    sv = res["solver"]
    assert sv["status"] == "Solve_Succeeded"
    assert sv["inf_pr"] < 1e-6 and sv["inf_du"] < 1e-6
    assert len(res["coolant"]) == data.config.n_steps
    # the reported ISEC is an independent replay through the env
    again = bound.replay(data, np.asarray(res["coolant"]))
    assert again["isec"] == res["isec"]
    assert not again["terminated"]
    assert abs(sv["objective"] - res["isec"]) <= bound.REPLAY_TOLERANCE * res["isec"]


def test_bound_beats_its_warm_start_and_any_perturbation(nominal_bound):
    data, res = nominal_bound
    u = np.asarray(res["coolant"])
    assert res["isec"] < res["solver"]["starts"][0]["start_isec"]
    rng = np.random.default_rng(1)
    for _ in range(3):
        worse = bound.replay(data, u + rng.normal(0.0, 0.05, u.size))["isec"]
        assert worse > res["isec"]


def test_bad_scenario_and_seed_are_named():
    with pytest.raises(ValueError, match="nosuch"):
        bound.solve("nosuch", [SEED])
    with pytest.raises(ValueError, match="non-negative integers"):
        bound.solve("nominal", [-1])
    with pytest.raises(ValueError, match="at least one seed"):
        bound.solve("nominal", [])
    with pytest.raises(FileNotFoundError):
        bound.solve("no/such/file.yml", [SEED])
    with pytest.raises(ValueError, match="linear_solver"):
        bound.BoundSettings(linear_solver="ma27")
    with pytest.raises(SystemExit):
        bound_main(["--scenario", "nosuch", "--seeds", str(SEED)])


# ------------------------------------------------------------------------------ the cache


def _toy(calls: list[int], offset: float = 0.0) -> rc.CachedRow:
    def compute(scenario, seed):
        calls.append(seed)
        return {"isec": float(seed % 7) + offset, "scenario": scenario.name}

    return rc.CachedRow("toy", {"offset": offset}, compute)


def test_cache_computes_once_and_keys_by_settings(tmp_path, monkeypatch):
    monkeypatch.setenv("ALKYL_GYM_CACHE", str(tmp_path))
    calls: list[int] = []
    seeds = [SEED, SEED + 1]
    first = rc.lookup(_toy(calls), "nominal", seeds, progress=False)
    assert calls == seeds and rc.isec_by_seed(first) == {s: float(s % 7) for s in seeds}
    again = rc.lookup(_toy(calls), "nominal", seeds, progress=False)
    assert calls == seeds and rc.isec_by_seed(again) == rc.isec_by_seed(first)
    # other settings are another key: recomputed, never reused
    other = rc.lookup(_toy(calls, offset=1.0), "nominal", seeds[:1], progress=False)
    assert calls == [*seeds, SEED] and other[SEED]["isec"] == float(SEED % 7) + 1.0
    # another scenario is another key too
    with pytest.raises(KeyError, match="not cached"):
        rc.lookup(_toy(calls), "load", seeds, compute_missing=False)
    doc = json.loads((tmp_path / "toy_nominal.json").read_text())
    key = next(iter(doc["entries"]))
    assert key.split("/")[0] == "toy" and key.endswith(f"/{rc.env_version()}")
    assert doc["provenance"]["versions"]["alkyl_gym"]


def _other_code():
    return rc.CachedRow("toy4", {"k": 2}, _toy_result)


def _toy_result(scenario, seed):
    return {"isec": 1.0}


def test_a_worker_with_other_code_refuses_the_row():
    row = rc.CachedRow("toy4", {"k": 1}, _toy_result, rebuild=_other_code)
    sc = resolve_scenario("nominal", "test")
    with pytest.raises(RuntimeError, match="same code"):
        rc.compute_chunk(row, "nominal", sc, [SEED])
    same = rc.CachedRow("toy4", {"k": 2}, _toy_result, rebuild=_other_code)
    assert rc.compute_chunk(same, "nominal", sc, [SEED])[0][1]["isec"] == 1.0


def test_cache_skips_unstartable_seeds(tmp_path, monkeypatch):
    from alkyl_gym.physics.model import SteadyStateError

    monkeypatch.setenv("ALKYL_GYM_CACHE", str(tmp_path))

    def compute(scenario, seed):
        if seed == SEED:
            raise SteadyStateError("no physical steady state")
        return {"isec": 1.0}

    res = rc.lookup(rc.CachedRow("toy2", {}, compute), "nominal", [SEED, SEED + 1], progress=False)
    assert "skipped" in res[SEED] and rc.isec_by_seed(res) == {SEED + 1: 1.0}


def test_cache_rejects_a_result_without_isec(tmp_path, monkeypatch):
    monkeypatch.setenv("ALKYL_GYM_CACHE", str(tmp_path))
    ref = rc.CachedRow("toy3", {}, lambda sc, s: {"isec": float("nan")})
    with pytest.raises(ValueError, match="finite 'isec'"):
        rc.lookup(ref, "nominal", [SEED], progress=False)


# ------------------------------------------------------------------------------ the leaderboard


def _job(policy, isec, seeds, kind="baseline", privileged=False):
    from alkyl_gym import leaderboard as lb
    from alkyl_gym.metrics import METRIC_NAMES

    isec = np.asarray(isec, dtype=float)
    metrics = {m: np.zeros_like(isec) for m in METRIC_NAMES}
    metrics["isec"] = isec
    t = np.linspace(0.0, 3600.0, 5)
    example = {"time": t, "temperature": 283 + 0 * t, "setpoint": 283 + 0 * t, "coolant": t}
    return lb.JobResult(
        policy, kind, "load", privileged, list(seeds), metrics, example, [], {}, 0.1
    )


def test_regret_is_paired_on_the_bound_seeds():
    from alkyl_gym import leaderboard as lb

    seeds = (1, 2, 3, 4)
    ref = np.array([10.0, 100.0, 20.0, 50.0])
    b = np.array([5.0, 60.0])  # the bound on seeds 1 and 2 only
    specs = (
        lb.PolicySpec(RATIO_BASE, "baseline", role="ratio_base"),
        lb.PolicySpec("agent_x", "agent", "x.zip"),
        lb.PolicySpec(BOUND, "cached", role="bound"),
    )
    agent = ref - np.array([4.0, 30.0, 1.0, 1.0])  # closes 4/5 and 30/40 of the headroom
    results = [
        _job(RATIO_BASE, ref, seeds),
        _job("agent_x", agent, seeds, kind="agent"),
        _job(BOUND, b, seeds[:2], kind="cached", privileged=True),
    ]
    board = lb.aggregate(lb.Plan(specs, ("load",), seeds), results, wall_s=1.0)
    assert board.rows[0]["policy"] == BOUND  # heads the family, unranked
    r_ref, r_agent, r_b = (board.row(p, "load") for p in (RATIO_BASE, "agent_x", BOUND))
    assert r_ref["regret_mean"] == pytest.approx((5.0 + 40.0) / 2)
    assert r_agent["regret_mean"] == pytest.approx((1.0 + 10.0) / 2)
    assert r_agent["headroom_closed"] == pytest.approx(1.0 - 11.0 / 45.0)
    assert r_agent["headroom_closed_ci_low"] <= r_agent["headroom_closed"]
    assert r_agent["headroom_closed"] <= r_agent["headroom_closed_ci_high"]
    assert r_agent["regret_episodes"] == 2 and r_b["regret_mean"] == 0.0
    # the bound's ratio is paired on its own two seeds
    assert r_b["isec_ratio"] == pytest.approx(65.0 / 110.0)
    md = lb.to_markdown(board)
    assert "clairvoyant † (2 episodes)" in md and "headroom closed" in md
    assert "**RL wins**" in md  # the bound is never the winner
    assert set(lb.COLUMNS) >= set(lb.REGRET_COLUMNS)


#: Cached seeds per family on which every leaderboard controller is checked against the bound
#: (the default run; the slow run checks all the cached seeds).
CHECKED = 3


@pytest.fixture
def one_thread():
    # as the leaderboard's workers: numba's threads only contend on a busy machine
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


def _check_below(family: str, seeds: list[int]) -> None:
    from alkyl_gym import leaderboard as lb

    b = rc.isec_by_seed(rc.lookup(bound_row(), family, seeds, compute_missing=False))
    for spec in lb.known_policies().values():
        if spec.kind == "cached":
            continue
        res = lb.run_job(spec, family, seeds)
        for s, v in zip(res.seeds, res.metrics["isec"]):
            if s in b:
                # the bound is an optimum to IPOPT's tolerance, replayed: 1e-6 for round-off
                assert v >= b[s] * (1 - 1e-6), f"{spec.name} seed {s}: {v} < bound {b[s]}"


@pytest.mark.parametrize("family", list(__import__("alkyl_gym").scenarios.SCENARIO_FAMILIES))
def test_no_controller_scores_below_the_bound(family, one_thread):
    _check_below(family, rc.cache_seeds(CHECKED))


@pytest.mark.slow
@pytest.mark.parametrize("family", list(__import__("alkyl_gym").scenarios.SCENARIO_FAMILIES))
def test_no_controller_scores_below_the_bound_on_every_cached_seed(family, one_thread):
    _check_below(family, rc.cache_seeds())


@pytest.mark.slow
@pytest.mark.parametrize(
    ("family", "seed"),
    [
        ("nominal", SEED),
        ("load", SEED),
        ("cascade", SEED),
        ("startup", SEED),
        # the seeds the nominal scaling did not solve: kLaV starvation (concentrations 1e-21 to
        # 1e12 of the nominal ones), and shifted's two
        ("stress", SEED + 4),
        ("shifted", SEED + 3),
        ("shifted", SEED + 15),
    ],
)
def test_recomputed_bound_matches_the_cache(family, seed):
    cached = rc.lookup(bound_row(), family, [seed], compute_missing=False)[seed]
    fresh = bound.solve(family, [seed])[0]
    assert fresh["solver"]["status"] == "Solve_Succeeded"
    assert fresh["isec"] == pytest.approx(cached["isec"], rel=1e-6)


def test_episode_scales_follow_the_trajectory():
    """The states are scaled by their own magnitudes along the start (here a starving stress
    episode, whose concentrations leave the nominal ones by up to 21 decades)."""
    data = bound.episode_data(resolve_scenario("stress", "test"), SEED + 4)
    prob = nlp.problem(data.config.n_steps, data.config.dt, bound.BoundSettings())
    u = bound.start_sequence(data, "constant")
    pts = bound_episode.simulate_points(data, u, prob.tau, 1)
    s, row = bound.episode_scales(data, pts, data.config.dt)
    scaled = np.delete(np.abs(pts) / s, model.T_INDEX, axis=1)  # T is scaled as (T − 283) / 10
    assert scaled.max() == pytest.approx(1.0) and s[model.T_INDEX] == 10.0
    nominal, _ = model.nominal_scales()
    assert np.max(np.abs(np.log10(s / nominal))) > 10  # far from the nominal scales
    assert np.all(row >= s)
