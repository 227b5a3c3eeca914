"""Scores of a controller: per-episode metrics from a :class:`~alkyl_gym.evaluation.Rollout`
and their aggregation over episodes (mean with a bootstrap interval, paired ratio to a reference).

Per episode (``e_k = T_k − T_ref,k`` at the sample times ``t_k = (k + 1) dt``, the end of each
control interval; ``N`` intervals in a full episode, ``n ≤ N`` of them run):

===========================  ======  ===============================================================
metric                       unit    definition
===========================  ======  ===============================================================
``isec``                     K² s    Σ ``info["isec"]`` + Σ ``info["penalty"]``: the paper's index, with
                                     the termination penalty (the cost of staying at the safe band's
                                     edge for the rest of the episode) so that running away never pays
``ise``                      K² s    Σ ``info["ise"]``: the solver's ∫ (T − T_ref)² dt, no penalty
``isc``                      K² s    Σ ``info["isc"]``: ρ Σ (u_k − u_{k−1})² dt, no penalty
``iae``                      K s     Σ |e_k| dt, from the samples (rectangle rule, not the solver); an
                                     episode cut short (terminated, or an integrator failure) keeps its
                                     last |e| for the intervals not run
``max_abs_error``            K       max |e_k| over the samples run
``time_in_band``             –       fraction of the N samples with |e_k| ≤ 1 K (the plant's operating
                                     spec); samples after a termination count as outside
``violation``                –       1 if any of the N samples is outside ±1 K (counted as for
                                     ``time_in_band``), else 0: the episode broke the constraint that
                                     ``info["cost"]`` signals; its mean is the episode violation rate
``violation_after_startup``  –       fraction of the samples after the first :data:`STARTUP_WINDOW`
                                     seconds (a start-up transient is over by then) with |e_k| > 1 K,
                                     counted as for ``time_in_band``: the share of time outside ±1 K in
                                     operation, beside ``time_in_band``, which counts the start-up
``settling_time``            s       the time of the last sample outside ±0.5 K (0 if every sample is
                                     inside): from then on the error stays within 0.5 K. An episode that
                                     ends outside the band, terminates or fails never settled and scores the
                                     episode length N dt. With a setpoint step (``startup``) this is the
                                     settling after the last step.
``saturated``                –       fraction of the intervals run with the coolant request saturated
``terminated``               –       1 if the temperature left the safe band, else 0
``failed``                   –       1 if the integrator failed, else 0
===========================  ======  ===============================================================

Aggregation (:func:`summarize`): the mean over episodes with a 95 % percentile-bootstrap interval
(2000 resamples, seeded, so a leaderboard is reproducible), and for cost metrics the ratio of
means to a reference controller run on the same seeds, with a *paired* bootstrap interval: each
resample draws the same episodes for both, so the shared episode-to-episode spread cancels.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from alkyl_gym.config import BAND  # [K] the operating spec: |T − T_ref| within 1 K

if TYPE_CHECKING:
    from alkyl_gym.evaluation import Rollout

SETTLING_BAND = 0.5  # [K] the band of the settling time
#: [s] the start-up window that ``violation_after_startup`` leaves out: a controller started
#: off its setpoint (the start-up family's 5 K, the first estimates of an observer) is inside
#: ±1 K well within it on every family for the tuned observer-PI
STARTUP_WINDOW = 900.0
N_RESAMPLES = 2000
CONFIDENCE = 0.95
BOOTSTRAP_SEED = 0


@dataclass(frozen=True)
class Metric:
    """One per-episode metric: its name, unit, a one-line definition, and whether it is a cost
    that is meaningfully compared as a ratio to the reference (lower is better)."""

    name: str
    unit: str
    description: str
    ratio: bool


METRICS: tuple[Metric, ...] = (
    Metric("isec", "K² s", "ISE + ISC + termination penalty (the paper's index)", True),
    Metric("ise", "K² s", "∫ (T − T_ref)² dt from the solver", True),
    Metric("isc", "K² s", "ρ Σ (Δu)² dt", True),
    Metric("iae", "K s", "Σ |T − T_ref| dt from the 10 s samples", True),
    Metric("max_abs_error", "K", "max |T − T_ref| over the samples", True),
    Metric("time_in_band", "–", "fraction of time with |T − T_ref| ≤ 1 K", False),
    Metric("violation", "–", "fraction of episodes with a sample outside ±1 K", False),
    Metric(
        "violation_after_startup",
        "–",
        f"fraction of time with |T − T_ref| > 1 K after the first {STARTUP_WINDOW:.0f} s",
        False,
    ),
    Metric("settling_time", "s", "time after which |T − T_ref| stays ≤ 0.5 K", True),
    Metric("saturated", "–", "fraction of intervals with a saturated coolant request", False),
    Metric("terminated", "–", "fraction of episodes that left the safe band", False),
    Metric("failed", "–", "fraction of episodes with an integrator failure", False),
)
METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in METRICS)
RATIO_METRICS: tuple[str, ...] = tuple(m.name for m in METRICS if m.ratio)


def episode_metrics(rollout: Rollout) -> dict[str, np.ndarray]:
    """Every metric of :data:`METRICS` for each episode of ``rollout``: arrays (n_episodes,)."""
    tr = rollout.traces
    dt = float(rollout.dt)
    n_ep, n_steps = tr["temperature"].shape
    length = np.asarray(rollout.length, dtype=np.int64)
    if length.shape != (n_ep,) or np.any(length < 1) or np.any(length > n_steps):
        raise ValueError(f"`length` must be (n_episodes,) in 1..{n_steps}, got {length!r}")
    ran = np.arange(n_steps)[None, :] < length[:, None]
    err = np.where(ran, np.abs(tr["temperature"] - tr["setpoint"]), np.nan)
    if np.any(np.isnan(err[ran])):
        raise ValueError("temperature or setpoint is NaN inside an episode")
    rows = np.arange(n_ep)
    last_err = err[rows, length - 1]
    not_run = n_steps - length
    terminated = np.asarray(rollout.terminated, dtype=bool)
    failed = np.asarray(rollout.failed, dtype=bool)

    def total(key: str) -> np.ndarray:
        return np.where(ran, tr[key], 0.0).sum(axis=1)

    # an episode cut short (left the band, or the integrator failed) keeps its last error for
    # the rest of the episode and never settles, so that ending early never scores better
    cut = terminated | failed
    iae = np.nansum(err, axis=1) * dt + np.where(cut, last_err * not_run * dt, 0.0)
    n_in_band = (np.where(ran, err, np.inf) <= BAND).sum(axis=1)
    in_band = n_in_band / n_steps
    # index of the last sample outside the settling band, -1 if none
    outside = np.where(ran, err > SETTLING_BAND, False)
    last_out = np.where(outside.any(axis=1), n_steps - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    settling = (last_out + 1) * dt
    settling = np.where(last_out == -1, 0.0, settling)
    never = cut | (last_err > SETTLING_BAND)
    settling = np.where(never, n_steps * dt, settling)
    saturated = np.where(ran, tr["saturated"], 0.0).sum(axis=1) / length
    # samples t_k = (k + 1) dt from the end of the start-up window on (at least the last one)
    first = min(max(int(np.ceil(STARTUP_WINDOW / dt - 1 - 1e-9)), 0), n_steps - 1)
    inside = np.where(ran, err, np.inf)[:, first:] <= BAND
    after_startup = 1.0 - inside.mean(axis=1)
    return {
        "isec": total("isec") + total("penalty"),
        "ise": total("ise"),
        "isc": total("isc"),
        "iae": iae,
        "max_abs_error": np.nanmax(err, axis=1),
        "time_in_band": in_band,
        "violation": (n_in_band < n_steps).astype(np.float64),
        "violation_after_startup": after_startup,
        "settling_time": settling,
        "saturated": saturated,
        "terminated": terminated.astype(np.float64),
        "failed": failed.astype(np.float64),
    }


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its confidence interval."""

    value: float
    ci_low: float
    ci_high: float


