"""Planning: how many trials to run, what a given number of trials can detect, and what sequential saves.

Data contract: rates ``p1`` (arm A) and ``p2`` (arm B) in [0, 1] with ``p1 != p2``; ``alpha`` (two-sided) and
``power`` in (0, 1); sample sizes are trials **per arm** (= pairs in a paired design).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from . import _validate
from .sequential import SequentialDesign, pair_probabilities


def _rates(p1: float, p2: float) -> tuple[float, float]:
    p1 = _validate.probability(p1, "p1")
    p2 = _validate.probability(p2, "p2")
    if p1 == p2:
        raise ValueError(f"`p1` and `p2` must differ to plan a comparison. Got p1 = p2 = {p1}.")
    return p1, p2


def n_per_arm_independent(
    p1: float, p2: float, *, alpha: float = 0.05, power: float = 0.8, continuity: bool = False
) -> int:
    """Trials per arm for the two-sided pooled z-test of two independent proportions.

    ``n = (z_{1-alpha/2} sqrt(2 pbar qbar) + z_{power} sqrt(p1 q1 + p2 q2))^2 / (p1 - p2)^2`` (Fleiss),
    rounded up; ``continuity=True`` applies the Fleiss-Tytun-Ury correction
    ``n_cc = n/4 (1 + sqrt(1 + 4 / (n |p1 - p2|)))^2``.
    """
    p1, p2 = _rates(p1, p2)
    alpha = _validate.level(alpha, "alpha")
    power = _validate.level(power, "power")
    za, zb = stats.norm.isf(alpha / 2.0), stats.norm.ppf(power)
    pbar = (p1 + p2) / 2.0
    delta = abs(p1 - p2)
    n = (
        za * math.sqrt(2 * pbar * (1 - pbar)) + zb * math.sqrt(p1 * (1 - p1) + p2 * (1 - p2))
    ) ** 2 / delta**2
    if continuity:
        n = n / 4.0 * (1.0 + math.sqrt(1.0 + 4.0 / (n * delta))) ** 2
    return math.ceil(n - 1e-9)


def n_pairs_paired(
    p1: float, p2: float, *, p_discordant: float, alpha: float = 0.05, power: float = 0.8
) -> int:
    """Pairs (= trials per arm) for McNemar's test when both arms run on the same seeds (Connor 1987).

    ``n = (z_{1-alpha/2} sqrt(q) + z_{power} sqrt(q - delta^2))^2 / delta^2`` with ``q = P(arms disagree)``
    and ``delta = p1 - p2``. ``q`` must lie in ``[|delta|, min(p1 + p2, 2 - p1 - p2)]``; independent arms have
    ``q = p1 (1 - p2) + p2 (1 - p1)``; positively correlated outcomes lower q and the trials needed.
    """
    p1, p2 = _rates(p1, p2)
    alpha = _validate.level(alpha, "alpha")
    power = _validate.level(power, "power")
    pair_probabilities(p1, p2, p_discordant)  # validates q
    q, delta = float(p_discordant), abs(p1 - p2)
    za, zb = stats.norm.isf(alpha / 2.0), stats.norm.ppf(power)
    n = (za * math.sqrt(q) + zb * math.sqrt(max(q - delta**2, 0.0))) ** 2 / delta**2
    return math.ceil(n - 1e-9)


def power_independent(p1: float, p2: float, n: int, *, alpha: float = 0.05) -> float:
    """Approximate power of the two-sided pooled z-test with ``n`` trials per arm (the far tail ignored)."""
    p1 = _validate.probability(p1, "p1")
    p2 = _validate.probability(p2, "p2")
    n = _validate.count("n", n, allow_zero=False)
    alpha = _validate.level(alpha, "alpha")
    delta = abs(p1 - p2)
    pbar = (p1 + p2) / 2.0
    sd1 = math.sqrt(p1 * (1 - p1) + p2 * (1 - p2))
    if sd1 == 0.0:
        return 1.0 if delta > 0 else alpha / 2.0
    za = stats.norm.isf(alpha / 2.0)
    return float(stats.norm.cdf((delta * math.sqrt(n) - za * math.sqrt(2 * pbar * (1 - pbar))) / sd1))


def minimal_detectable_difference(
    n: int, p_baseline: float, *, alpha: float = 0.05, power: float = 0.8, direction: str = "increase"
) -> float:
    """Smallest ``|p2 - p_baseline|`` detectable with ``n`` trials per arm (independent arms, z-test).

    Args:
        n: trials per arm (>= 1).
        p_baseline: the rate of the reference arm.
        direction: ``increase`` (the other arm is better) or ``decrease``.

    Raises:
        ValueError: if not even a difference to 0 or 1 reaches ``power`` with this n.
    """
    n = _validate.count("n", n, allow_zero=False)
    p0 = _validate.probability(p_baseline, "p_baseline")
    alpha = _validate.level(alpha, "alpha")
    power = _validate.level(power, "power")
    if direction not in ("increase", "decrease"):
        raise ValueError(f"`direction` must be 'increase' or 'decrease'. Got {direction!r}.")
    sign = 1.0 if direction == "increase" else -1.0
    room = (1.0 - p0) if sign > 0 else p0
    if room <= 0 or power_independent(p0, p0 + sign * room, n, alpha=alpha) < power:
        raise ValueError(
            f"With n={n} trials per arm no {direction} from p_baseline={p0} reaches power {power}; "
            "run more trials or lower the power."
        )
    lo, hi = 0.0, room
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if power_independent(p0, p0 + sign * mid, n, alpha=alpha) >= power:
            hi = mid
        else:
            lo = mid
    return hi


def _fixed_binomial_power(m: int, theta: float, alpha: float) -> float:
    """Power of the exact two-sided sign test (McNemar exact) with m discordant pairs."""
    k = np.arange(m + 1)
    s = np.abs(2 * k - m)
    p0 = stats.binom.pmf(k, m, 0.5)
    p1 = stats.binom.pmf(k, m, theta)
    for c in range(m % 2, m + 2, 2):  # smallest c with P0(|S| >= c) <= alpha
        if p0[s >= c].sum() <= alpha + 1e-12:
            return float(p1[s >= c].sum())
    return 0.0


def fixed_discordant_needed(theta: float, *, alpha: float = 0.05, power: float = 0.8) -> int:
    """Smallest m with the exact McNemar (sign) test on m discordant pairs reaching ``power`` at ``theta``."""
    za, zb = stats.norm.isf(alpha / 2.0), stats.norm.ppf(power)
    approx = ((0.5 * za + zb * math.sqrt(theta * (1 - theta))) / abs(theta - 0.5)) ** 2
    m = max(1, int(approx * 0.8))
    while _fixed_binomial_power(m, theta, alpha) < power:
        m += 1
    return m


@dataclass(frozen=True)
class SequentialPlan:
    """A sequential design sized for ``p1`` vs ``p2`` and what it costs compared with a fixed-n test.

    Pair counts come from discordant-pair counts by Wald's identity (``pairs = discordant / q``).

    Attributes:
        design: the :class:`~lerobot_embodied_eval.sequential.SequentialDesign` (M discordant pairs).
        q_h1, q_h0: discordance probability under the alternative and under H0 (common rate ``(p1 + p2)/2``).
        fixed_pairs: pairs for the exact fixed-n McNemar test with the same alpha and power.
        expected_pairs_h1, expected_pairs_h0: expected pairs until the sequential test stops.
        max_pairs_h1: ``M / q_h1``, the expected pairs needed to reach the last look.
        savings_h1, savings_h0: ``1 - expected / fixed``.
    """

    design: SequentialDesign
    q_h1: float
    q_h0: float
    fixed_pairs: float
    expected_pairs_h1: float
    expected_pairs_h0: float
    max_pairs_h1: float
    savings_h1: float
    savings_h0: float

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "design"}
        d["max_discordant"] = self.design.max_discordant
        d["theta1"] = self.design.theta1
        d["achieved_power"] = self.design.achieved_power
        d["exact_type1"] = float(self.design.alpha_spent[-1])
        return d


def plan_sequential(
    p1: float,
    p2: float,
    *,
    alpha: float = 0.05,
    power: float = 0.8,
    p_discordant: float | None = None,
    spending: str = "obrien_fleming",
) -> SequentialPlan:
    """Size the sequential test (smallest M reaching ``power``) and report its expected savings.

    Args:
        p1, p2: design rates of arms A and B.
        alpha, power: two-sided level and target power.
        p_discordant: P(arms disagree) in a paired design; None for independent arms.
        spending: alpha/beta spending function.
    """
    p1, p2 = _rates(p1, p2)
    alpha = _validate.level(alpha, "alpha")
    power = _validate.level(power, "power")
    p10, p01 = pair_probabilities(p1, p2, p_discordant)
    q1 = p10 + p01
    theta = p10 / q1
    theta1 = theta if theta > 0.5 else 1.0 - theta
    if not theta1 < 1.0:
        raise ValueError(
            f"`p1` = {p1:g} and `p2` = {p2:g}: one arm never wins a discordant pair, so the sequential test cannot "
            "be sized (it needs both kinds of disagreement); plan with rates strictly between 0 and 1, e.g. 0.01."
        )
    if p_discordant is None:
        pbar = (p1 + p2) / 2.0
        q0 = 2 * pbar * (1 - pbar)
    else:
        q0 = float(p_discordant)
    m_fixed = fixed_discordant_needed(theta1, alpha=alpha, power=power)

    def make(m: int) -> SequentialDesign:
        return SequentialDesign.create(m, alpha=alpha, power=power, theta1=theta1, spending=spending)

    lo, hi = max(1, m_fixed - 1), m_fixed
    design = make(hi)
    while design.achieved_power < power:  # gallop, then bisect
        lo, hi = hi, math.ceil(hi * 1.25) + 1
        design = make(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        cand = make(mid)
        if cand.achieved_power >= power:
            hi, design = mid, cand
        else:
            lo = mid
    oc1 = design.operating_characteristics(theta1)
    oc0 = design.operating_characteristics(0.5)
    fixed_pairs = m_fixed / q1
    e1 = oc1["expected_discordant"] / q1
    e0 = oc0["expected_discordant"] / q0
    return SequentialPlan(
        design=design,
        q_h1=q1,
        q_h0=q0,
        fixed_pairs=fixed_pairs,
        expected_pairs_h1=e1,
        expected_pairs_h0=e0,
        max_pairs_h1=design.max_discordant / q1,
        savings_h1=1.0 - e1 / fixed_pairs,
        savings_h0=1.0 - e0 / (m_fixed / q0),
    )


def plot_sample_size(
    p1: float,
    path: str,
    *,
    alpha: float = 0.05,
    power: float = 0.8,
    p2_grid: np.ndarray | None = None,
    p_discordant_ratio: float | None = None,
) -> str:
    """Plot trials per arm against the other arm's rate ``p2`` (log scale) and save a PNG at ``path``.

    Args:
        p1: the reference arm's rate.
        path: output PNG path.
        p2_grid: rates to evaluate (default 0.02..0.98 without the ±0.03 band around p1).
        p_discordant_ratio: also draw the paired design with ``q = ratio * q_independent``.
    """
    from .plots import plot_sample_size_curve

    p1 = _validate.probability(p1, "p1")
    if p2_grid is None:
        p2_grid = np.linspace(0.02, 0.98, 97)
    p2_grid = np.asarray([p for p in p2_grid if abs(p - p1) >= 0.03])
    indep = [n_per_arm_independent(p1, p, alpha=alpha, power=power) for p in p2_grid]
    paired = None
    if p_discordant_ratio is not None:
        paired = []
        for p in p2_grid:
            q = p_discordant_ratio * (p1 * (1 - p) + p * (1 - p1))
            q = max(q, abs(p1 - p) + 1e-9)
            paired.append(n_pairs_paired(p1, p, p_discordant=q, alpha=alpha, power=power))
    return plot_sample_size_curve(p1, p2_grid, indep, paired, path, alpha=alpha, power=power)
