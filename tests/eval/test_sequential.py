"""The sequential test: exact DP against brute force, simulated Type-I error, savings, determinism."""

import itertools
import math

import numpy as np
import pytest
from lerobot_embodied_eval import SequentialDesign, SequentialTest, plan_sequential, simulate
from lerobot_embodied_eval.sequential import spending


@pytest.fixture(scope="module")
def design100():
    return SequentialDesign.create(100, alpha=0.05, power=0.8)


def test_spending_functions_end_at_total():
    for kind in ("obrien_fleming", "pocock"):
        s = spending(np.array([0.0, 0.25, 0.5, 1.0]), 0.05, kind)
        assert s[0] == 0.0 and s[-1] == pytest.approx(0.05, abs=1e-12)
        assert np.all(np.diff(s) > 0)
    with pytest.raises(ValueError, match="linear"):
        spending(0.5, 0.05, "linear")


def test_design_exact_level_and_power(design100):
    d = design100
    assert d.alpha_spent[-1] <= 0.05 + 1e-12
    assert d.achieved_power == pytest.approx(0.8, abs=1e-6)
    assert 0.5 < d.theta1 < 1.0
    assert np.all(d.futility < d.efficacy)
    # O'Brien-Fleming: nothing can be rejected before enough discordant pairs agree.
    assert d.efficacy[5] > 5


def test_dp_matches_brute_force_enumeration():
    m = 12
    d = SequentialDesign.create(m, alpha=0.1, power=0.8, theta1=0.8, spending="pocock")
    for theta in (0.5, 0.8):
        rej = fut = exp_d = 0.0
        for path in itertools.product((0, 1), repeat=m):
            prob = math.prod(theta if x else 1 - theta for x in path)
            t = SequentialTest(d)
            for x in path:
                if t.update(int(x), int(1 - x)) != "continue":
                    break
            rej += prob * (t.decision in ("a_better", "b_better"))
            fut += prob * (t.decision in ("futility", "no_difference"))
            exp_d += prob * t.discordant
        oc = d.operating_characteristics(theta)
        assert oc["reject"] == pytest.approx(rej, abs=1e-12)
        assert oc["futility"] == pytest.approx(fut, abs=1e-12)
        assert oc["expected_discordant"] == pytest.approx(exp_d, abs=1e-10)


def test_type1_simulated_within_monte_carlo_error(design100):
    """H0 p_a = p_b; every pair discordant so the budget never binds: sim must match the exact rate."""
    d = design100
    exact = d.operating_characteristics(0.5)["reject"]
    res = simulate(d, 0.5, 0.5, p_discordant=1.0, max_pairs=100, n_sims=20_000, seed=1)
    assert abs(res.reject - exact) < 4 * res.reject_se
    assert res.reject <= d.alpha + 3 * res.reject_se


def test_type1_efficacy_only_design_is_close_to_alpha():
    d = SequentialDesign.create(100, alpha=0.05, futility=False, theta1=0.65)
    exact = float(d.alpha_spent[-1])
    assert 0.04 < exact <= 0.05
    res = simulate(d, 0.5, 0.5, p_discordant=1.0, max_pairs=100, n_sims=20_000, seed=2)
    assert abs(res.reject - exact) < 4 * res.reject_se
    assert abs(res.reject - 0.05) < 4 * res.reject_se + (0.05 - exact)


@pytest.mark.parametrize(("p", "budget"), [(0.7, 150), (0.3, 60)])
def test_type1_with_pair_budget_independent_arms(design100, p, budget):
    """Independent arms at a common rate, budget binding (final look spends the remaining alpha)."""
    res = simulate(design100, p, p, max_pairs=budget, n_sims=20_000, seed=3)
    assert res.reject <= 0.05 + 3 * res.reject_se


def test_power_simulated_matches_exact(design100):
    d = design100
    # theta1 = p10 / (p10 + p01) with every pair discordant: p_a - p_b = 2 theta1 - 1.
    p_a = 0.5 + (d.theta1 - 0.5)
    p_b = 1 - p_a
    res = simulate(d, p_a, p_b, p_discordant=1.0, max_pairs=100, n_sims=10_000, seed=4)
    assert abs(res.reject - d.achieved_power) < 4 * res.reject_se


def test_object_and_vectorised_simulation_agree(design100):
    """Feeding SequentialTest the same random pairs reproduces simulate() exactly."""
    d, n_sims, budget, p = design100, 300, 120, 0.6
    res = simulate(d, p, p, max_pairs=budget, n_sims=n_sims, seed=5)
    u = np.random.default_rng(5).random((n_sims, budget))
    p10 = p01 = p * (1 - p)
    rejected = pairs = 0
    for row in u:
        t = SequentialTest(d, max_pairs=budget)
        for x in row:
            a, b = (1, 0) if x < p10 else (0, 1) if x < p10 + p01 else (1, 1)
            if t.update(a, b) != "continue":
                break
        rejected += t.decision in ("a_better", "b_better")
        pairs += t.n_pairs
    assert res.reject == rejected / n_sims
    assert res.mean_pairs == pairs / n_sims


def test_simulate_is_deterministic_per_seed(design100):
    a = simulate(design100, 0.7, 0.6, max_pairs=80, n_sims=500, seed=11)
    b = simulate(design100, 0.7, 0.6, max_pairs=80, n_sims=500, rng=np.random.default_rng(11))
    c = simulate(design100, 0.7, 0.6, max_pairs=80, n_sims=500, seed=12)
    assert a == b
    assert a != c


def test_expected_savings_against_fixed_n():
    plan = plan_sequential(0.84, 0.72, alpha=0.05, power=0.8)
    assert plan.design.achieved_power >= 0.8
    assert plan.design.alpha_spent[-1] <= 0.05
    assert 0.15 < plan.savings_h1 < 0.5
    assert 0.15 < plan.savings_h0 < 0.6
    # The simulated mean agrees with the exact expectation (Wald's identity); the budget never binds here.
    res = simulate(plan.design, 0.84, 0.72, max_pairs=2000, n_sims=4000, seed=6)
    se = 2 * plan.max_pairs_h1 / math.sqrt(4000)
    assert abs(res.mean_pairs - plan.expected_pairs_h1) < se
    assert res.reject == pytest.approx(plan.design.achieved_power, abs=4 * res.reject_se)


def test_sequential_test_budget_final_look_and_errors(design100):
    t = SequentialTest(design100, max_pairs=3)
    assert t.update(1, 0) == "continue"
    t.update(1, 1)
    assert t.update(1, 0) == "no_difference"  # budget reached, |S| = 2 far below the final bound
    with pytest.raises(ValueError, match="already stopped"):
        t.update(1, 0)
    with pytest.raises(ValueError, match="0/1"):
        SequentialTest(design100).update(2, 0)
    with pytest.raises(ValueError, match="theta1"):
        SequentialDesign.create(10, theta1=0.4)
    with pytest.raises(ValueError, match="max_discordant"):
        SequentialDesign.create(0)
    # Final bound spends all alpha: never stricter than the planned bound at the same look.
    for d in range(1, 100):
        assert design100.final_bound(d) <= design100.efficacy[d]


def test_stops_early_on_a_clear_winner(design100):
    t = SequentialTest(design100)
    n = 0
    while t.update(1, 0) == "continue":
        n += 1
    assert t.decision == "a_better" and t.n_pairs < 40
