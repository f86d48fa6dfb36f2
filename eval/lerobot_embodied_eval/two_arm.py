"""Two-arm comparisons of success rates: independent arms and paired (same seeds) designs.

Data contract:
    * independent arms: counts ``(k_a, n_a)`` and ``(k_b, n_b)``, whole numbers, ``0 <= k <= n``, ``n >= 1``;
    * paired arms: two equal-length 0/1 vectors ``a`` (N,) and ``b`` (N,), where ``a[i]`` and ``b[i]`` were run
      on the same seed / initial state ``i``, or the four cell counts of :class:`PairedCounts`.
Differences are always ``p_a - p_b``; positive means arm A succeeds more often.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from scipy import stats

from . import _validate
from .intervals import Interval, proportion_ci, wilson_bounds


@dataclass(frozen=True)
class TestResult:
    """A hypothesis test outcome: ``statistic`` (NaN where the test has none), ``pvalue``, ``method``."""

    statistic: float
    pvalue: float
    method: str

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class DifferenceInterval:
    """An interval for ``p_a - p_b``: ``estimate``, ``low``, ``high`` inside [-1, 1], ``method``, ``level``."""

    estimate: float
    low: float
    high: float
    method: str
    level: float

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class PairedCounts:
    """The 2x2 table of a paired design over N pairs.

    Attributes:
        both: pairs where A and B both succeed.
        a_only: A succeeds, B fails (discordant, favours A).
        b_only: B succeeds, A fails (discordant, favours B).
        neither: both fail.
    """

    both: int
    a_only: int
    b_only: int
    neither: int

    def __post_init__(self) -> None:
        for name in ("both", "a_only", "b_only", "neither"):
            _validate.count(name, getattr(self, name))
        if self.n == 0:
            raise ValueError("A paired comparison needs at least one pair; got a table of zeros.")

    @property
    def n(self) -> int:
        """Number of pairs N."""
        return self.both + self.a_only + self.b_only + self.neither

    @property
    def discordant(self) -> int:
        """Number of pairs where exactly one arm succeeded."""
        return self.a_only + self.b_only

    @classmethod
    def from_outcomes(cls, a: object, b: object) -> PairedCounts:
        """Count the table from paired 0/1 vectors ``a`` (N,) and ``b`` (N,)."""
        av = _validate.binary_vector("a", a)
        bv = _validate.binary_vector("b", b)
        if av.shape != bv.shape:
            raise ValueError(
                f"Paired outcomes need equal lengths (one entry per shared seed). Got {av.size} and {bv.size}."
            )
        return cls(
            both=int((av & bv).sum()),
            a_only=int((av & (1 - bv)).sum()),
            b_only=int(((1 - av) & bv).sum()),
            neither=int(((1 - av) & (1 - bv)).sum()),
        )

    def to_dict(self) -> dict:
        return {**asdict(self), "n": self.n}


def _check_two(k_a: int, n_a: int, k_b: int, n_b: int) -> tuple[int, int, int, int]:
    k_a, n_a = _validate.successes_trials(k_a, n_a, prefix="a_")
    k_b, n_b = _validate.successes_trials(k_b, n_b, prefix="b_")
    return k_a, n_a, k_b, n_b


def _table(k_a: int, n_a: int, k_b: int, n_b: int) -> list[list[int]]:
    # SciPy's exact unconditional tests take the two samples as the two columns.
    return [[k_a, k_b], [n_a - k_a, n_b - k_b]]


def newcombe_difference(k_a: int, n_a: int, k_b: int, n_b: int, *, level: float = 0.95) -> DifferenceInterval:
    """Newcombe's hybrid score interval (his method 10) for ``p_a - p_b`` with independent arms.

    Args:
        k_a, n_a: successes and trials of arm A; k_b, n_b: of arm B (see the module data contract).
        level: two-sided confidence level in (0, 1).

    Returns:
        :class:`DifferenceInterval`; ``low = d - sqrt((p_a - l_a)^2 + (u_b - p_b)^2)`` and
        ``high = d + sqrt((u_a - p_a)^2 + (p_b - l_b)^2)`` from the two Wilson intervals.

    Reference: R. G. Newcombe, "Interval estimation for the difference between independent proportions:
    comparison of eleven methods", Statistics in Medicine 17 (1998) 873-890.
    """
    k_a, n_a, k_b, n_b = _check_two(k_a, n_a, k_b, n_b)
    level = _validate.level(level)
    p_a, p_b = k_a / n_a, k_b / n_b
    l_a, u_a = wilson_bounds(k_a, n_a, level)
    l_b, u_b = wilson_bounds(k_b, n_b, level)
    d = p_a - p_b
    low = d - math.sqrt((p_a - l_a) ** 2 + (u_b - p_b) ** 2)
    high = d + math.sqrt((u_a - p_a) ** 2 + (p_b - l_b) ** 2)
    return DifferenceInterval(d, max(-1.0, low), min(1.0, high), "newcombe", level)


def z_test(k_a: int, n_a: int, k_b: int, n_b: int, *, alternative: str = "two-sided") -> TestResult:
    """Pooled two-proportion z-test of ``p_a = p_b`` (equals Pearson's chi-square without correction).

    ``alternative="greater"`` tests ``p_a > p_b``. When both arms are all-success or all-failure the pooled
    variance is zero; the test then returns ``statistic = 0`` and ``pvalue = 1`` (no evidence either way).
    """
    k_a, n_a, k_b, n_b = _check_two(k_a, n_a, k_b, n_b)
    alternative = _validate.alternative(alternative)
    p_a, p_b = k_a / n_a, k_b / n_b
    pooled = (k_a + k_b) / (n_a + n_b)
    var = pooled * (1.0 - pooled) * (1.0 / n_a + 1.0 / n_b)
    if var == 0.0:
        return TestResult(0.0, 1.0, "pooled z-test")
    z = (p_a - p_b) / math.sqrt(var)
    if alternative == "two-sided":
        p = 2.0 * float(stats.norm.sf(abs(z)))
    elif alternative == "greater":
        p = float(stats.norm.sf(z))
    else:
        p = float(stats.norm.cdf(z))
    return TestResult(z, min(1.0, p), "pooled z-test")


def fisher_test(k_a: int, n_a: int, k_b: int, n_b: int, *, alternative: str = "two-sided") -> TestResult:
    """Fisher's exact test (conditional on both margins); ``statistic`` is the sample odds ratio."""
    k_a, n_a, k_b, n_b = _check_two(k_a, n_a, k_b, n_b)
    alternative = _validate.alternative(alternative)
    res = stats.fisher_exact([[k_a, n_a - k_a], [k_b, n_b - k_b]], alternative=alternative)
    return TestResult(float(res.statistic), float(res.pvalue), "Fisher exact")


def barnard_test(
    k_a: int,
    n_a: int,
    k_b: int,
    n_b: int,
    *,
    alternative: str = "two-sided",
    pooled: bool = True,
    n: int = 32,
) -> TestResult:
    """Barnard's exact unconditional test (``scipy.stats.barnard_exact``; ``n`` nuisance grid points)."""
    k_a, n_a, k_b, n_b = _check_two(k_a, n_a, k_b, n_b)
    alternative = _validate.alternative(alternative)
    res = stats.barnard_exact(_table(k_a, n_a, k_b, n_b), alternative=alternative, pooled=pooled, n=n)
    return TestResult(float(res.statistic), float(min(1.0, res.pvalue)), "Barnard exact")


def boschloo_test(
    k_a: int, n_a: int, k_b: int, n_b: int, *, alternative: str = "two-sided", n: int = 32
) -> TestResult:
    """Boschloo's exact unconditional test (``scipy.stats.boschloo_exact``); uniformly more powerful than Fisher."""
    k_a, n_a, k_b, n_b = _check_two(k_a, n_a, k_b, n_b)
    alternative = _validate.alternative(alternative)
    res = stats.boschloo_exact(_table(k_a, n_a, k_b, n_b), alternative=alternative, n=n)
    return TestResult(float(res.statistic), float(min(1.0, res.pvalue)), "Boschloo exact")


def mcnemar_exact(counts: PairedCounts, *, alternative: str = "two-sided") -> TestResult:
    """McNemar's exact test: ``a_only ~ Binomial(discordant, 1/2)`` under ``p_a = p_b``.

    ``statistic`` is ``a_only``. With no discordant pair the p-value is 1. ``alternative="greater"`` tests
    ``p_a > p_b``.
    """
    alternative = _validate.alternative(alternative)
    m = counts.discordant
    if m == 0:
        return TestResult(0.0, 1.0, "McNemar exact")
    res = stats.binomtest(counts.a_only, m, 0.5, alternative=alternative)
    return TestResult(float(counts.a_only), float(res.pvalue), "McNemar exact")


def paired_difference_ci(counts: PairedCounts, *, level: float = 0.95) -> DifferenceInterval:
    """Newcombe's score interval (his paired method 10) for ``p_a - p_b`` over shared seeds.

    Args:
        counts: the paired 2x2 table (:class:`PairedCounts`, N pairs).
        level: two-sided confidence level in (0, 1).

    Returns:
        :class:`DifferenceInterval` around ``(a_only - b_only) / N``. The Wilson intervals of the two marginal
        rates are combined with the correlation ``phi`` of the table (continuity-corrected when positive,
        0 when a margin is empty).

    Reference: R. G. Newcombe, "Improved confidence intervals for the difference between binomial proportions
    based on paired data", Statistics in Medicine 17 (1998) 2635-2650.
    """
    level = _validate.level(level)
    a, b, c, d = counts.both, counts.a_only, counts.b_only, counts.neither
    n = counts.n
    p_a, p_b = (a + b) / n, (a + c) / n
    l_a, u_a = wilson_bounds(a + b, n, level)
    l_b, u_b = wilson_bounds(a + c, n, level)
    denom = (a + b) * (c + d) * (a + c) * (b + d)
    if denom == 0:
        phi = 0.0
    else:
        num = a * d - b * c
        if num > 0:
            num = max(num - n / 2.0, 0.0)
        phi = num / math.sqrt(denom)
    delta = p_a - p_b
    dl_a, du_a = p_a - l_a, u_a - p_a
    dl_b, du_b = p_b - l_b, u_b - p_b
    low = delta - math.sqrt(max(0.0, dl_a**2 - 2.0 * phi * dl_a * du_b + du_b**2))
    high = delta + math.sqrt(max(0.0, du_a**2 - 2.0 * phi * du_a * dl_b + dl_b**2))
    return DifferenceInterval(delta, max(-1.0, low), min(1.0, high), "newcombe_paired", level)


@dataclass(frozen=True)
class Comparison:
    """Everything :func:`compare_independent` / :func:`compare_paired` computed.

    Attributes:
        a, b: the per-arm intervals.
        difference: the interval for ``p_a - p_b``.
        tests: test name -> :class:`TestResult` (``z``, ``fisher``, ``barnard``, ``boschloo`` for independent
            arms; ``mcnemar`` and the same independent tests, for reference, for paired ones).
        paired: the paired table, or None for independent arms.
        skipped: which tests were left out and why (above :data:`EXACT_UNCONDITIONAL_MAX`), or None.
    """

    a: Interval
    b: Interval
    difference: DifferenceInterval
    tests: dict[str, TestResult]
    paired: PairedCounts | None = None
    skipped: str | None = None  # why tests were left out (size cap), or None

    def to_dict(self) -> dict:
        """JSON form with the documented flat keys (``p_z``, ``p_fisher``, ..., ``difference_low``)."""
        out: dict = {
            "a": self.a.to_dict(),
            "b": self.b.to_dict(),
            "difference": self.difference.estimate,
            "difference_low": self.difference.low,
            "difference_high": self.difference.high,
            "difference_method": self.difference.method,
            "level": self.difference.level,
            "design": "paired" if self.paired is not None else "independent",
        }
        for name, res in self.tests.items():
            out[f"p_{name}"] = res.pvalue
        if self.paired is not None:
            out["paired_counts"] = self.paired.to_dict()
        if self.skipped:
            out["tests_skipped"] = self.skipped
        return out


#: Largest ``n_a * n_b`` for which Barnard's and Boschloo's exact unconditional tests run: SciPy evaluates every
#: (n_a + 1) x (n_b + 1) table at each nuisance grid point, so the cost grows as n_a * n_b (150 x 150 trials per
#: arm: about 3 s on a loaded core). Above it they are skipped and said so (``Comparison.skipped``); Fisher's exact test
#: (linear in n) and the z test, which agree with them closely at such sizes, are still reported.
EXACT_UNCONDITIONAL_MAX = 150 * 150


def _unconditional_tests(k_a: int, n_a: int, k_b: int, n_b: int) -> tuple[dict[str, TestResult], str | None]:
    """Barnard and Boschloo when ``n_a * n_b <= EXACT_UNCONDITIONAL_MAX``; else none and the reason."""
    if n_a * n_b > EXACT_UNCONDITIONAL_MAX:
        return {}, (
            f"Barnard and Boschloo exact tests skipped: {n_a} x {n_b} trials is above the exact-test size cap "
            f"(n_a * n_b <= {EXACT_UNCONDITIONAL_MAX}); Fisher exact is the exact test reported"
        )
    return {"barnard": barnard_test(k_a, n_a, k_b, n_b), "boschloo": boschloo_test(k_a, n_a, k_b, n_b)}, None


def compare_independent(
    k_a: int, n_a: int, k_b: int, n_b: int, *, level: float = 0.95, method: str = "wilson"
) -> Comparison:
    """Both intervals, the Newcombe difference interval, and the z, Fisher, Barnard and Boschloo tests.

    Args:
        k_a, n_a, k_b, n_b: per-arm counts (module data contract).
        level: confidence level for every interval; the tests are two-sided.
        method: the per-arm interval method (:func:`~lerobot_embodied_eval.intervals.proportion_ci`).
    """
    k_a, n_a, k_b, n_b = _check_two(k_a, n_a, k_b, n_b)
    exact, skipped = _unconditional_tests(k_a, n_a, k_b, n_b)
    return Comparison(
        a=proportion_ci(k_a, n_a, method=method, level=level),
        b=proportion_ci(k_b, n_b, method=method, level=level),
        difference=newcombe_difference(k_a, n_a, k_b, n_b, level=level),
        tests={"z": z_test(k_a, n_a, k_b, n_b), "fisher": fisher_test(k_a, n_a, k_b, n_b), **exact},
        skipped=skipped,
    )


def compare_paired(counts: PairedCounts, *, level: float = 0.95, method: str = "wilson") -> Comparison:
    """Paired comparison over N shared seeds: per-arm intervals, Newcombe's paired interval, McNemar exact.

    The independent-arm tests (``z``, ``fisher``, ``barnard``, ``boschloo``) are also reported on the marginal
    counts; they ignore the pairing and are conservative when outcomes correlate across arms.
    """
    n = counts.n
    k_a, k_b = counts.both + counts.a_only, counts.both + counts.b_only
    exact, skipped = _unconditional_tests(k_a, n, k_b, n)
    return Comparison(
        a=proportion_ci(k_a, n, method=method, level=level),
        b=proportion_ci(k_b, n, method=method, level=level),
        difference=paired_difference_ci(counts, level=level),
        tests={
            "mcnemar": mcnemar_exact(counts),
            "z": z_test(k_a, n, k_b, n),
            "fisher": fisher_test(k_a, n, k_b, n),
            **exact,
        },
        paired=counts,
        skipped=skipped,
    )
