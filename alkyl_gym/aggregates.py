"""Scores across scenario families: the normalised score and its aggregates, as RL reports them.

The **normalised score** of an episode places a controller's ISEC ``J`` between the tuned
observer-PI's ``J_pi`` (score 0) and the bound's ``J_b`` (score 1, the least ISEC) on the same
episode: ``(J_pi − J) / (J_pi − J_b)``, the share of that episode's headroom the controller
closes. It reads the same on every family, whatever its ISEC scale, so the families can be
pooled.

The aggregates follow Agarwal et al., "Deep Reinforcement Learning at the Edge of the
Statistical Precipice" (NeurIPS 2021), and their library ``rliable`` (its ``metrics`` and
``library`` modules), with a family in the place of a task and an episode in the place of a run:

- :func:`iqm`: the interquartile mean of all the scores pooled (25 % trimmed each side);
- :func:`mean_score`: the mean over families of each family's mean score;
- :func:`optimality_gap`: ``1 − mean(min(score, 1))`` (how far below the bound, on average);
- :func:`probability_of_improvement`: ``P(X > Y)`` on a family (Mann-Whitney's U over the
  pairs of one episode of X and one of Y, ties counted half), averaged over families;
- :func:`stratified_bootstrap`: percentile intervals from resampling the episodes within each
  family (a family never lends episodes to another), for ``P(X > Y)`` X's and Y's episodes
  independently, as ``rliable``'s ``StratifiedBootstrap`` and
  ``StratifiedIndependentBootstrap`` do;
- :func:`performance_profile`: the share of scores above each threshold τ.

Per episode, the score's denominator is that episode's headroom, which can be tiny (an episode
the observer-PI already runs within a hair of the bound): one such episode scored −5,000 and
decided a mean over 600. The **family score** (:func:`family_score`) normalises as D4RL and
NeoRL do, per task: ``(mean J_pi − mean J) / (mean J_pi − mean J_b)`` from the family's means
on the bound's seeds, so an episode weighs by its headroom and none can decide it alone. The
mean and the optimality gap across families are taken over family scores
(:func:`family_bootstrap`); the IQM and ``P(X > Y)``, robust to a few extreme episodes, over
the episode scores.

A few lines of NumPy give the same numbers as ``rliable`` 1.2.0 without its dependencies
(``arch``, ``statsmodels``, ``seaborn``, ``pandas``): the point estimates to 1e-12
(``tests/test_aggregates.py``), the 95 % intervals to their Monte Carlo error (on a 50 × 3
and a 40 × 3 table, 4,000 resamples: IQM [0.4346, 0.5764] against rliable's [0.4331, 0.5769],
mean [0.4328, 0.5696] against [0.4326, 0.5691], optimality gap [0.4652, 0.5853] against
[0.4636, 0.5869]; P(X > Y), 1,000 resamples, [0.559, 0.694] against [0.564, 0.691]). The
resamples come from a seeded ``numpy.random.Generator``, so a rerun gives the same bytes;
``rliable`` draws from NumPy's global generator.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy.stats import trim_mean

from alkyl_gym.metrics import BOOTSTRAP_SEED, CONFIDENCE, N_RESAMPLES, Estimate

#: Scores per family: one 1-D array of episode scores for each family (lengths may differ).
Scores = Sequence[np.ndarray]


def normalized_score(isec: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``(high − isec) / (high − low)`` per episode: 0 at ``high`` (the observer-PI's ISEC),
    1 at ``low`` (the bound's), above 1 never for a true bound, below 0 for a controller worse
    than the observer-PI.

    Raises:
        ValueError: arrays that do not pair up, or an episode whose headroom ``high − low`` is
            not positive (the bound must lie below the observer-PI to normalise by it).
    """
    x, lo, hi = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (isec, low, high))
    if not x.shape == lo.shape == hi.shape:
        raise ValueError(
            f"scores must pair up episode by episode, got {x.size}, {lo.size}, {hi.size}"
        )
    head = hi - lo
    bad = np.flatnonzero(~(head > 0))
    if bad.size:
        raise ValueError(
            f"episode(s) {bad.tolist()} have no headroom (observer-PI − bound = "
            f"{head[bad].tolist()}): the normalised score is undefined there"
        )
    return (hi - x) / head


#: One family's paired ISEC on the bound's seeds: (the controller's, the bound's, the ratio
#: base's), each (n_episodes,).
Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


def family_score(isec: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
    """``(mean(high) − mean(isec)) / (mean(high) − mean(low))``: 0 at the ratio base's mean
    ISEC ``high``, 1 at the bound's ``low``, from the family's means (the share of the family's
    total headroom closed).

    Raises:
        ValueError: arrays that do not pair up, or an episode without headroom (as
            :func:`normalized_score`).
    """
    normalized_score(isec, low, high)  # the same checks
    x, lo, hi = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (isec, low, high))
    return float((hi.mean() - x.mean()) / (hi.mean() - lo.mean()))


def family_mean(scores: Sequence[float]) -> float:
    """The mean over families of the family scores."""
    return float(np.mean(scores))


def family_optimality_gap(scores: Sequence[float], gamma: float = 1.0) -> float:
    """``gamma − mean(min(family score, gamma))`` over the families."""
    return float(gamma - np.mean(np.minimum(np.asarray(scores, dtype=np.float64), gamma)))