@lru_cache(maxsize=4)
def _resample_indices(n: int, n_resamples: int, seed: int) -> np.ndarray:
    # the same resamples for every metric and policy of a leaderboard: drawn once, read-only
    idx = np.random.default_rng(seed).integers(0, n, size=(n_resamples, n))
    idx.flags.writeable = False
    return idx


def _interval(samples: np.ndarray, confidence: float) -> tuple[float, float]:
    alpha = (1.0 - confidence) / 2.0
    finite = samples[np.isfinite(samples)]
    if finite.size == 0:
        return float("nan"), float("nan")
    lo, hi = np.quantile(finite, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def _check(values: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size == 0:
        raise ValueError(f"`{name}` must hold at least one value, got an empty array")
    return x


def bootstrap_mean(
    values: np.ndarray,
    *,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = BOOTSTRAP_SEED,
) -> Estimate:
    """The mean of ``values`` with a percentile-bootstrap interval (one value: a zero-width one)."""
    x = _check(values, "values")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"`confidence` must be in (0, 1), got {confidence!r}")
    idx = _resample_indices(x.size, n_resamples, seed)
    lo, hi = _interval(x[idx].mean(axis=1), confidence)
    return Estimate(float(x.mean()), lo, hi)


def paired_ratio(
    values: np.ndarray,
    reference: np.ndarray,
    *,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = BOOTSTRAP_SEED,
) -> Estimate:
    """``mean(values) / mean(reference)`` over paired episodes (same seeds, same order), with a
    paired percentile-bootstrap interval. NaN where the reference mean is zero."""
    x = _check(values, "values")
    r = _check(reference, "reference")
    if x.shape != r.shape:
        raise ValueError(
            f"`values` and `reference` must pair up, got {x.size} and {r.size} episodes"
        )
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"`confidence` must be in (0, 1), got {confidence!r}")
    ref_mean = r.mean()
    if ref_mean == 0.0:
        return Estimate(float("nan"), float("nan"), float("nan"))
    idx = _resample_indices(x.size, n_resamples, seed)
    den = r[idx].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(den != 0.0, x[idx].mean(axis=1) / den, np.nan)
    lo, hi = _interval(ratios, confidence)
    return Estimate(float(x.mean() / ref_mean), lo, hi)


