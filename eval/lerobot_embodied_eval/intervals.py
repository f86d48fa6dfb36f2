"""Confidence intervals for one success rate.

Data contract: ``successes`` k and ``trials`` n are whole numbers with ``0 <= k <= n`` and ``n >= 1``;
``level`` is in (0, 1). An interval is returned as :class:`Interval` with ``0 <= low <= estimate <= high <= 1``
(``estimate = k / n``).

One-sided intervals follow SciPy's ``binomtest`` spelling: ``alternative="greater"`` gives a lower confidence
bound ``[low, 1]``, ``alternative="less"`` an upper bound ``[0, high]``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass

from scipy import stats

from . import _validate

METHODS: tuple[str, ...] = ("wilson", "wilson_cc", "clopper_pearson", "jeffreys", "agresti_coull", "wald")
#: Aliases accepted on input (``exact`` is Clopper-Pearson, ``wilsoncc`` is SciPy's name).
ALIASES: dict[str, str] = {"exact": "clopper_pearson", "wilsoncc": "wilson_cc", "cp": "clopper_pearson"}


class UnreliableIntervalWarning(UserWarning):
    """The Wald interval was requested: its coverage is poor at small n or rates near 0 or 1."""


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval.

    Attributes:
        estimate: the observed rate k / n.
        low, high: the interval's bounds, inside [0, 1].
        method: the canonical method name (one of :data:`METHODS`).
        level: the confidence level, e.g. 0.95.
        alternative: ``two-sided``, ``greater`` (lower bound only) or ``less`` (upper bound only).
        successes, trials: the counts behind it.
    """

    estimate: float
    low: float
    high: float
    method: str
    level: float
    alternative: str
    successes: int
    trials: int

    def to_dict(self) -> dict:
        """Plain-JSON form; keys are the attribute names."""
        return asdict(self)


def canonical_method(method: str) -> str:
    """Return the canonical interval method name for ``method`` (accepts :data:`ALIASES`)."""
    m = ALIASES.get(str(method).lower().replace("-", "_"), str(method).lower().replace("-", "_"))
    if m not in METHODS:
        raise ValueError(f"`method` must be one of {METHODS} (or {sorted(ALIASES)}). Got {method!r}.")
    return m


def _z(level: float, alternative: str) -> float:
    tail = (1.0 - level) / 2.0 if alternative == "two-sided" else 1.0 - level
    return float(stats.norm.isf(tail))


def proportion_ci(
    successes: int,
    trials: int,
    *,
    method: str = "wilson",
    level: float = 0.95,
    alternative: str = "two-sided",
) -> Interval:
    """Confidence interval for a success rate from k successes in n trials.

    Args:
        successes: k, a whole number, ``0 <= k <= trials``.
        trials: n, a whole number ``>= 1``.
        method: ``wilson`` (default, recommended), ``wilson_cc`` (Wilson with continuity correction),
            ``clopper_pearson`` (exact, conservative; alias ``exact``), ``jeffreys`` (equal-tailed Beta(1/2, 1/2)
            posterior, with the usual convention low = 0 at k = 0 and high = 1 at k = n), ``agresti_coull``, or
            ``wald`` (emits :class:`UnreliableIntervalWarning`).
        level: confidence level in (0, 1).
        alternative: ``two-sided``, ``greater`` (lower bound) or ``less`` (upper bound).

    Returns:
        :class:`Interval` with scalar fields.

    Raises:
        ValueError: for counts that are not whole numbers, ``k > n``, ``n = 0``, a level outside (0, 1),
            or an unknown method or alternative; the message names the value.
    """
    k, n = _validate.successes_trials(successes, trials)
    level = _validate.level(level)
    alternative = _validate.alternative(alternative)
    method = canonical_method(method)
    p = k / n

    if method in ("wilson", "wilson_cc", "clopper_pearson"):
        scipy_name = {"wilson": "wilson", "wilson_cc": "wilsoncc", "clopper_pearson": "exact"}[method]
        ci = stats.binomtest(k, n, alternative=alternative).proportion_ci(
            confidence_level=level, method=scipy_name
        )
        low, high = float(ci.low), float(ci.high)
    elif method == "jeffreys":
        tail = (1.0 - level) / 2.0 if alternative == "two-sided" else 1.0 - level
        low = 0.0 if k == 0 else float(stats.beta.ppf(tail, k + 0.5, n - k + 0.5))
        high = 1.0 if k == n else float(stats.beta.isf(tail, k + 0.5, n - k + 0.5))
    elif method == "agresti_coull":
        z = _z(level, alternative)
        n_t = n + z * z
        p_t = (k + z * z / 2.0) / n_t
        half = z * math.sqrt(p_t * (1.0 - p_t) / n_t)
        low, high = max(0.0, p_t - half), min(1.0, p_t + half)
    else:  # wald
        warnings.warn(
            f"The Wald interval is unreliable at small n or extreme rates (k={k}, n={n}); "
            "its coverage can fall far below the nominal level. Prefer method='wilson'.",
            UnreliableIntervalWarning,
            stacklevel=2,
        )
        z = _z(level, alternative)
        half = z * math.sqrt(p * (1.0 - p) / n)
        low, high = max(0.0, p - half), min(1.0, p + half)

    if alternative == "greater":
        high = 1.0
    elif alternative == "less":
        low = 0.0
    return Interval(
        estimate=p,
        low=low,
        high=high,
        method=method,
        level=level,
        alternative=alternative,
        successes=k,
        trials=n,
    )


def wilson_bounds(successes: int, trials: int, level: float = 0.95) -> tuple[float, float]:
    """Two-sided Wilson score bounds ``(low, high)``; the building block of the Newcombe intervals."""
    ci = proportion_ci(successes, trials, method="wilson", level=level)
    return ci.low, ci.high
