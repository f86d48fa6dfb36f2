"""Multiple comparisons across tasks or policies: Holm (family-wise error) and Benjamini-Hochberg (FDR).

Data contract: ``pvalues`` is a 1-D sequence of m p-values in [0, 1]; outputs are arrays of shape (m,) in the
input order.
"""

from __future__ import annotations

import numpy as np

from . import _validate


def _pvals(pvalues: object) -> np.ndarray:
    p = np.asarray(pvalues, dtype=float)
    if p.ndim != 1 or p.size == 0:
        raise ValueError(f"`pvalues` must be a non-empty 1-D sequence. Got shape {p.shape}.")
    if not np.all((p >= 0) & (p <= 1)):
        bad = p[~((p >= 0) & (p <= 1))][:3].tolist()
        raise ValueError(f"`pvalues` must lie in [0, 1]. Got values such as {bad}.")
    return p


def holm(pvalues: object, *, alpha: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Holm's step-down adjustment (written here: scipy has none; ``scipy.stats.false_discovery_control`` does
    Benjamini-Hochberg/Yekutieli only, and statsmodels' ``multipletests`` would be a dependency for six lines).

    Returns:
        ``(adjusted, reject)``: adjusted p-values ``max_{j<=i} min(1, (m - j) p_(j))`` in input order (m,),
        and the boolean rejections at family-wise level ``alpha`` (m,).
    """
    p = _pvals(pvalues)
    alpha = _validate.level(alpha, "alpha")
    m = p.size
    order = np.argsort(p, kind="stable")
    adj_sorted = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    adj = np.empty(m)
    adj[order] = adj_sorted
    return adj, adj <= alpha


def benjamini_hochberg(pvalues: object, *, alpha: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Benjamini-Hochberg step-up adjustment (false discovery rate under independence / PRDS).

    Returns:
        ``(adjusted, reject)``: adjusted p-values ``min_{j>=i} min(1, m p_(j) / j)`` in input order (m,), and the
        rejections at FDR level ``alpha`` (m,).
    """
    p = _pvals(pvalues)
    alpha = _validate.level(alpha, "alpha")
    m = p.size
    order = np.argsort(p, kind="stable")
    ranked = p[order] * m / np.arange(1, m + 1)
    adj_sorted = np.minimum(1.0, np.minimum.accumulate(ranked[::-1])[::-1])
    adj = np.empty(m)
    adj[order] = adj_sorted
    return adj, adj <= alpha