def summarize(
    per_episode: Mapping[str, np.ndarray],
    reference: Mapping[str, np.ndarray] | None = None,
    *,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = BOOTSTRAP_SEED,
) -> dict[str, float]:
    """One flat row of aggregates: ``{m}_mean``, ``{m}_ci_low``, ``{m}_ci_high`` for every metric
    and, with a ``reference`` on the same seeds, ``{m}_ratio``, ``{m}_ratio_ci_low`` and
    ``{m}_ratio_ci_high`` for the cost metrics (:data:`RATIO_METRICS`)."""
    kw: dict[str, Any] = dict(n_resamples=n_resamples, confidence=confidence, seed=seed)
    row: dict[str, float] = {}
    for name in METRIC_NAMES:
        est = bootstrap_mean(per_episode[name], **kw)
        row[f"{name}_mean"], row[f"{name}_ci_low"], row[f"{name}_ci_high"] = (
            est.value,
            est.ci_low,
            est.ci_high,
        )
    if reference is not None:
        for name in RATIO_METRICS:
            est = paired_ratio(per_episode[name], reference[name], **kw)
            row[f"{name}_ratio"], row[f"{name}_ratio_ci_low"], row[f"{name}_ratio_ci_high"] = (
                est.value,
                est.ci_low,
                est.ci_high,
            )
    return row


def summary_columns(with_ratio: bool = True) -> list[str]:
    """The column names :func:`summarize` writes, in order."""
    cols = [f"{m}_{s}" for m in METRIC_NAMES for s in ("mean", "ci_low", "ci_high")]
    if with_ratio:
        cols += [
            f"{m}_{s}" for m in RATIO_METRICS for s in ("ratio", "ratio_ci_low", "ratio_ci_high")
        ]
    return cols