def family_bootstrap(
    statistic: Callable[[Sequence[float]], float],
    families: Sequence[Triple],
    *,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = BOOTSTRAP_SEED,
) -> Estimate:
    """``statistic`` of the :func:`family_score` of each family, with a percentile interval
    over resamples of the episodes within each family (the three ISECs of an episode drawn
    together, as the paired ratios are)."""
    if not families:
        raise ValueError("need at least one family")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"`confidence` must be in (0, 1), got {confidence!r}")
    fam = [tuple(np.asarray(a, dtype=np.float64).reshape(-1) for a in t) for t in families]
    value = statistic([family_score(*t) for t in fam])
    rng = np.random.default_rng(seed)
    per_family = []
    for x, lo, hi in fam:
        idx = rng.integers(0, x.size, size=(n_resamples, x.size))
        hm = hi[idx].mean(axis=1)
        per_family.append((hm - x[idx].mean(axis=1)) / (hm - lo[idx].mean(axis=1)))
    table = np.stack(per_family, axis=1)  # (n_resamples, families)
    stats = np.array([statistic(row) for row in table])
    lo_q, hi_q = np.quantile(stats, [(1 - confidence) / 2, (1 + confidence) / 2])
    return Estimate(float(value), float(lo_q), float(hi_q))


def _families(scores: Scores) -> list[np.ndarray]:
    out = [np.asarray(s, dtype=np.float64).reshape(-1) for s in scores]
    if not out or any(s.size == 0 for s in out):
        raise ValueError("need at least one family, each with at least one score")
    if any(not np.all(np.isfinite(s)) for s in out):
        raise ValueError("scores must be finite")
    return out


def iqm(scores: Scores) -> float:
    """The interquartile mean of every score pooled (``rliable.metrics.aggregate_iqm``)."""
    return float(trim_mean(np.concatenate(_families(scores)), proportiontocut=0.25))


def mean_score(scores: Scores) -> float:
    """The mean over families of the family means (``rliable.metrics.aggregate_mean``)."""
    return float(np.mean([s.mean() for s in _families(scores)]))


def optimality_gap(scores: Scores, gamma: float = 1.0) -> float:
    """``gamma − mean(min(score, gamma))``, families weighted equally
    (``rliable.metrics.aggregate_optimality_gap``, which pools a rectangular table)."""
    return float(gamma - np.mean([np.minimum(s, gamma).mean() for s in _families(scores)]))


def _pairs(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``C[i, j]`` = 1 where ``x_i > y_j``, 0.5 where equal, 0 below."""
    return (x[:, None] > y[None, :]) + 0.5 * (x[:, None] == y[None, :])


def probability_of_improvement(x: Scores, y: Scores) -> float:
    """``P(X > Y)`` averaged over families: per family the share of (episode of X, episode of
    Y) pairs where X scores higher, ties counted half (Mann-Whitney's U / (n_x n_y);
    ``rliable.metrics.probability_of_improvement``)."""
    fx, fy = _families(x), _families(y)
    if len(fx) != len(fy):
        raise ValueError(f"X and Y must cover the same families, got {len(fx)} and {len(fy)}")
    return float(np.mean([_pairs(a, b).mean() for a, b in zip(fx, fy, strict=True)]))


def _draw(rng: np.random.Generator, n: int, n_resamples: int) -> np.ndarray:
    """Resample counts (n_resamples, n): how often each episode is drawn in each resample."""
    idx = rng.integers(0, n, size=(n_resamples, n))
    counts = np.zeros((n_resamples, n))
    np.add.at(counts, (np.arange(n_resamples)[:, None], idx), 1.0)
    return counts


def stratified_bootstrap(
    statistic: Callable[[list[np.ndarray]], float],
    scores: Scores,
    *,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = BOOTSTRAP_SEED,
) -> Estimate:
    """``statistic(scores)`` with a percentile interval over resamples of the episodes within
    each family (``rliable.library.StratifiedBootstrap``, runs resampled, tasks kept)."""
    fam = _families(scores)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"`confidence` must be in (0, 1), got {confidence!r}")
    rng = np.random.default_rng(seed)
    idx = [rng.integers(0, s.size, size=(n_resamples, s.size)) for s in fam]
    stats = np.array([statistic([s[i[b]] for s, i in zip(fam, idx)]) for b in range(n_resamples)])
    lo, hi = np.quantile(stats, [(1 - confidence) / 2, (1 + confidence) / 2])
    return Estimate(float(statistic(fam)), float(lo), float(hi))


def probability_of_improvement_ci(
    x: Scores,
    y: Scores,
    *,
    n_resamples: int = N_RESAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = BOOTSTRAP_SEED,
) -> Estimate:
    """:func:`probability_of_improvement` with a percentile interval, X's and Y's episodes
    resampled independently within each family (``rliable.library``'s
    ``StratifiedIndependentBootstrap``). A resample's U is ``cx · C · cy``, with ``C`` the
    pair table and ``cx``, ``cy`` how often each episode was drawn: no pair table per resample."""
    fx, fy = _families(x), _families(y)
    value = probability_of_improvement(fx, fy)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"`confidence` must be in (0, 1), got {confidence!r}")
    rng = np.random.default_rng(seed)
    per_family = []
    for a, b in zip(fx, fy, strict=True):
        cx, cy = _draw(rng, a.size, n_resamples), _draw(rng, b.size, n_resamples)
        u = np.einsum("ri,ij,rj->r", cx, _pairs(a, b), cy) / (a.size * b.size)
        per_family.append(u)
    stats = np.mean(per_family, axis=0)
    lo, hi = np.quantile(stats, [(1 - confidence) / 2, (1 + confidence) / 2])
    return Estimate(value, float(lo), float(hi))


def performance_profile(scores: Scores, thresholds: np.ndarray) -> np.ndarray:
    """The share of scores above each threshold τ (families weighted equally;
    ``rliable.library.create_performance_profile``'s run-score distribution)."""
    fam = _families(scores)
    tau = np.asarray(thresholds, dtype=np.float64).reshape(-1)
    return np.mean([(s[None, :] > tau[:, None]).mean(axis=1) for s in fam], axis=0)
