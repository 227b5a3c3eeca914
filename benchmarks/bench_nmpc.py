"""Cost and accuracy of the NMPC, against references measured in the same run.

- ms per control step of ``nmpc`` (EKF + IPOPT solve, the whole ``predict``): mean, p95, max,
  next to the tuned observer-PI's ``predict`` and to one ``AlkylationEnv.step`` on the same
  episodes, interleaved step by step (one process, one thread);
- solver failures (each fell back to the last coolant and was counted) and estimator failures;
- the EKF's error in η (|η̂ − η|, K/s) over the second half of each episode, and relative;
- the reduced internal model against the full 21-state plant: the worst open-loop error in T
  over a 300 s horizon of random coolant moves, from rest, with the offset set to the true
  η − η_ss(T) at the start (nominal and uncertain plants).

Run::

    python -m benchmarks.bench_nmpc            # about 2 minutes on one core (from the root)
    python -m benchmarks.bench_nmpc --quick
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from alkyl_gym.env import AlkylationEnv, EnvConfig
from alkyl_gym.physics.kinetics import T_INDEX
from baselines import make_policy
from baselines.estimation import ReducedModel

FAMILIES = ("nominal", "load", "noisy", "cascade", "stress")


def _episode_timings(family: str, seed: int) -> dict[str, list[float]]:
    """One test episode driven by the NMPC; the observer-PI predicts on the same observations."""
    env = AlkylationEnv(scenario=family, split="test")
    nmpc = make_policy("nmpc", env)
    ref = make_policy("observer_pi", env)
    obs, info = env.reset(seed=seed)
    s_n = s_r = None
    out: dict[str, list[float]] = {"nmpc": [], "observer_pi": [], "env_step": [], "eta_err": []}
    n = env.config.n_steps
    for k in range(n):
        start = np.array([k == 0])
        t0 = time.perf_counter()
        action, s_n = nmpc.predict(obs, s_n, start)
        t1 = time.perf_counter()
        _, s_r = ref.predict(obs, s_r, start)
        t2 = time.perf_counter()
        obs, _, term, trunc, info = env.step(action)
        t3 = time.perf_counter()
        out["nmpc"].append(t1 - t0)
        out["observer_pi"].append(t2 - t1)
        out["env_step"].append(t3 - t2)
        if k >= n // 2:
            eta_hat = float(nmpc.eta_hat(s_n)[0])
            out["eta_err"].append(abs(eta_hat - info["heat_generation"]) / info["heat_generation"])
        if term or trunc:
            break
    out["failures"] = [nmpc.stats["failures"]]
    out["estimator_failures"] = [nmpc.stats.get("estimator_failures", 0)]
    return out


def _prediction_error(family: str, seed: int, true_plant: bool, horizon_s: float = 300.0) -> float:
    """Worst |T_reduced − T_full| over ``horizon_s`` of random coolant moves from the episode's
    start: the reduced model of the true plant (``true_plant``: the reduction's own error) or of
    the nominal one (what the EKF's offset must absorb)."""
    cfg = EnvConfig(action_units="kelvin")
    env = AlkylationEnv(scenario=family, split="test", config=cfg)
    _, info = env.reset(seed=seed)
    assert env.episode is not None
    model = ReducedModel(env.episode.params if true_plant else env.nominal_params, cfg.dt)
    T, uj = info["temperature"], info["coolant"]
    d = info["heat_generation"] - float(model.eta_ss(T))
    rng = np.random.default_rng(seed)
    q, lag = model.nominal.vector(), np.zeros(2)
    worst = 0.0
    for _ in range(round(horizon_s / cfg.dt)):
        u = float(np.clip(uj + rng.uniform(-2.0, 2.0), 266.0, 284.0))
        _, _, _, _, info = env.step(np.array([u]))
        T, uj = (float(v) for v in model.step(T, d, uj, u, q, lag))
        worst = max(worst, abs(T - info["state"][T_INDEX]))
    return worst


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="one seed per family")
    ap.add_argument("--seeds", type=int, default=3, help="test seeds per family")
    args = ap.parse_args(argv)
    seeds = list(range(1 if args.quick else args.seeds))
    print(f"# NMPC benchmark: {platform.processor() or platform.machine()}, one thread")
    # built once (CasADi, the η_ss fit) before timing; the settings are tuned.json's
    settings = make_policy("nmpc", AlkylationEnv()).describe()
    print(f"families {', '.join(FAMILIES)}; test seeds {seeds}; settings {settings}")
    allt: dict[str, list[float]] = {"nmpc": [], "observer_pi": [], "env_step": []}
    print(
        "\n| family | nmpc ms mean | p95 | max | × observer_pi | × env step | solver failures "
        "| estimator failures | rel. η error (2nd half) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for fam in FAMILIES:
        res: dict[str, list[float]] = {}
        for seed in seeds:
            for k, v in _episode_timings(fam, seed).items():
                res.setdefault(k, []).extend(v)
        for k in allt:
            allt[k].extend(res[k])
        ms = 1e3 * np.asarray(res["nmpc"])
        print(
            f"| {fam} | {ms.mean():.2f} | {np.percentile(ms, 95):.2f} | {ms.max():.2f} | "
            f"{np.mean(res['nmpc']) / np.mean(res['observer_pi']):.0f} | "
            f"{np.mean(res['nmpc']) / np.mean(res['env_step']):.1f} | {int(sum(res['failures']))} | "
            f"{int(sum(res['estimator_failures']))} | {np.mean(res['eta_err']):.2e} |"
        )
    ms = 1e3 * np.asarray(allt["nmpc"])
    print(
        f"\nall: nmpc {ms.mean():.2f} ms mean, p95 {np.percentile(ms, 95):.2f}, max {ms.max():.2f} "
        f"over {ms.size} steps; observer_pi {1e3 * np.mean(allt['observer_pi']):.3f} ms; "
        f"env step {1e3 * np.mean(allt['env_step']):.3f} ms"
    )
    print(
        "\n| plant | worst open-loop error in T over 300 s [K]: reduced model of the true plant "
        "| of the nominal plant |"
    )
    print("|---|---|---|")
    for fam in ("nominal", "uncertain"):
        true = [_prediction_error(fam, s, True) for s in seeds]
        nom = [_prediction_error(fam, s, False) for s in seeds]
        print(f"| {fam} (test seeds {seeds}) | {max(true):.2e} | {max(nom):.2e} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
