"""Statistics over independent replicates (training seeds), and equivalence: t intervals, a hierarchical bootstrap,
TOST.

A multi-seed study has two levels of noise: training seeds (the replicates: each its own demos, collection and
evaluation seeds, :mod:`lerobot_embodied.seeds`) and the evaluation episodes within a seed. The unit of replication
is the training seed, so intervals and tests across seeds treat each seed's success rate as one observation:

* :func:`t_interval`: Student t interval of the mean over seeds (``scipy.stats.ttest_1samp(...).confidence_interval``).
* :func:`paired_t`: the mean of per-seed differences (A - B, the same seed's runs paired), its t interval and the
  two-sided p of ``scipy.stats.ttest_rel``.
* :func:`hierarchical_bootstrap`: percentile interval of the mean, resampling seeds, then episodes within each drawn
  seed (both levels of noise; ``scipy.stats.bootstrap`` resamples one level only, hence written here).
* :func:`tost_t` / :func:`tost_paired_counts`: two one-sided tests for equivalence within a stated margin ``delta``
  (over seeds with t; over pairs of episodes by the (1 - 2 alpha) Newcombe interval lying inside (-delta, delta),
  the interval form of TOST). scipy has no TOST.

Data contract: ``values`` / ``a`` / ``b`` are 1-D sequences of per-seed rates (S,); ``outcomes`` is a sequence of
S 1-D 0/1 (or real) arrays, one per seed, of per-episode results (lengths may differ).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from . import _validate
from .two_arm import PairedCounts, paired_difference_ci


@dataclass(frozen=True)
class SeedInterval:
    """An interval over replicates: ``estimate`` (mean), ``low``, ``high``, ``n`` (seeds), ``method``, ``level``;
    ``pvalue``: the two-sided test of a zero mean where one was run (:func:`paired_t`), else None."""

    estimate: float
    low: float
    high: float
    n: int
    method: str
    level: float
    pvalue: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def _values(name: str, values: object, minimum: int = 2) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size < minimum:
        raise ValueError(
            f"`{name}` must be a 1-D sequence of >= {minimum} per-seed values; got shape {v.shape}."
        )
    if not np.all(np.isfinite(v)):
        raise ValueError(f"`{name}` must be finite; got {v[~np.isfinite(v)][:3].tolist()}.")
    return v


def t_interval(values: object, *, level: float = 0.95) -> SeedInterval:
    """Student t interval of the mean of per-seed values (S >= 2); a zero spread gives the point itself."""
    v = _values("values", values)
    level = _validate.level(level)
    mean = float(v.mean())
    if np.all(v == v[0]):
        return SeedInterval(mean, mean, mean, v.size, "t", level)
    ci = stats.ttest_1samp(v, 0.0).confidence_interval(confidence_level=level)
    return SeedInterval(mean, float(ci.low), float(ci.high), v.size, "t", level)


def paired_t(a: object, b: object, *, level: float = 0.95) -> SeedInterval:
    """Mean of per-seed differences ``a - b`` with its t interval and ``scipy.stats.ttest_rel``'s two-sided p.

    Equal differences on every seed have no spread: the interval is the point, p is 0 for a nonzero difference and
    1 for zero (the t statistic is undefined there; scipy answers NaN).
    """
    av, bv = _values("a", a), _values("b", b)
    if av.shape != bv.shape:
        raise ValueError(f"paired per-seed values need equal lengths; got {av.size} and {bv.size}.")
    level = _validate.level(level)
    d = av - bv
    mean = float(d.mean())
    if np.all(d == d[0]):
        return SeedInterval(mean, mean, mean, d.size, "paired t", level, 1.0 if mean == 0 else 0.0)
    res = stats.ttest_rel(av, bv)
    ci = res.confidence_interval(confidence_level=level)
    return SeedInterval(mean, float(ci.low), float(ci.high), d.size, "paired t", level, float(res.pvalue))


def hierarchical_bootstrap(outcomes: object, *, level: float = 0.95, n_resamples: int = 4000,
                           seed: int = 0) -> SeedInterval:  # fmt: skip
    """Percentile interval of the mean over seeds of per-seed means, resampling seeds then episodes within each.

    Args:
        outcomes: S >= 2 per-seed 1-D arrays of episode results (0/1 successes or per-episode paired differences).
        level: two-sided level.
        n_resamples: bootstrap draws.
        seed: generator seed (the same seed gives the same interval).
    """
    per_seed = [np.asarray(o, dtype=float).ravel() for o in outcomes]  # type: ignore[union-attr]
    if len(per_seed) < 2 or any(o.size == 0 for o in per_seed):
        raise ValueError("`outcomes` needs >= 2 seeds, each with >= 1 episode.")
    level = _validate.level(level)
    rng = np.random.default_rng(seed)
    s = len(per_seed)
    est = float(np.mean([o.mean() for o in per_seed]))
    means = np.empty(n_resamples)
    picks = rng.integers(0, s, size=(n_resamples, s))  # (R, S) seeds drawn
    for r in range(n_resamples):
        total = 0.0
        for i in picks[r]:
            o = per_seed[i]
            total += o[rng.integers(0, o.size, size=o.size)].mean()
        means[r] = total / s
    alpha = 1.0 - level
    low, high = np.quantile(means, [alpha / 2, 1 - alpha / 2])
    return SeedInterval(
        est, float(low), float(high), s, "hierarchical bootstrap (seeds, then episodes)", level
    )


@dataclass(frozen=True)
class Equivalence:
    """A TOST outcome: ``equivalent`` within ``(-margin, margin)`` at ``alpha``; ``pvalue`` (the larger one-sided
    p; None for the interval form), the ``(1 - 2 alpha)`` interval ``low``/``high`` and the ``method``."""

    equivalent: bool
    margin: float
    alpha: float
    estimate: float
    low: float
    high: float
    pvalue: float | None
    method: str

    def to_dict(self) -> dict:
        return asdict(self)


def _margin(margin: object) -> float:
    m = float(margin)  # type: ignore[arg-type]
    if not (0 < m <= 1):
        raise ValueError(
            f"the equivalence margin must lie in (0, 1] (a success-rate difference); got {margin!r}."
        )
    return m


def tost_t(differences: object, *, margin: float, alpha: float = 0.05) -> Equivalence:
    """TOST over seeds: per-seed differences (S >= 2) are equivalent to 0 within ``margin`` when both one-sided t
    tests (mean > -margin, mean < margin) reject at ``alpha``."""
    d = _values("differences", differences)
    m, alpha = _margin(margin), _validate.level(alpha, "alpha")
    mean = float(d.mean())
    if np.all(d == d[0]):
        p = 0.0 if abs(mean) < m else 1.0
        return Equivalence(p <= alpha, m, alpha, mean, mean, mean, p, "TOST, t over seeds")
    p_low = float(stats.ttest_1samp(d, -m, alternative="greater").pvalue)
    p_high = float(stats.ttest_1samp(d, m, alternative="less").pvalue)
    ci = stats.ttest_1samp(d, 0.0).confidence_interval(confidence_level=1 - 2 * alpha)
    p = max(p_low, p_high)
    return Equivalence(p <= alpha, m, alpha, mean, float(ci.low), float(ci.high), p, "TOST, t over seeds")


def tost_paired_counts(counts: PairedCounts, *, margin: float, alpha: float = 0.05) -> Equivalence:
    """TOST for paired episodes: equivalent when the ``1 - 2 alpha`` Newcombe interval of ``p_a - p_b`` lies inside
    ``(-margin, margin)`` (each bound is a one-sided test at ``alpha``)."""
    m, alpha = _margin(margin), _validate.level(alpha, "alpha")
    ci = paired_difference_ci(counts, level=1 - 2 * alpha)
    ok = -m < ci.low and ci.high < m
    return Equivalence(ok, m, alpha, ci.estimate, ci.low, ci.high, None, "TOST, Newcombe paired interval")
