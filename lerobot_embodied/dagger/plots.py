"""The DAgger learning curve: success (with its interval) against expert labels spent."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path


def plot_learning_curve(
    records: Sequence[dict],
    path: str | Path,
    *,
    title: str = "DAgger learning curve",
    baseline: Sequence[dict] | None = None,
    baseline_label: str = "behaviour cloning",
    floor: float | None = None,
) -> str:
    """PNG of ``success_rate`` with ``[ci_low, ci_high]`` error bars against the expert labels spent.

    Data contract: ``records`` (and ``baseline``) are ``rounds.json`` records (K,) with keys ``round``,
    ``expert_labels_spent_total`` (else ``expert_labels_total``: records without it, or a BC baseline, where
    every label is stored), ``success_rate``, ``ci_low``, ``ci_high``, optionally ``queries_per_label`` (the axis
    then says it counts expert queries). ``floor``: the do-nothing success rate
    of the evaluation seeds (the share that start solved), drawn as a dashed line. Returns the path written.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    if not records:
        raise ValueError("plot_learning_curve needs at least one round record.")
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    series = [(records, "DAgger", "tab:blue")]
    if baseline:
        series.append((baseline, baseline_label, "tab:orange"))
    for recs, label, color in series:
        x = [r.get("expert_labels_spent_total", r["expert_labels_total"]) for r in recs]
        y = [r["success_rate"] for r in recs]
        lo = [r["success_rate"] - r["ci_low"] for r in recs]
        hi = [r["ci_high"] - r["success_rate"] for r in recs]
        ax.errorbar(x, y, yerr=[lo, hi], marker="o", capsize=3, color=color, label=label)
        if label == "DAgger":
            for r, xi, yi in zip(recs, x, y):
                ax.annotate(f"r{r['round']}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=8)
    if floor is not None:
        ax.axhline(floor, color="gray", linestyle="--", linewidth=1, label=f"do-nothing floor ({floor:.2f})")
    per_label = max(int(r.get("queries_per_label", 1)) for r in records)  # H with labels=expert_plan
    ax.set_xlabel(
        "expert labels spent (queried, stored or not)"
        if per_label == 1
        else f"expert queries spent ({per_label} per label: labels=expert_plan)"
    )
    ax.set_ylabel("success rate (95% Wilson interval)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    from lerobot_embodied.durable import atomic_write

    try:
        atomic_write(path, lambda p: fig.savefig(p, dpi=100, format="png"))
    finally:
        plt.close(fig)
    return str(path)
