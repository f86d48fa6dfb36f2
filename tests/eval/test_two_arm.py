"""Two-arm tests: published Newcombe values, SciPy overlaps to 1e-9, hand-computed McNemar and paired CI."""

import math

import numpy as np
import pytest
from lerobot_embodied_eval import (
    PairedCounts,
    barnard_test,
    boschloo_test,
    compare_independent,
    compare_paired,
    fisher_test,
    mcnemar_exact,
    newcombe_difference,
    paired_difference_ci,
    z_test,
)
from lerobot_embodied_eval.intervals import wilson_bounds
from scipy import stats


@pytest.mark.parametrize(
    ("counts", "expected"),
    [
        # Newcombe (1998), Table II, method 10: 56/70 - 48/80 and 9/10 - 3/10.
        ((56, 70, 48, 80), (0.0524, 0.3339)),
        ((9, 10, 3, 10), (0.1705, 0.8090)),
    ],
)
def test_newcombe_published_values(counts, expected):
    ci = newcombe_difference(*counts)
    assert (ci.low, ci.high) == pytest.approx(expected, abs=5e-5)


def test_newcombe_hand_computed_square_and_add():
    la, ua = wilson_bounds(42, 50)
    lb, ub = wilson_bounds(36, 50)
    ci = newcombe_difference(42, 50, 36, 50)
    assert ci.estimate == pytest.approx(0.12, abs=1e-12)
    assert ci.low == pytest.approx(0.12 - math.hypot(0.84 - la, ub - 0.72), abs=1e-12)
    assert ci.high == pytest.approx(0.12 + math.hypot(ua - 0.84, 0.72 - lb), abs=1e-12)


@pytest.mark.parametrize("counts", [(42, 50, 36, 50), (5, 12, 11, 13), (0, 20, 3, 20)])
def test_z_test_is_uncorrected_chi_square(counts):
    ka, na, kb, nb = counts
    res = z_test(*counts)
    chi2, p, _, _ = stats.chi2_contingency([[ka, na - ka], [kb, nb - kb]], correction=False)
    assert res.pvalue == pytest.approx(p, abs=1e-9)
    assert res.statistic**2 == pytest.approx(chi2, abs=1e-9)
    assert z_test(*counts, alternative="greater").pvalue == pytest.approx(
        stats.norm.sf(res.statistic), abs=1e-12
    )


def test_z_test_degenerate_pooled_rate():
    assert z_test(10, 10, 5, 5).pvalue == 1.0


def test_fisher_tea_tasting():
    # Fisher's lady tasting tea: 3 of 4 vs 1 of 4; two-sided p = 34/70, one-sided 17/70.
    assert fisher_test(3, 4, 1, 4).pvalue == pytest.approx(34 / 70, abs=1e-12)
    assert fisher_test(3, 4, 1, 4, alternative="greater").pvalue == pytest.approx(17 / 70, abs=1e-12)


def test_barnard_and_boschloo_match_scipy_and_docs():
    # SciPy documentation examples (columns are the two samples).
    bar = barnard_test(7, 15, 12, 15, alternative="less")
    assert bar.pvalue == pytest.approx(
        stats.barnard_exact([[7, 12], [8, 3]], alternative="less").pvalue, abs=1e-9
    )
    assert bar.pvalue == pytest.approx(0.03407, abs=5e-5)
    bos = boschloo_test(74, 117, 31, 63, alternative="greater")
    ref = stats.boschloo_exact([[74, 31], [43, 32]], alternative="greater")
    assert bos.pvalue == pytest.approx(ref.pvalue, abs=1e-9)
    assert bos.pvalue == pytest.approx(0.0355, abs=5e-4)


def test_mcnemar_exact_hand_computed():
    # 1 vs 7 discordant: p = 2 * P(X <= 1 | 8, 1/2) = 2 * 9 / 256.
    res = mcnemar_exact(PairedCounts(both=1, a_only=1, b_only=7, neither=12))
    assert res.pvalue == pytest.approx(18 / 256, abs=1e-12)
    assert mcnemar_exact(PairedCounts(5, 0, 0, 5)).pvalue == 1.0
    greater = mcnemar_exact(PairedCounts(0, 7, 1, 0), alternative="greater")
    assert greater.pvalue == pytest.approx(9 / 256, abs=1e-12)


def test_paired_difference_hand_computed():
    # Bentur et al. airway data used by Newcombe-type comparisons: a=1, b=1, c=7, d=12, N=21.
    t = PairedCounts(both=1, a_only=1, b_only=7, neither=12)
    ci = paired_difference_ci(t)
    p_a, p_b, n = 2 / 21, 8 / 21, 21
    la, ua = wilson_bounds(2, 21)
    lb, ub = wilson_bounds(8, 21)
    ad_bc = 1 * 12 - 1 * 7  # 5 > 0 -> continuity-corrected max(5 - 10.5, 0) = 0
    assert ad_bc - n / 2 < 0
    phi = 0.0
    low = (p_a - p_b) - math.sqrt((p_a - la) ** 2 - 2 * phi * (p_a - la) * (ub - p_b) + (ub - p_b) ** 2)
    high = (p_a - p_b) + math.sqrt((ua - p_a) ** 2 - 2 * phi * (ua - p_a) * (p_b - lb) + (p_b - lb) ** 2)
    assert (ci.low, ci.high) == pytest.approx((low, high), abs=1e-12)
    assert (ci.low, ci.high) == pytest.approx((-0.5069, -0.0256), abs=1e-4)


def test_paired_positive_correlation_narrows_interval():
    # Strong agreement between arms (large phi) gives a narrower interval than ignoring the pairing.
    t = PairedCounts(both=40, a_only=6, b_only=1, neither=13)
    paired = paired_difference_ci(t)
    indep = newcombe_difference(46, 60, 41, 60)
    assert paired.estimate == pytest.approx(indep.estimate)
    assert paired.high - paired.low < indep.high - indep.low


def test_paired_counts_from_outcomes_and_validation():
    a = [1, 1, 0, 0, 1]
    b = [1, 0, 1, 0, 1]
    t = PairedCounts.from_outcomes(a, b)
    assert (t.both, t.a_only, t.b_only, t.neither, t.n, t.discordant) == (2, 1, 1, 1, 5, 2)
    with pytest.raises(ValueError, match="equal lengths"):
        PairedCounts.from_outcomes([1, 0], [1])
    with pytest.raises(ValueError, match="0/1"):
        PairedCounts.from_outcomes([1, 2], [1, 0])
    with pytest.raises(ValueError, match="-1"):
        PairedCounts(-1, 0, 0, 1)
    with pytest.raises(ValueError, match="at least one pair"):
        PairedCounts(0, 0, 0, 0)


def test_compare_json_keys():
    out = compare_independent(42, 50, 36, 50).to_dict()
    for key in (
        "p_z",
        "p_fisher",
        "p_barnard",
        "p_boschloo",
        "difference",
        "difference_low",
        "difference_high",
    ):
        assert key in out
    assert out["difference"] == pytest.approx(0.12)
    rng = np.random.default_rng(0)
    a = rng.random(40) < 0.8
    b = rng.random(40) < 0.6
    paired = compare_paired(PairedCounts.from_outcomes(a, b)).to_dict()
    assert "p_mcnemar" in paired and paired["design"] == "paired"


def test_two_arm_bad_input():
    with pytest.raises(ValueError, match="a_successes"):
        newcombe_difference(51, 50, 1, 50)
    with pytest.raises(ValueError, match="b_trials"):
        fisher_test(1, 50, 0, 0)
