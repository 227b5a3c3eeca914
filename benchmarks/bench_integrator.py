"""Speed, memory, latency and accuracy of the integration engine against SciPy.

Everything is measured in ONE run, on the same machine, against references timed in that run:

- (a) the reference: ``solve_ivp(method="BDF")``, the plain NumPy right-hand side of
  :mod:`alkyl_gym.physics.numpy_model`, finite-difference Jacobian, rtol 1e-6, atol 1e-9;
- (b) ``solve_ivp(method="Radau")`` with the compiled rhs and the analytic Jacobian;
- (c) :func:`alkyl_gym.physics.integrator.advance`, one reactor, warm-started with the previous ``h_next``;
- (d) :func:`alkyl_gym.physics.integrator.advance_batch` at N = 1, 16, 256, 1024 (per reactor-step).

A control step is one 10 s interval with the coolant held; the coolant moves at random
(uniform in 263.15–288.15 K, a new value every interval) from the steady state at 273.7 K.
Timings are medians over repeats (the machine is shared). Run::

    python -m benchmarks.bench_integrator            # full, about two minutes on 2 cores (from the root)
    python -m benchmarks.bench_integrator --quick    # fewer repeats
    python -m benchmarks.bench_integrator --json out.json
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from alkyl_gym.physics import kernels as _k
from alkyl_gym.physics import model, numpy_model
from alkyl_gym.physics.integrator import DEFAULT_OPTIONS, advance, advance_batch
from alkyl_gym.physics.kinetics import N_SPECIES, N_STATES, T_INDEX
from alkyl_gym.physics.operating import COOLANT_BOUNDS, SETPOINT
from alkyl_gym.physics.params import DEFAULT_PARAMS, ReactorParams
from benchmarks.conditions import cpu_snapshot, foreign_load, machine, provenance
from benchmarks.latency import first_step_latency

DT = 10.0  # [s] control interval
U_LOW, U_HIGH = COOLANT_BOUNDS  # [K] coolant bounds
U_NOMINAL = model.NOMINAL_COOLANT  # [K] the steady state the runs start from (273.7)
EPISODE = 3600.0  # [s]
REF_RTOL, REF_ATOL = 1e-6, 1e-9  # the reference's tolerances: SciPy's usual tight setting
ACC_RTOL, ACC_ATOL = 1e-10, 1e-14  # the accuracy reference (Radau)
BATCH_SIZES = (1, 16, 256, 1024)
TARGET_SINGLE = 30.0  # × the reference per control step
TARGET_BATCH256 = 100.0  # × the reference per reactor-step
TARGET_DT_K = 1e-3  # [K]
TARGET_SPECIES = 1.0  # in units of (1e-4 |x_ref| + 1e-9 mol/m³)


def _coolants(rng: np.random.Generator, shape: int | tuple[int, ...]) -> np.ndarray:
    return rng.uniform(U_LOW, U_HIGH, shape)


def _median_us(samples: list[float]) -> dict[str, float]:
    a = np.asarray(samples)
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max())}


# --- timings --------------------------------------------------------------------------------


def time_solve_ivp(
    method: str,
    f: Callable,
    jac: Callable | None,
    x0: np.ndarray,
    us: np.ndarray,
    params: ReactorParams,
    repeats: int,
) -> dict:
    """µs per control step of a fresh ``solve_ivp`` call per interval, as an env would make it."""
    per_step, nfev, njev, nsteps = [], 0, 0, 0
    for _ in range(repeats):
        x = x0.copy()
        t0 = time.perf_counter()
        for u in us:
            sol = solve_ivp(
                f,
                (0.0, DT),
                x,
                method=method,
                args=(u, params),
                rtol=REF_RTOL,
                atol=REF_ATOL,
                jac=jac,
            )
            if not sol.success:
                raise RuntimeError(f"{method} failed: {sol.message}")
            x = sol.y[:, -1]
            nfev += sol.nfev
            njev += sol.njev
            nsteps += len(sol.t) - 1
        per_step.append((time.perf_counter() - t0) / len(us) * 1e6)
    n = repeats * len(us)
    return {
        "us_per_step": _median_us(per_step),
        "nfev_per_interval": nfev / n,
        "njev_per_interval": njev / n,
        "steps_per_interval": nsteps / n,
    }


def time_advance(x0: np.ndarray, us: np.ndarray, params: ReactorParams, repeats: int) -> dict:
    per_step, kernel_step, steps, rejected = [], [], 0, 0
    p = params.packed
    out = np.empty(N_STATES + 1)
    opts = DEFAULT_OPTIONS
    for _ in range(repeats):
        x, h = x0.copy(), None
        t0 = time.perf_counter()
        for u in us:
            res = advance(x, u, params, DT, h0=h)
            x, h = res.x, res.h_next
            steps += res.steps
            rejected += res.rejected
        per_step.append((time.perf_counter() - t0) / len(us) * 1e6)
        # the bare kernel on the same trajectory: what the Python wrapper costs on top
        y, h = x0.copy(), DT
        t0 = time.perf_counter()
        for u in us:
            _, _, _, h = _k.integrate(
                y, u, p, DT, SETPOINT, opts.rtol, opts.atol, h, opts.max_steps, out
            )
            y = out[:N_STATES].copy()
        kernel_step.append((time.perf_counter() - t0) / len(us) * 1e6)
    n = repeats * len(us)
    return {
        "us_per_step": _median_us(per_step),
        "kernel_us_per_step": _median_us(kernel_step),
        "steps_per_interval": steps / n,
        "rejected_per_interval": rejected / n,
    }


def time_batch(x0: np.ndarray, n: int, n_steps: int, params: ReactorParams, repeats: int) -> dict:
    rng = np.random.default_rng(1000 + n)
    U = _coolants(rng, (n_steps, n))
    p = params.packed
    advance_batch(np.tile(x0, (n, 1)), U[0], p, DT)  # any first-call cost out of the timing
    per_rs, steps = [], 0
    for _ in range(repeats):
        X = np.tile(x0, (n, 1))
        H = np.full(n, DT)
        t0 = time.perf_counter()
        for k in range(n_steps):
            res = advance_batch(X, U[k], p, DT, h=H)
            X = res.x
            steps += int(res.steps.sum())
        if np.any(res.status != 0):
            raise RuntimeError(f"batch N={n}: status {np.unique(res.status)}")
        per_rs.append((time.perf_counter() - t0) / (n_steps * n) * 1e6)
    return {
        "us_per_reactor_step": _median_us(per_rs),
        "steps_per_interval": steps / (repeats * n_steps * n),
    }


def batch_memory(x0: np.ndarray, n: int, params: ReactorParams) -> dict:
    """Peak Python-visible allocation of one advance_batch call (inputs, outputs), per reactor.

    The kernel's own scratch (state vectors, Jacobian, iteration matrix, LU pivots) is allocated
    by numba per reactor *in flight*, i.e. per thread, and freed after; it is reported apart.
    """
    rng = np.random.default_rng(7)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    X = np.tile(x0, (n, 1))
    U = _coolants(rng, n)
    P = np.tile(params.packed, (n, 1))
    H = np.full(n, DT)
    res = advance_batch(X, U, P, DT, h=H)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del res
    scratch = 8 * (4 * N_STATES + 4 * N_STATES + 2 * N_STATES**2 + N_STATES + 2 * _k.NR)
    return {
        "n": n,
        "bytes_per_reactor": (peak - base) / n,
        "kernel_scratch_bytes_per_thread": scratch,
    }


# --- accuracy -------------------------------------------------------------------------------


def _reference(x0: np.ndarray, us: np.ndarray, params: ReactorParams, method: str) -> np.ndarray:
    """The state after every interval by ``solve_ivp``: ``Radau`` (the compiled rhs and analytic
    Jacobian at the accuracy tolerances) or ``BDF`` (the NumPy rhs, finite differences, at the
    reference's tolerances)."""
    radau = method == "Radau"
    f = model.rhs if radau else numpy_model.rhs
    tols: dict[str, Any] = (
        {"rtol": ACC_RTOL, "atol": ACC_ATOL, "jac": model.jacobian}
        if radau
        else {"rtol": REF_RTOL, "atol": REF_ATOL}
    )
    xs, x = [x0], x0
    for u in us:
        sol = solve_ivp(f, (0.0, DT), x, method=method, args=(u, params), **tols)
        if radau and not sol.success:
            raise RuntimeError(f"reference Radau failed: {sol.message}")
        x = sol.y[:, -1]
        xs.append(x)
    return np.array(xs)


def _errors(xs: np.ndarray, ref: np.ndarray) -> dict:
    dT = np.abs(xs[:, T_INDEX] - ref[:, T_INDEX])
    c, cr = xs[:, :N_SPECIES], ref[:, :N_SPECIES]
    metric = np.abs(c - cr) / (1e-4 * np.abs(cr) + 1e-9)
    worst = np.unravel_index(np.argmax(metric), metric.shape)
    return {
        "max_abs_dT_K": float(dT.max()),
        "max_species_metric": float(metric.max()),
        "worst_species": int(worst[1]),
        "worst_time_s": float(worst[0] * DT),
        "max_species_rel": float((np.abs(c - cr) / np.maximum(np.abs(cr), 1e-300)).max()),
    }


def accuracy(param_sets: dict[str, ReactorParams], with_bdf: bool) -> dict:
    n = round(EPISODE / DT)
    rng = np.random.default_rng(2024)
    us = _coolants(rng, n)  # the same coolant sequence for every parameter set
    results = {}
    for name, params in param_sets.items():
        x0 = model.steady_state(U_NOMINAL, params)
        xs, x, h, steps, rejected = [x0], x0, None, 0, 0
        for u in us:
            res = advance(x, u, params, DT, h0=h)
            x, h = res.x, res.h_next
            steps += res.steps
            rejected += res.rejected
            xs.append(x)
        xs = np.array(xs)
        # the batch engine on the same episode must give the same numbers as the single one
        X, H = x0[None].copy(), np.full(1, DT)
        for u in us:
            X = advance_batch(X, np.array([u]), params.packed, DT, h=H).x
        t0 = time.perf_counter()
        ref = _reference(x0, us, params, "Radau")
        ref_s = time.perf_counter() - t0
        entry = {
            "advance": _errors(xs, ref),
            "steps_per_interval": steps / n,
            "rejected_per_interval": rejected / n,
            "batch_equals_single": bool(np.array_equal(X[0], xs[-1])),
            "T_range_K": [float(ref[:, T_INDEX].min()), float(ref[:, T_INDEX].max())],
            "reference_seconds": ref_s,
        }
        if with_bdf:
            entry["bdf_reference"] = _errors(_reference(x0, us, params, "BDF"), ref)
        results[name] = entry
    return results


# --- profile --------------------------------------------------------------------------------


def profile_single(x0: np.ndarray, us: np.ndarray, params: ReactorParams) -> dict:
    prof = cProfile.Profile()
    x, h = x0.copy(), None
    prof.enable()
    for u in us:
        res = advance(x, u, params, DT, h0=h)
        x, h = res.x, res.h_next
    prof.disable()
    stats = pstats.Stats(prof)
    total = stats.total_tt
    kernel = sum(
        tt
        for (fn, _, name), (_, _, tt, _, _) in stats.stats.items()
        if fn.endswith("kernels.py") and name == "integrate"
    )
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(8)
    top = [line for line in buf.getvalue().splitlines() if line.strip()][-9:]
    return {
        "calls": len(us),
        "total_s": total,
        "kernel_fraction": kernel / total,
        "wrapper_fraction": 1.0 - kernel / total,
        "top_tottime": top,
    }


# --- report ---------------------------------------------------------------------------------


def _timings(
    report: dict, x0: np.ndarray, us: np.ndarray, params: Any, quick: bool, repeats: int
) -> tuple[dict[str, float], dict[str, float]]:
    """Every engine's µs per step and its ratio to the reference, printed as a table; returns
    the medians and the ratios."""
    n_ref = 20 if quick else 40
    n_single = 300 if quick else 1000
    # Round-robin: every round times every engine once, so that a burst of foreign load hits
    # them alike; the ratios are medians of the per-round ratios.
    engines: dict[str, tuple[str, Callable[[], dict], str]] = {
        "bdf": ("(a) solve_ivp BDF, numpy rhs, FD Jacobian", lambda: time_solve_ivp(
            "BDF", numpy_model.rhs, None, x0, us[:n_ref], params, 1), "us_per_step"),
        "radau": ("(b) solve_ivp Radau, compiled rhs + jac", lambda: time_solve_ivp(
            "Radau", model.rhs, model.jacobian, x0, us[:n_ref], params, 1), "us_per_step"),
        "advance": ("(c) advance (single)", lambda: time_advance(
            x0, us[:n_single], params, 1), "us_per_step"),
        "kernel": ("    bare kernels.integrate (same loop)", None, "kernel_us_per_step"),
    }  # fmt: skip
    for n in BATCH_SIZES:
        n_steps = max(10, min(200, 40_000 // (n * (2 if quick else 1)) // 10))
        engines[f"batch{n}"] = (
            f"(d) advance_batch N={n} (per reactor-step)",
            lambda n=n, n_steps=n_steps: time_batch(x0, n, n_steps, params, 1),
            "us_per_reactor_step",
        )
    samples: dict[str, list[float]] = {key: [] for key in engines}
    last: dict[str, dict] = {}
    cpu0 = cpu_snapshot()
    for _ in range(repeats):
        for key, (_, fn, field) in engines.items():
            if fn is None:  # measured inside another engine's run
                continue
            res = fn()
            last[key] = res
            samples[key].append(res[field]["median"])
            if key == "advance":
                samples["kernel"].append(res["kernel_us_per_step"]["median"])
    last["kernel"] = {"steps_per_interval": float("nan")}
    report["foreign_load_timing"] = foreign_load(cpu0)
    med = {key: float(np.median(v)) for key, v in samples.items()}
    ratio = {
        key: float(np.median(np.asarray(samples["bdf"]) / np.asarray(v)))
        for key, v in samples.items()
    }
    report["timings_us"] = {key: _median_us(v) for key, v in samples.items()}
    report["ratios_to_reference"] = ratio
    report["steps_per_interval"] = {k: last[k]["steps_per_interval"] for k in engines}
    report["reference_counts"] = {
        k: {f: last[k][f] for f in ("nfev_per_interval", "njev_per_interval")}
        for k in ("bdf", "radau")
    }
    print()
    print(f"{'engine':48s} {'µs/step':>10s} {'steps/s':>10s} {'× ref':>8s} {'Rodas/int':>9s}")
    for key, (label, _, _) in engines.items():
        spi = last[key]["steps_per_interval"]
        print(f"{label:48s} {med[key]:10.1f} {1e6 / med[key]:10.0f} {ratio[key]:8.1f} {spi:9.2f}")
    print("  (µs/step per reactor-step for the batch; × ref: median of per-round ratios; last")
    print("   column: accepted integrator steps per 10 s interval)")
    fl = report["foreign_load_timing"]
    print(f"  other processes used {100 * fl:.0f} % of the machine's CPU during the timings")

    return med, ratio


def _memory(report: dict, x0: np.ndarray, params: Any) -> None:
    """Peak memory per reactor of a batch of 1024."""
    mem = batch_memory(x0, 1024, params)
    report["memory"] = mem
    print(
        f"\npeak memory per reactor (tracemalloc, N={mem['n']}): "
        f"{mem['bytes_per_reactor']:.0f} B; kernel scratch {mem['kernel_scratch_bytes_per_thread']} "
        f"B per thread in flight (numba, not traced)"
    )


def _latency(report: dict, x0: np.ndarray, quick: bool) -> None:
    """The first step's latency in a new process, with a warm and a cold compilation cache."""
    lat = first_step_latency(x0, warm_repeats=2 if quick else 3)
    report["latency"] = lat
    w, c = lat["warm_cache"], lat["cold_cache"]
    print(
        "\nfirst-step latency in a new process [s]:  import  1st advance  2nd  "
        "1st batch  2nd  (process wall)"
    )
    for label, d in (("warm on-disk cache", w), ("cold (fresh NUMBA_CACHE_DIR)", c)):
        print(
            f"  {label:30s} {d['import_s']:6.2f} {d['first_advance_s']:10.3f} "
            f"{d['second_advance_s']:8.5f} {d['first_batch_s']:8.3f} "
            f"{d['second_batch_s']:8.5f}  ({d['process_wall_s']:.1f})"
        )


def _accuracy(report: dict, params: Any) -> dict:
    """The integrator's error over an episode against a tight Radau, on three parameter sets."""
    param_sets = {
        "defaults": params,
        "A×2, γ−30%": params.scaled_kinetics(2.0).replace(gamma=0.7 * params.gamma),
        "A÷2, γ−30%": params.scaled_kinetics(0.5).replace(gamma=0.7 * params.gamma),
    }
    acc = accuracy(param_sets, with_bdf=True)
    report["accuracy"] = acc
    print(
        f"\naccuracy over a {EPISODE:g} s episode (360 random coolant moves) vs Radau "
        f"rtol {ACC_RTOL:g} atol {ACC_ATOL:g}; species metric = max |Δx|/(1e-4|x_ref|+1e-9)"
    )
    print(
        f"  {'params':14s} {'max|ΔT| K':>11s} {'species':>9s} {'steps/int':>9s} "
        f"{'rej/int':>8s} {'batch==single':>13s} | BDF ref: {'max|ΔT|':>9s} {'species':>8s}"
    )
    for name, e in acc.items():
        a, b = e["advance"], e["bdf_reference"]
        print(
            f"  {name:14s} {a['max_abs_dT_K']:11.2e} {a['max_species_metric']:9.3f} "
            f"{e['steps_per_interval']:9.2f} {e['rejected_per_interval']:8.2f} "
            f"{e['batch_equals_single']!s:>13s} |          {b['max_abs_dT_K']:9.2e} "
            f"{b['max_species_metric']:8.3f}"
        )

    return acc


def _profile(report: dict, x0: np.ndarray, us: np.ndarray, params: Any, med: dict) -> None:
    """Where a single ``advance`` call spends its time (cProfile), over the coolants ``us``."""
    prof = profile_single(x0, us, params)
    report["profile"] = prof
    print(
        f"\ncProfile of {prof['calls']} advance() calls: kernel (numba dispatch + Rodas3) "
        f"{100 * prof['kernel_fraction']:.0f} %, Python wrapper {100 * prof['wrapper_fraction']:.0f} %"
        f" of {1e6 * prof['total_s'] / prof['calls']:.1f} µs/call (profiler overhead included)"
    )
    print("\n".join("  " + line for line in prof["top_tottime"]))
    print(
        f"  without the profiler: advance {med['advance']:.1f} µs, bare kernel "
        f"{med['kernel']:.1f} µs per step"
    )


def _targets(report: dict, ratio: dict[str, float], acc: dict) -> None:
    """The speed and accuracy targets, PASS or FAIL."""
    r_single = ratio["advance"]
    r_256 = ratio["batch256"]
    dT = max(e["advance"]["max_abs_dT_K"] for e in acc.values())
    sp = max(e["advance"]["max_species_metric"] for e in acc.values())
    targets = {
        f"single ≥ {TARGET_SINGLE:g}× reference": (r_single >= TARGET_SINGLE, f"{r_single:.0f}×"),
        f"batch N=256 ≥ {TARGET_BATCH256:g}× reference": (
            r_256 >= TARGET_BATCH256,
            f"{r_256:.0f}×",
        ),
        f"max |ΔT| ≤ {TARGET_DT_K:g} K": (dT <= TARGET_DT_K, f"{dT:.2e} K"),
        f"species metric ≤ {TARGET_SPECIES:g}": (sp <= TARGET_SPECIES, f"{sp:.3f}"),
    }
    print("\ntargets:")
    for name, (ok, value) in targets.items():
        print(f"  {'PASS' if ok else 'FAIL'}  {name:34s} {value}")
    report["targets"] = {k: {"pass": ok, "value": v} for k, (ok, v) in targets.items()}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and steps")
    ap.add_argument("--json", metavar="PATH", help="also write every figure to this JSON file")
    ap.add_argument("--no-latency", action="store_true", help="skip the subprocess latency runs")
    args = ap.parse_args(argv)

    repeats = 3 if args.quick else 7
    n_ref = 20 if args.quick else 40
    n_single = 300 if args.quick else 1000
    params = DEFAULT_PARAMS
    wall0 = time.perf_counter()
    x0 = model.steady_state(U_NOMINAL, params)
    rng = np.random.default_rng(0)
    us = _coolants(rng, max(n_ref, n_single))
    advance(x0, 270.0, params, DT)  # first-call costs out of the timings
    numpy_model.rhs(0.0, x0, 270.0, params)

    report: dict = {"machine": machine(), "engine": provenance()}
    report.update(quick=args.quick, repeats=repeats)
    print(f"machine: {report['machine']}")
    print(f"engine: {report['engine']}")
    print(
        f"control step: {DT:g} s, coolant uniform in [{U_LOW}, {U_HIGH}] K every step, "
        f"start at the steady state for u = {U_NOMINAL} K; medians of {repeats} repeats"
    )
    med, ratio = _timings(report, x0, us, params, args.quick, repeats)
    _memory(report, x0, params)
    if not args.no_latency:
        _latency(report, x0, args.quick)
    acc = _accuracy(report, params)
    _profile(report, x0, us[:n_single], params, med)
    _targets(report, ratio, acc)
    report["wall_s"] = time.perf_counter() - wall0
    print(f"\nbenchmark wall time {report['wall_s']:.0f} s")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2, ensure_ascii=False)
    return report


if __name__ == "__main__":
    main()
