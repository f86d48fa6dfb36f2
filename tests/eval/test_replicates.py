"""Statistics over training seeds and equivalence (issue 33): hand-computed t intervals, the bootstrap's two levels,
TOST decisions, Holm on a study's family."""

import numpy as np
import pytest
from lerobot_embodied_eval import (
    PairedCounts,
    hierarchical_bootstrap,
    holm,
    paired_t,
    stratified_bootstrap_ci,
    t_interval,
    tost_paired_counts,
    tost_t,
)


def test_t_interval_hand_computed():
    # mean 0.4, sd 0.2, se 0.2 / sqrt(3); t_{0.975, 2} = 4.302653 -> half-width 0.496828
    ci = t_interval([0.2, 0.4, 0.6])
    assert ci.estimate == pytest.approx(0.4)
    assert (ci.low, ci.high) == pytest.approx((0.4 - 0.496828, 0.4 + 0.496828), abs=1e-6)
    assert ci.n == 3 and ci.method == "t"


def test_t_is_wider_than_the_percentile_bootstrap_of_five_means():
    # The point: a percentile bootstrap of 5 means is narrower than the t interval of the same 5 values.
    rates = [0.34, 0.44, 0.52, 0.60, 0.56]
    t = t_interval(rates)
    boot = stratified_bootstrap_ci(rates, statistic="mean", n_resamples=4000, seed=0)
    assert t.high - t.low > boot.high - boot.low


def test_paired_t_matches_a_hand_computed_p():
    a, b = [0.5, 0.6, 0.7, 0.4], [0.4, 0.4, 0.5, 0.4]
    # d = [0.1, 0.2, 0.2, 0.0]: mean 0.125, sd 0.095743, t = 0.125 / (0.095743 / 2) = 2.611165, df 3 -> p 0.079605
    res = paired_t(a, b)
    assert res.estimate == pytest.approx(0.125)
    assert res.pvalue == pytest.approx(0.079605, abs=2e-6)
    assert res.low < 0 < res.high
    same = paired_t([0.5, 0.5], [0.3, 0.3])
    assert (same.low, same.high, same.pvalue) == (pytest.approx(0.2), pytest.approx(0.2), 0.0)


def test_hierarchical_bootstrap_sees_episode_noise_a_seed_bootstrap_cannot():
    # Every seed scores 5/10: resampling seeds alone gives a zero-width band; episodes within seeds do not.
    outcomes = [np.array([1] * 5 + [0] * 5) for _ in range(5)]
    seeds_only = stratified_bootstrap_ci([o.mean() for o in outcomes], statistic="mean", seed=0)
    assert seeds_only.high - seeds_only.low == pytest.approx(0.0)
    h = hierarchical_bootstrap(outcomes, n_resamples=2000, seed=0)
    assert h.low < 0.5 < h.high and h.high - h.low > 0.15
    assert hierarchical_bootstrap(outcomes, n_resamples=2000, seed=0) == h  # seeded: reproducible
    with pytest.raises(ValueError, match=">= 2 seeds"):
        hierarchical_bootstrap([np.ones(3)])


def test_tost_over_seeds():
    close = [0.01, -0.02, 0.0, 0.02, -0.01]
    eq = tost_t(close, margin=0.1)
    assert eq.equivalent and eq.pvalue < 0.05 and -0.1 < eq.low < eq.high < 0.1
    spread = [0.2, -0.2, 0.1, -0.1, 0.0]
    ne = tost_t(spread, margin=0.1)
    assert not ne.equivalent and ne.pvalue > 0.05
    with pytest.raises(ValueError, match="margin"):
        tost_t(close, margin=0.0)


def test_tost_paired_counts_is_not_shown_for_the_demos_unresolved_comparison():
    # The demo's case: 80 pairs, 16 vs 24 discordant: no rejection and no equivalence within 0.10 either.
    unresolved = PairedCounts(both=40, a_only=8, b_only=16, neither=16)
    res = tost_paired_counts(unresolved, margin=0.10)
    assert not res.equivalent and res.low < -0.10
    # 400 pairs with 3 vs 3 discordant: the 90% interval lies within +-0.05.
    tight = PairedCounts(both=200, a_only=3, b_only=3, neither=194)
    res = tost_paired_counts(tight, margin=0.05)
    assert res.equivalent and -0.05 < res.low < 0 < res.high < 0.05


def test_holm_on_a_family_of_budgets_hand_computed():
    # Ten budgets: the smallest raw p 0.047 is not significant after Holm (0.047 x 10 > 1 -> 0.47).
    p = [0.047, 0.2, 0.5, 0.8, 0.9, 0.3, 0.6, 0.7, 0.95, 0.4]
    adj, rej = holm(p)
    assert adj[0] == pytest.approx(0.47) and not rej.any()
    # p_(1) = 0.001 x 3 = 0.003, p_(2) = 0.02 x 2 = 0.04, p_(3) = max(0.04, 0.03) = 0.04
    adj, rej = holm([0.02, 0.001, 0.03])
    assert adj.tolist() == pytest.approx([0.04, 0.003, 0.04]) and rej.all()
