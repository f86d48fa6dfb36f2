"""PNG plots with matplotlib's Agg backend (no display needed); each function returns the path it wrote."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def forest_plot(
    labels: Sequence[str],
    estimates: Sequence[float],
    lows: Sequence[float],
    highs: Sequence[float],
    path: str | Path,
    *,
    title: str = "Success rate with confidence intervals",
    xlabel: str = "success rate",
    reference: float | None = None,
    floors: Sequence[float | None] | None = None,
) -> str:
    """Forest plot: one row per label, point estimate with a horizontal interval bar.

    Data contract: four equal-length sequences (K,); ``reference`` draws a vertical line (0 for differences);
    ``floors`` (K,), optional: each row's do-nothing success floor, drawn as a gray line across that row where it is
    known (``None`` where it is not).
    """
    if not (len(labels) == len(estimates) == len(lows) == len(highs)) or not labels:
        raise ValueError("forest_plot needs equal, non-empty sequences of labels, estimates, lows and highs.")
    plt = _plt()
    k = len(labels)
    fig, ax = plt.subplots(figsize=(6.4, 0.5 * k + 1.4))
    ys = list(range(k))[::-1]
    for y, e, lo, hi in zip(ys, estimates, lows, highs):
        ax.plot([lo, hi], [y, y], color="tab:blue", lw=2)
        ax.plot([e], [y], "o", color="tab:blue")
    if reference is not None:
        ax.axvline(reference, color="gray", ls="--", lw=1)
    if floors is not None:
        if len(floors) != k:
            raise ValueError(f"forest_plot: floors needs one entry per label ({k}). Got {len(floors)}.")
        drawn = False
        for y, f in zip(ys, floors):
            if f is not None:
                ax.plot([f, f], [y - 0.4, y + 0.4], color="dimgray", lw=2, ls=":",
                        label=None if drawn else "do-nothing floor")  # fmt: skip
                drawn = True
        if drawn:
            ax.legend(loc="best", fontsize="small")
    ax.set_yticks(ys)
    ax.set_yticklabels(list(labels))
    ax.set_xlabel(xlabel)
    ax.set_title(title)
    ax.set_ylim(-0.7, k - 0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return str(path)


def sequential_plot(test_dict: dict, design_dict: dict, path: str | Path, *, title: str | None = None) -> str:
    """The sequential path ``S_d = #A-only - #B-only`` against the efficacy and futility boundaries.

    Args:
        test_dict: :meth:`SequentialTest.to_dict` (``path`` = list of ``[n_pairs, d, s]``).
        design_dict: :meth:`SequentialDesign.to_dict` (``efficacy``, ``futility`` per look d = 0..M).
    """
    import numpy as np

    plt = _plt()
    eff = np.asarray(design_dict["efficacy"], dtype=float)
    fut = np.asarray(design_dict["futility"], dtype=float)
    m = len(eff) - 1
    d = np.arange(m + 1)
    eff_plot = np.where(eff <= d, eff, np.nan)
    fut_plot = np.where(fut >= 0, fut, np.nan)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(d, eff_plot, color="tab:red", lw=1, label="efficacy (A better)")
    ax.plot(d, -eff_plot, color="tab:red", lw=1, ls="-.", label="efficacy (B better)")
    ax.fill_between(d, -fut_plot, fut_plot, color="tab:gray", alpha=0.3, step="mid", label="futility band")
    pts = test_dict.get("path", [])
    xs = [0] + [p[1] for p in pts]
    ys = [0] + [p[2] for p in pts]
    ax.step(xs, ys, where="post", color="tab:blue", lw=2, label=f"observed ({test_dict.get('decision')})")
    ax.axhline(0, color="black", lw=0.5)
    ax.set_xlabel("discordant pairs d")
    ax.set_ylabel("S = #(A only) - #(B only)")
    ax.set_title(title or "Sequential test path")
    ax.set_xlim(0, max(m, xs[-1]) + 1)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return str(path)


def plot_sample_size_curve(
    p1: float,
    p2_grid: Sequence[float],
    independent: Sequence[int],
    paired: Sequence[int] | None,
    path: str | Path,
    *,
    alpha: float,
    power: float,
) -> str:
    """Trials per arm (log scale) against ``p2`` for a fixed ``p1``; see :func:`planning.plot_sample_size`."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.semilogy(p2_grid, independent, ".-", label="independent arms (z-test)")
    if paired is not None:
        ax.semilogy(p2_grid, paired, ".-", label="paired seeds (McNemar)")
    ax.axvline(p1, color="gray", ls="--", lw=1)
    ax.set_xlabel("p2 (other arm's success rate)")
    ax.set_ylabel("trials per arm")
    ax.set_title(f"Trials per arm to detect p1={p1:g} vs p2 (alpha={alpha:g}, power={power:g})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return str(path)
