"""Planning: hand-computed sample sizes, the inverse question, and the n-vs-p plot."""

import math

import pytest
from lerobot_embodied_eval import (
    minimal_detectable_difference,
    n_pairs_paired,
    n_per_arm_independent,
    plot_sample_size,
    power_independent,
)
from lerobot_embodied_eval.planning import _fixed_binomial_power, fixed_discordant_needed
from scipy import stats


def test_n_per_arm_independent_hand_computed():
    # pbar = 0.78: sqrt(2 * .78 * .22) = 0.585833; sqrt(.84*.16 + .72*.28) = 0.579655;
    # (1.959964 * 0.585833 + 0.841621 * 0.579655)^2 / 0.12^2 = 185.88 -> 186.
    assert n_per_arm_independent(0.84, 0.72) == 186
    assert n_per_arm_independent(0.72, 0.84) == 186
    # Fleiss-Tytun-Ury continuity correction: 185.88 / 4 * (1 + sqrt(1 + 4 / (185.88 * 0.12)))^2 = 202.5 -> 203.
    assert n_per_arm_independent(0.84, 0.72, continuity=True) == 203


def test_n_pairs_paired_hand_computed():
    # Connor (1987): q = 0.2, delta = 0.1: (1.959964 * sqrt(.2) + 0.841621 * sqrt(.19))^2 / .01 = 154.0 -> 155.
    za, zb = stats.norm.isf(0.025), stats.norm.ppf(0.8)
    expected = math.ceil((za * math.sqrt(0.2) + zb * math.sqrt(0.19)) ** 2 / 0.01)
    assert n_pairs_paired(0.8, 0.7, p_discordant=0.2) == expected == 155
    # Fewer pairs than independent arms when outcomes agree often.
    assert n_pairs_paired(0.8, 0.7, p_discordant=0.2) < n_per_arm_independent(0.8, 0.7)
    with pytest.raises(ValueError, match="p_discordant"):
        n_pairs_paired(0.8, 0.7, p_discordant=0.05)


def test_minimal_detectable_difference_round_trip():
    mdd = minimal_detectable_difference(100, 0.72)
    assert power_independent(0.72, 0.72 + mdd, 100) == pytest.approx(0.8, abs=1e-9)
    assert n_per_arm_independent(0.72, 0.72 + mdd) in (100, 101)
    down = minimal_detectable_difference(100, 0.72, direction="decrease")
    assert down > 0
    with pytest.raises(ValueError, match="n=3"):
        minimal_detectable_difference(3, 0.9)


def test_fixed_discordant_needed_is_smallest():
    m = fixed_discordant_needed(0.7)
    assert _fixed_binomial_power(m, 0.7, 0.05) >= 0.8
    assert _fixed_binomial_power(m - 1, 0.7, 0.05) < 0.8


def test_planning_bad_input():
    with pytest.raises(ValueError, match="p1 = p2"):
        n_per_arm_independent(0.5, 0.5)
    with pytest.raises(ValueError, match=r"1\.2"):
        n_per_arm_independent(1.2, 0.5)
    with pytest.raises(ValueError, match="power"):
        n_per_arm_independent(0.8, 0.5, power=1.0)


def test_plot_sample_size_writes_png(tmp_path):
    out = plot_sample_size(0.8, str(tmp_path / "n_vs_p.png"), p_discordant_ratio=0.5)
    with open(out, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
