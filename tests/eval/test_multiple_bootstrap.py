"""Holm and Benjamini-Hochberg (hand-computed, SciPy), stratified bootstrap (SciPy for one task, determinism)."""

import numpy as np
import pytest
from lerobot_embodied_eval import benjamini_hochberg, holm, stratified_bootstrap_ci
from scipy import stats

P = [0.01, 0.04, 0.03, 0.005]


def test_holm_hand_computed():
    adj, rej = holm(P, alpha=0.05)
    # sorted .005,.01,.03,.04 times 4,3,2,1 = .02,.03,.06,.04 -> running max .02,.03,.06,.06
    assert adj == pytest.approx([0.03, 0.06, 0.06, 0.02], abs=1e-12)
    assert rej.tolist() == [True, False, False, True]


def test_bh_hand_computed_and_scipy():
    adj, rej = benjamini_hochberg(P, alpha=0.05)
    assert adj == pytest.approx([0.02, 0.04, 0.04, 0.02], abs=1e-12)
    assert rej.all()
    ps = np.random.default_rng(0).random(30) ** 3
    adj, _ = benjamini_hochberg(ps)
    assert adj == pytest.approx(stats.false_discovery_control(ps, method="bh"), abs=1e-9)


def test_multiple_bad_input():
    with pytest.raises(ValueError, match=r"1\.5"):
        holm([0.1, 1.5])
    with pytest.raises(ValueError, match="non-empty"):
        benjamini_hochberg([])


@pytest.mark.parametrize(("method", "scipy_method"), [("percentile", "percentile"), ("bca", "BCa")])
def test_one_task_bootstrap_matches_scipy(method, scipy_method):
    x = np.random.default_rng(1).normal(size=40) ** 2
    ours = stratified_bootstrap_ci(x, statistic="mean", method=method, n_resamples=5000, seed=0)
    ref = stats.bootstrap((x,), np.mean, method=scipy_method, n_resamples=5000, rng=np.random.default_rng(0))
    assert (ours.low, ours.high) == pytest.approx(
        (ref.confidence_interval.low, ref.confidence_interval.high), abs=1e-9
    )


def test_aggregates_hand_computed():
    scores = np.array([[0.0, 1.0], [1.0, 3.0], [2.0, 5.0], [3.0, 7.0]])  # 4 runs x 2 tasks
    est = {
        s: stratified_bootstrap_ci(scores, statistic=s, n_resamples=10, seed=0).estimate
        for s in ("mean", "median", "iqm")
    }
    assert est["mean"] == pytest.approx(2.75)  # task means 1.5 and 4.0
    assert est["median"] == pytest.approx(2.75)
    assert est["iqm"] == pytest.approx(np.mean([1.0, 2.0, 3.0, 3.0]))  # middle 4 of 0,1,1,2,3,3,5,7


def test_stratified_bootstrap_determinism_and_strata():
    scores = np.random.default_rng(2).normal(size=(10, 5))
    a = stratified_bootstrap_ci(scores, statistic="iqm", method="bca", seed=7, n_resamples=500)
    b = stratified_bootstrap_ci(
        scores, statistic="iqm", method="bca", rng=np.random.default_rng(7), n_resamples=500
    )
    c = stratified_bootstrap_ci(scores, statistic="iqm", method="bca", seed=8, n_resamples=500)
    assert a == b and a != c
    assert a.low < a.estimate < a.high
    # A task whose runs are all equal contributes no resampling noise (resampling is within each task).
    const = np.tile(np.arange(5.0), (10, 1))
    ci = stratified_bootstrap_ci(const, statistic="mean", seed=0, n_resamples=200)
    assert ci.low == ci.high == pytest.approx(2.0)


def test_bootstrap_bad_input():
    with pytest.raises(ValueError, match="shape"):
        stratified_bootstrap_ci([1.0])
    with pytest.raises(ValueError, match="trimmed"):
        stratified_bootstrap_ci([1.0, 2.0], statistic="trimmed")
    with pytest.raises(ValueError, match="NaN"):
        stratified_bootstrap_ci([1.0, np.nan])
