"""Known-answer tests for one-rate intervals (closed forms, hand-computed, and SciPy to 1e-9)."""

import math
import warnings

import pytest
from lerobot_embodied_eval import METHODS, UnreliableIntervalWarning, proportion_ci
from scipy import stats

Z95 = 1.959963984540054


def wilson_by_hand(k, n, z=Z95):
    center = (k + z * z / 2) / (n + z * z)
    half = z / (n + z * z) * math.sqrt(k * (n - k) / n + z * z / 4)
    return center - half, center + half


@pytest.mark.parametrize(("k", "n"), [(0, 10), (1, 10), (42, 50), (50, 50), (7, 13), (300, 1000)])
def test_wilson_matches_formula_and_scipy(k, n):
    ci = proportion_ci(k, n, method="wilson")
    lo, hi = wilson_by_hand(k, n)
    assert ci.low == pytest.approx(max(lo, 0.0), abs=1e-9)
    assert ci.high == pytest.approx(min(hi, 1.0), abs=1e-9)
    ref = stats.binomtest(k, n).proportion_ci(method="wilson")
    assert (ci.low, ci.high) == pytest.approx((ref.low, ref.high), abs=1e-9)
    assert ci.estimate == k / n


def test_closed_forms_at_zero_and_all():
    n, alpha = 10, 0.05
    # Clopper-Pearson: upper bound at k=0 is 1 - (alpha/2)^(1/n); lower bound at k=n is (alpha/2)^(1/n).
    assert proportion_ci(0, n, method="clopper_pearson").high == pytest.approx(1 - 0.025 ** (1 / n), abs=1e-9)
    assert proportion_ci(n, n, method="exact").low == pytest.approx(0.025 ** (1 / n), abs=1e-9)
    assert proportion_ci(0, n, method="clopper_pearson").low == 0.0
    # Wilson at k=0: [0, z^2 / (n + z^2)].
    assert proportion_ci(0, n, method="wilson").high == pytest.approx(Z95**2 / (n + Z95**2), abs=1e-9)
    # 0/10 -> 0.3085 (the textbook "rule of three"-style bound) at 95 %.
    assert proportion_ci(0, 10, method="clopper_pearson").high == pytest.approx(0.30850, abs=1e-5)
    del alpha


@pytest.mark.parametrize(("k", "n"), [(3, 20), (42, 50), (0, 5)])
def test_clopper_pearson_and_wilson_cc_match_scipy(k, n):
    for ours, theirs in (("clopper_pearson", "exact"), ("wilson_cc", "wilsoncc")):
        ci = proportion_ci(k, n, method=ours, level=0.9)
        ref = stats.binomtest(k, n).proportion_ci(confidence_level=0.9, method=theirs)
        assert (ci.low, ci.high) == pytest.approx((ref.low, ref.high), abs=1e-9)


def test_jeffreys_is_beta_half_quantiles():
    ci = proportion_ci(42, 50, method="jeffreys")
    assert ci.low == pytest.approx(stats.beta.ppf(0.025, 42.5, 8.5), abs=1e-12)
    assert ci.high == pytest.approx(stats.beta.ppf(0.975, 42.5, 8.5), abs=1e-12)
    assert proportion_ci(0, 9, method="jeffreys").low == 0.0
    assert proportion_ci(9, 9, method="jeffreys").high == 1.0


def test_agresti_coull_hand_computed():
    # k=42, n=50: n~ = 53.8414588207, p~ = 43.9207294103 / 53.8414588207 = 0.81574...
    n_t = 50 + Z95**2
    p_t = (42 + Z95**2 / 2) / n_t
    half = Z95 * math.sqrt(p_t * (1 - p_t) / n_t)
    ci = proportion_ci(42, 50, method="agresti_coull")
    assert (ci.low, ci.high) == pytest.approx((p_t - half, p_t + half), abs=1e-12)
    assert ci.low == pytest.approx(0.712185, abs=1e-6)  # 0.815742 - 1.959964 * 0.052836


def test_wald_warns_and_matches_formula():
    with pytest.warns(UnreliableIntervalWarning, match="unreliable"):
        ci = proportion_ci(42, 50, method="wald")
    half = Z95 * math.sqrt(0.84 * 0.16 / 50)
    assert (ci.low, ci.high) == pytest.approx((0.84 - half, 0.84 + half), abs=1e-12)


@pytest.mark.parametrize("alt", ["greater", "less"])
@pytest.mark.parametrize(("ours", "theirs"), [("wilson", "wilson"), ("clopper_pearson", "exact")])
def test_one_sided_matches_scipy(alt, ours, theirs):
    ci = proportion_ci(42, 50, method=ours, alternative=alt, level=0.95)
    ref = stats.binomtest(42, 50, alternative=alt).proportion_ci(method=theirs)
    assert (ci.low, ci.high) == pytest.approx((ref.low, ref.high), abs=1e-9)
    assert (ci.high == 1.0) if alt == "greater" else (ci.low == 0.0)


def test_one_sided_jeffreys_uses_full_tail():
    ci = proportion_ci(42, 50, method="jeffreys", alternative="greater", level=0.95)
    assert ci.low == pytest.approx(stats.beta.ppf(0.05, 42.5, 8.5), abs=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_contains_estimate_and_orders(method):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnreliableIntervalWarning)
        for k, n in [(0, 7), (3, 7), (7, 7)]:
            ci = proportion_ci(k, n, method=method, level=0.8)
            assert 0.0 <= ci.low <= ci.estimate <= ci.high <= 1.0
            wider = proportion_ci(k, n, method=method, level=0.99)
            assert wider.low <= ci.low + 1e-12 and wider.high >= ci.high - 1e-12


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((51, 50), {}, "51"),
        ((-1, 50), {}, "-1"),
        ((2.5, 50), {}, "2.5"),
        ((0, 0), {}, "trials"),
        ((True, 5), {}, "True"),
        ((1, 5), {"level": 1.0}, "1.0"),
        ((1, 5), {"level": 0}, "level"),
        ((1, 5), {"method": "magic"}, "magic"),
        ((1, 5), {"alternative": "sideways"}, "sideways"),
    ],
)
def test_bad_input_raises_value_error_naming_value(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        proportion_ci(*args, **kwargs)


def test_integral_floats_and_aliases_are_accepted():
    a = proportion_ci(42.0, 50.0, method="exact")
    b = proportion_ci(42, 50, method="clopper-pearson")
    assert a == b and a.method == "clopper_pearson"
    assert set(a.to_dict()) >= {"estimate", "low", "high", "method", "level"}
