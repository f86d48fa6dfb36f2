"""Stratified bootstrap intervals for continuous metrics (returns, partial credit) across runs and tasks.

Data contract: ``scores`` is a matrix of size (num_runs x num_tasks) (``R x T``; a 1-D array is one task),
finite floats. Aggregates follow rliable's conventions (Agarwal et al., NeurIPS 2021):
``mean`` = mean of per-task means, ``median`` = median of per-task means, ``iqm`` = 25%-trimmed mean of all
``R * T`` scores. Resampling draws runs with replacement **within each task** (stratified), from an explicit
``numpy.random.Generator``; nothing touches global RNG state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from . import _validate


def aggregate_mean(scores: np.ndarray) -> np.ndarray:
    """Mean of per-task means; ``scores`` (..., R, T) -> (...)."""
    return scores.mean(axis=-2).mean(axis=-1)


def aggregate_median(scores: np.ndarray) -> np.ndarray:
    """Median of per-task means; ``scores`` (..., R, T) -> (...)."""
    return np.median(scores.mean(axis=-2), axis=-1)


def aggregate_iqm(scores: np.ndarray) -> np.ndarray:
    """Interquartile mean (25% trimmed mean) of all runs x tasks; ``scores`` (..., R, T) -> (...)."""
    flat = scores.reshape(*scores.shape[:-2], -1)
    return stats.trim_mean(flat, 0.25, axis=-1)


STATISTICS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "mean": aggregate_mean,
    "median": aggregate_median,
    "iqm": aggregate_iqm,
}


@dataclass(frozen=True)
class BootstrapInterval:
    """``estimate`` with ``[low, high]`` from ``n_resamples`` stratified resamples (``method``, ``level``)."""

    estimate: float
    low: float
    high: float
    statistic: str
    method: str
    level: float
    n_resamples: int

    def to_dict(self) -> dict:
        return asdict(self)


def _scores(scores: object) -> np.ndarray:
    x = np.asarray(scores, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 2 or x.shape[1] < 1:
        raise ValueError(
            f"`scores` must be a (num_runs x num_tasks) matrix with at least 2 runs. Got shape {x.shape}."
        )
    if not np.isfinite(x).all():
        raise ValueError("`scores` must be finite; found NaN or inf.")
    return x


def stratified_bootstrap_ci(
    scores: object,
    *,
    statistic: str = "iqm",
    method: str = "percentile",
    level: float = 0.95,
    n_resamples: int = 2000,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
) -> BootstrapInterval:
    """Bootstrap confidence interval for an aggregate of a (num_runs x num_tasks) score matrix.

    Args:
        scores: ``R x T`` matrix (or length-R vector for one task).
        statistic: ``mean``, ``median`` or ``iqm``.
        method: ``percentile`` or ``bca`` (bias-corrected and accelerated; acceleration from the
            leave-one-run-out jackknife).
        level: two-sided confidence level in (0, 1).
        n_resamples: bootstrap resamples B.
        seed, rng: the randomness; ``rng`` wins when both are given. Same seed -> same interval.
    """
    x = _scores(scores)
    level = _validate.level(level)
    n_resamples = _validate.count("n_resamples", n_resamples, allow_zero=False)
    if statistic not in STATISTICS:
        raise ValueError(f"`statistic` must be one of {sorted(STATISTICS)}. Got {statistic!r}.")
    if method not in ("percentile", "bca"):
        raise ValueError(f"`method` must be 'percentile' or 'bca'. Got {method!r}.")
    fn = STATISTICS[statistic]
    rng = rng if rng is not None else np.random.default_rng(seed)
    r, t = x.shape
    est = float(fn(x))
    boots = np.empty(n_resamples)
    chunk = max(1, 4_000_000 // (r * t))
    for start in range(0, n_resamples, chunk):
        k = min(chunk, n_resamples - start)
        idx = rng.integers(0, r, size=(k, r, t))  # (B, R, T): run index per task
        boots[start : start + k] = fn(x[idx, np.arange(t)])
    alpha = 1.0 - level
    q_lo, q_hi = alpha / 2.0, 1.0 - alpha / 2.0
    if method == "bca":
        prop = (np.sum(boots < est) + 0.5 * np.sum(boots == est)) / n_resamples
        z0 = stats.norm.ppf(np.clip(prop, 1.0 / (2 * n_resamples), 1 - 1.0 / (2 * n_resamples)))
        jack = np.array([fn(np.delete(x, i, axis=0)) for i in range(r)])
        diff = jack.mean() - jack
        den = 6.0 * (np.sum(diff**2) ** 1.5)
        a = float(np.sum(diff**3) / den) if den > 0 else 0.0
        za = stats.norm.ppf([q_lo, q_hi])
        q_lo, q_hi = stats.norm.cdf(z0 + (z0 + za) / (1.0 - a * (z0 + za)))
    low, high = np.quantile(boots, [q_lo, q_hi])
    return BootstrapInterval(est, float(low), float(high), statistic, method, level, n_resamples)
