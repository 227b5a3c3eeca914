"""Metrics on hand-computable traces, and the bootstrap aggregation."""

from __future__ import annotations

import numpy as np
import pytest

from alkyl_gym.evaluation import RECORDED, Rollout
from alkyl_gym.metrics import (
    METRIC_NAMES,
    RATIO_METRICS,
    bootstrap_mean,
    episode_metrics,
    paired_ratio,
    summarize,
    summary_columns,
)

DT = 10.0


def make_rollout(errors, *, length=None, terminated=None, failed=None, **traces) -> Rollout:
    """A rollout whose temperature is 283 K + ``errors`` (rows: episodes); other traces given or 0."""
    errors = np.atleast_2d(np.asarray(errors, dtype=float))
    n, steps = errors.shape
    length = np.full(n, steps) if length is None else np.asarray(length)
    tr = {k: np.zeros((n, steps)) for k in RECORDED}
    tr["setpoint"][:] = 283.0
    tr["temperature"] = 283.0 + errors
    for k, v in traces.items():
        tr[k] = np.atleast_2d(np.asarray(v, dtype=float)).copy()
    for i, m in enumerate(length):  # what rollout leaves after an episode ended
        for k in tr:
            tr[k][i, m:] = np.nan
    return Rollout(
        seeds=list(range(n)),
        dt=DT,
        traces=tr,
        length=length,
        terminated=np.zeros(n, bool) if terminated is None else np.asarray(terminated),
        failed=np.zeros(n, bool) if failed is None else np.asarray(failed),
        failure=[""] * n,
        initial_temperature=np.full(n, 283.0),
        initial_coolant=np.full(n, 273.7),
        scenario="nominal/test",
        scenario_values=[{}] * n,
    )


def test_hand_computed_episode():
    errors = [2.0, -1.0, 0.6, 0.2, -0.3]
    r = make_rollout(
        errors,
        ise=[[4.0, 1.0, 0.5, 0.1, 0.1]],
        isc=[[1.0, 0.0, 0.0, 0.5, 0.0]],
        isec=[[5.0, 1.0, 0.5, 0.6, 0.1]],
        saturated=[[1, 1, 0, 0, 0]],
    )
    m = episode_metrics(r)
    assert set(m) == set(METRIC_NAMES)
    assert m["isec"][0] == pytest.approx(7.2)
    assert m["ise"][0] == pytest.approx(5.7)
    assert m["isc"][0] == pytest.approx(1.5)
    assert m["iae"][0] == pytest.approx((2 + 1 + 0.6 + 0.2 + 0.3) * DT)
    assert m["max_abs_error"][0] == pytest.approx(2.0)
    assert m["time_in_band"][0] == pytest.approx(4 / 5)  # |−1| counts as inside ±1 K
    # last sample outside ±0.5 K is the third (t = 30 s)
    assert m["settling_time"][0] == pytest.approx(3 * DT)
    assert m["saturated"][0] == pytest.approx(2 / 5)
    assert m["terminated"][0] == 0.0 and m["failed"][0] == 0.0


def test_settling_edge_cases():
    m = episode_metrics(make_rollout([[0.1, 0.2, 0.0, -0.4], [0.1, 0.1, 0.1, 0.9]]))
    assert m["settling_time"][0] == 0.0  # inside all along
    assert m["settling_time"][1] == 4 * DT  # ends outside: never settled, the episode length


def test_termination_penalty_counts_and_rest_is_outside():
    # terminated after 2 of 4 intervals: the penalty is in ISEC, not in ISE
    r = make_rollout(
        [[0.5, 25.0, 0.0, 0.0]],
        length=[2],
        terminated=[True],
        ise=[[0.25, 300.0, 0, 0]],
        isec=[[0.25, 300.0, 0, 0]],
        penalty=[[0.0, 1000.0, 0, 0]],
    )
    m = episode_metrics(r)
    assert m["isec"][0] == pytest.approx(1300.25)
    assert m["ise"][0] == pytest.approx(300.25)
    assert m["terminated"][0] == 1.0
    assert m["time_in_band"][0] == pytest.approx(1 / 4)
    assert m["settling_time"][0] == 4 * DT
    # two intervals run plus the last error held for the two not run
    assert m["iae"][0] == pytest.approx((0.5 + 25.0 + 2 * 25.0) * DT)
    assert m["max_abs_error"][0] == pytest.approx(25.0)


def test_bootstrap_mean_interval():
    x = np.arange(20.0)
    est = bootstrap_mean(x)
    assert est.value == pytest.approx(9.5)
    assert est.ci_low < 9.5 < est.ci_high
    # the standard error of the mean is about 1.3: the 95 % interval spans about ±2.5
    assert 3.5 < est.ci_high - est.ci_low < 6.5
    assert bootstrap_mean(x) == est  # seeded
    one = bootstrap_mean([3.0])
    assert (one.value, one.ci_low, one.ci_high) == (3.0, 3.0, 3.0)
    with pytest.raises(ValueError, match="at least one"):
        bootstrap_mean([])


def test_paired_ratio_cancels_shared_spread():
    rng = np.random.default_rng(1)
    ref = rng.lognormal(3.0, 1.0, 40)  # episodes of very different difficulty
    est = paired_ratio(0.5 * ref, ref)
    # exactly half on every episode: every paired resample gives 0.5
    assert est.value == pytest.approx(0.5)
    assert est.ci_low == pytest.approx(0.5) and est.ci_high == pytest.approx(0.5)
    noisy = paired_ratio(0.5 * ref * rng.uniform(0.9, 1.1, 40), ref)
    assert noisy.ci_low < noisy.value < noisy.ci_high
    assert 0.4 < noisy.ci_low and noisy.ci_high < 0.6
    nan = paired_ratio([1.0, 2.0], [0.0, 0.0])
    assert np.isnan(nan.value)
    with pytest.raises(ValueError, match="pair up"):
        paired_ratio([1.0, 2.0], [1.0])


def test_summarize_columns():
    m = episode_metrics(make_rollout([[2.0, 0.0], [1.0, 0.0]], isec=[[4.0, 0.0], [1.0, 0.0]]))
    row = summarize(m, m)
    assert list(row) == summary_columns()
    assert row["isec_mean"] == pytest.approx(2.5)
    assert row["isec_ratio"] == pytest.approx(1.0)
    no_ref = summarize(m)
    assert list(no_ref) == summary_columns(with_ratio=False)
    assert not any(k.endswith("_ratio") for k in no_ref)
    assert set(RATIO_METRICS) < set(METRIC_NAMES)


def test_integrator_failure_never_scores_better_than_running_on():
    # failed after 2 of 4 intervals with a small error: held for the rest, never settled
    r = make_rollout([[0.2, 0.2, 0.0, 0.0]], length=[2], failed=[True])
    m = episode_metrics(r)
    assert m["failed"][0] == 1.0 and m["terminated"][0] == 0.0
    assert m["iae"][0] == pytest.approx(4 * 0.2 * DT)
    assert m["settling_time"][0] == 4 * DT
    assert m["time_in_band"][0] == pytest.approx(2 / 4)
