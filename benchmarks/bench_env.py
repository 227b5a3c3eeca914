"""Cost of the environment around the integration engine (issue 4).

Every figure is printed next to the raw engine measured in the same run, interleaved repeat by
repeat so that a busy machine slows both alike:

- single env: µs per ``AlkylationEnv.step`` (raw) and through ``gymnasium.make`` (TimeLimit,
  OrderEnforcing, PassiveEnvChecker), against :func:`alkyl_gym.integrator.advance` per step
  (warm-started, the same coolant sequence);
- vector env: µs per env-step of :class:`AlkylationVectorEnv` at N = 1, 16, 256, against
  :func:`alkyl_gym.integrator.advance_batch` per reactor-step at the same N;
- reset: mean µs of ``reset(seed=s)`` over many distinct seeds (the issue wants well under 1 ms),
  split into the scenario draw, the steady-state solve (``coolant_for_temperature``) and the rest.

Timings are medians over repeats. Run::

    python benchmarks/bench_env.py            # about a minute on 2 cores
    python benchmarks/bench_env.py --quick
    python benchmarks/bench_env.py --profile  # cProfile of the single-env step
"""

from __future__ import annotations

import argparse
import cProfile
import io
import platform
import pstats
import time
from collections.abc import Callable

import gymnasium as gym
import numba
import numpy as np

import alkyl_gym  # noqa: F401  (registers Alkylation-v0)
from alkyl_gym.env import AlkylationEnv, AlkylationVectorEnv, EnvConfig
from alkyl_gym.integrator import advance, advance_batch
from alkyl_gym.model import coolant_for_temperature

BLOCK = 300  # steps per timed block (inside one 360-step episode)
SIZES = (1, 16, 256)


def _actions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Random moves around the nominal coolant (the plant stays inside the safe band)."""
    return rng.uniform(-0.6, 0.2, shape).astype(np.float32)


def _median_interleaved(fns: dict[str, Callable[[], float]], repeats: int) -> dict[str, float]:
    """Median of each function's return value (µs per unit), the functions taking turns."""
    samples: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            samples[k].append(fn())
    return {k: float(np.median(v)) for k, v in samples.items()}


def bench_single(repeats: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    actions = _actions(rng, (BLOCK, 1))
    raw = AlkylationEnv()
    made = gym.make("Alkylation-v0")
    cfg = raw.config
    coolants = cfg.u_mid + cfg.u_half * actions[:, 0].astype(np.float64)

    def engine() -> float:
        _, info = raw.reset(seed=1)
        x, h = info["state"], None
        params = raw.episode.params
        t0 = time.perf_counter()
        for u in coolants:
            res = advance(x, u, params, cfg.dt, h0=h)
            x, h = res.x, res.h_next
        return (time.perf_counter() - t0) / BLOCK * 1e6

    def stepper(env: gym.Env) -> Callable[[], float]:
        def run() -> float:
            env.reset(seed=1)
            step = env.step
            t0 = time.perf_counter()
            for a in actions:
                step(a)
            return (time.perf_counter() - t0) / BLOCK * 1e6

        return run

    return _median_interleaved(
        {"advance": engine, "env.step": stepper(raw), "make(...).step": stepper(made)}, repeats
    )


def bench_vector(n: int, repeats: int) -> dict[str, float]:
    rng = np.random.default_rng(n)
    steps = max(10, min(100, 3000 // n))
    actions = _actions(rng, (steps, n, 1))
    vec = AlkylationVectorEnv(num_envs=n)
    cfg = vec.config
    coolants = cfg.u_mid + cfg.u_half * actions[:, :, 0].astype(np.float64)

    def engine() -> float:
        vec.reset(seed=3)
        x = vec._plant.x.copy()
        params = vec._plant.base_p.copy()
        h = np.full(n, cfg.dt)
        t0 = time.perf_counter()
        for u in coolants:
            x = advance_batch(x, u, params, cfg.dt, h=h).x
        return (time.perf_counter() - t0) / (steps * n) * 1e6

    def env() -> float:
        vec.reset(seed=3)
        step = vec.step
        t0 = time.perf_counter()
        for a in actions:
            step(a)
        return (time.perf_counter() - t0) / (steps * n) * 1e6

    return _median_interleaved({"advance_batch": engine, "vector env": env}, repeats)


def bench_reset(n_seeds: int, scenario: str) -> dict[str, float]:
    """Mean µs per reset over ``n_seeds`` fresh seeds, and the same episodes' parts."""
    env = AlkylationEnv(scenario=scenario)
    env.reset(seed=10**6)  # compile and warm the per-parameter caches once
    seeds = range(n_seeds)
    t0 = time.perf_counter()
    for s in seeds:
        env.reset(seed=s)
    total = (time.perf_counter() - t0) / n_seeds * 1e6
    rngs = [np.random.default_rng(s) for s in range(10**5, 10**5 + n_seeds)]
    t0 = time.perf_counter()
    episodes = [env.scenario.sample(r, n_steps=env.config.n_steps, dt=env.dt) for r in rngs]
    sample = (time.perf_counter() - t0) / n_seeds * 1e6
    t0 = time.perf_counter()
    for ep in episodes:
        if ep.initial_temperature is not None:
            coolant_for_temperature(ep.initial_temperature, ep.params)
    solve = (time.perf_counter() - t0) / n_seeds * 1e6
    t0 = time.perf_counter()
    for ep in episodes:  # the steady states are cached now: what is left is the env's own work
        env.reset(options={"episode": ep})
    own = (time.perf_counter() - t0) / n_seeds * 1e6
    return {"reset(seed)": total, "scenario.sample": sample, "steady state": solve, "env": own}


def profile_single(steps: int = 3000) -> str:
    env = AlkylationEnv()
    env.reset(seed=0)
    actions = _actions(np.random.default_rng(0), (steps, 1))
    pr = cProfile.Profile()
    pr.enable()
    for k, a in enumerate(actions):
        if k % BLOCK == 0:
            env.reset(seed=k)
        env.step(a)
    pr.disable()
    out = io.StringIO()
    pstats.Stats(pr, stream=out).sort_stats("tottime").print_stats(12)
    return out.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and seeds")
    ap.add_argument("--profile", action="store_true", help="print a cProfile of env.step")
    args = ap.parse_args()
    repeats = 3 if args.quick else 7
    n_seeds = 200 if args.quick else 1000
    AlkylationVectorEnv(num_envs=2).reset(seed=0)  # load the compiled kernels
    print(
        f"# bench_env: {platform.processor() or platform.machine()}, "
        f"numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads), "
        f"dt = {EnvConfig().dt} s, medians of {repeats} repeats"
    )
    print("\n| what | µs per step | × engine |\n|---|---:|---:|")
    single = bench_single(repeats)
    ref = single["advance"]
    for k, v in single.items():
        print(f"| single: {k} | {v:.1f} | {v / ref:.2f} |")
    for n in SIZES:
        res = bench_vector(n, repeats)
        ref = res["advance_batch"]
        for k, v in res.items():
            print(f"| N={n}: {k} (per env-step) | {v:.1f} | {v / ref:.2f} |")
    print("\n| scenario | reset(seed) µs | scenario.sample | steady state | env's own |")
    print("|---|---:|---:|---:|---:|")
    for scenario in ("nominal", "uncertain", "load"):
        r = bench_reset(n_seeds, scenario)
        print(
            f"| {scenario} | {r['reset(seed)']:.0f} | {r['scenario.sample']:.0f} "
            f"| {r['steady state']:.0f} | {r['env']:.0f} |"
        )
    if args.profile:
        print("\n" + profile_single())


if __name__ == "__main__":
    main()
