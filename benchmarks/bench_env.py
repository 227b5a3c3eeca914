"""Cost of the environment around the integration engine.

Every figure is printed next to the raw engine measured in the same run, interleaved repeat by
repeat so that a busy machine slows both alike:

- single env: µs per ``AlkylationEnv.step`` (raw) and through ``gymnasium.make`` (TimeLimit,
  OrderEnforcing, PassiveEnvChecker), against :func:`alkyl_gym.physics.integrator.advance` per step
  (warm-started, the same coolant sequence) and the bare compiled ``kernels.integrate``;
- vector env: µs per env-step of :class:`AlkylationVectorEnv` at N = 1, 16, 256, next to
  :func:`alkyl_gym.physics.integrator.advance_batch` per reactor-step at the same N;
- the workload: a new random coolant every interval (normalised action uniform in −0.6…0.2),
  from the scenario's start; ratios are medians of the per-round ratios to ``advance``;
- reset: mean µs of ``reset(seed=s)`` over many distinct seeds (the target: well under 1 ms, so that
  resets do not dominate short episodes),
  split into the scenario draw, the steady-state solve (``coolant_for_temperature``) and the rest.

Timings are medians (and the best) over repeats. Run::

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

import alkyl_gym  # noqa: F401  (registers Alkylation-v1)
from alkyl_gym.env import AlkylationEnv, AlkylationVectorEnv, EnvConfig
from alkyl_gym.physics import kernels as _k
from alkyl_gym.physics.integrator import advance, advance_batch
from alkyl_gym.physics.model import coolant_for_temperature
from alkyl_gym.physics.operating import SETPOINT

BLOCK = 300  # steps per timed block (inside one 360-step episode)
SIZES = (1, 16, 256)


def _actions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Random moves around the nominal coolant (the plant stays inside the safe band)."""
    return rng.uniform(-0.6, 0.2, shape).astype(np.float32)


def _single_fns() -> dict[str, Callable[[], float]]:
    """Timed blocks (µs per step) of the engine and of the single env, one coolant sequence."""
    rng = np.random.default_rng(0)
    actions = _actions(rng, (BLOCK, 1))
    raw = AlkylationEnv()
    made = gym.make("Alkylation-v1")
    cfg = raw.config
    coolants = (cfg.u_mid + cfg.u_half * actions[:, 0].astype(np.float64)).tolist()
    _, info = raw.reset(seed=1)
    x_start, params = info["state"], raw.episode.params
    p = params.packed

    def kernel() -> float:
        x, h, out = x_start.copy(), cfg.dt, np.empty(x_start.size + 1)
        sv = cfg.solver
        t0 = time.perf_counter()
        for u in coolants:
            _, _, _, h = _k.integrate(
                x, u, p, cfg.dt, SETPOINT, sv.rtol, sv.atol, h, sv.max_steps, out
            )
            x[:] = out[:-1]
        return (time.perf_counter() - t0) / BLOCK * 1e6

    def engine() -> float:
        x, h = x_start, None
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

    return {
        "advance": engine,
        "bare kernels.integrate": kernel,
        "AlkylationEnv.step": stepper(raw),
        "gymnasium.make(...).step": stepper(made),
    }


def _vector_fns(n: int) -> dict[str, Callable[[], float]]:
    """Timed blocks (µs per env-step) of ``advance_batch`` and of the vector env at N = ``n``."""
    rng = np.random.default_rng(n)
    steps = max(10, min(100, 3000 // n))
    actions = _actions(rng, (steps, n, 1))
    vec = AlkylationVectorEnv(num_envs=n)
    cfg = vec.config
    coolants = cfg.u_mid + cfg.u_half * actions[:, :, 0].astype(np.float64)
    vec.reset(seed=3)
    x_start, params = vec._plant.x.copy(), vec._plant.base_p.copy()

    def engine() -> float:
        x, h = x_start, np.full(n, cfg.dt)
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

    return {f"N={n}: advance_batch": engine, f"N={n}: AlkylationVectorEnv.step": env}


def bench_steps(repeats: int) -> tuple[dict[str, tuple[float, float]], dict[str, float]]:
    """(median, best) µs per env-step, and the medians of the per-round ratios to ``advance``.

    Every round times every function once, so a burst of load on a shared machine hits the
    reference and the env alike.
    """
    fns = _single_fns()
    for n in SIZES:
        fns.update(_vector_fns(n))
    samples: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            samples[k].append(fn())
    ref = np.asarray(samples["advance"])
    stats = {k: (float(np.median(v)), float(np.min(v))) for k, v in samples.items()}
    ratio = {k: float(np.median(np.asarray(v) / ref)) for k, v in samples.items()}
    return stats, ratio


def bench_reset(n_seeds: int, scenario: str, rounds: int = 5) -> dict[str, tuple[float, float]]:
    """Mean µs per reset over fresh seeds, and its parts: (median, best) over ``rounds`` blocks."""
    env = AlkylationEnv(scenario=scenario)
    env.reset(seed=10**6)  # compile and warm the per-parameter caches once
    per = max(1, n_seeds // rounds)
    parts: dict[str, list[float]] = {"reset(seed)": [], "scenario.sample": [], "steady state": []}
    parts["env"] = []
    for r in range(rounds):
        t0 = time.perf_counter()
        for s in range(r * per, (r + 1) * per):
            env.reset(seed=s)
        parts["reset(seed)"].append((time.perf_counter() - t0) / per * 1e6)
        # the same work in pieces, on other fresh seeds (nothing cached yet)
        rngs = [np.random.default_rng(s) for s in range(10**5 + r * per, 10**5 + (r + 1) * per)]
        t0 = time.perf_counter()
        episodes = [env.scenario.sample(g, n_steps=env.config.n_steps, dt=env.dt) for g in rngs]
        parts["scenario.sample"].append((time.perf_counter() - t0) / per * 1e6)
        t0 = time.perf_counter()
        for ep in episodes:
            if ep.initial_temperature is not None:
                coolant_for_temperature(ep.initial_temperature, ep.params)
        parts["steady state"].append((time.perf_counter() - t0) / per * 1e6)
        t0 = time.perf_counter()
        for ep in episodes:  # steady states cached now: what is left is the env's own work
            env.reset(options={"episode": ep})
        parts["env"].append((time.perf_counter() - t0) / per * 1e6)
    return {k: (float(np.median(v)), float(np.min(v))) for k, v in parts.items()}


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
    print("\n| what | µs per env-step (median) | best round | × `advance` |")
    print("|---|---:|---:|---:|")
    stats, ratio = bench_steps(repeats)
    for k, (med, best) in stats.items():
        print(f"| {k} | {med:.1f} | {best:.1f} | {ratio[k]:.2f} |")
    print(
        "\n| scenario | reset(seed) µs (median / best) | scenario.sample | steady state | env's own |"
    )
    print("|---|---:|---:|---:|---:|")
    for scenario in ("nominal", "uncertain", "load"):
        r = bench_reset(n_seeds, scenario)
        cells = " | ".join(f"{med:.0f} / {best:.0f}" for med, best in r.values())
        print(f"| {scenario} | {cells} |")
    if args.profile:
        print("\n" + profile_single())


if __name__ == "__main__":
    main()
