"""studies/dagger_seeds.py: the multi-seed curves and tests, and the committed run's figures."""

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "study_dagger_seeds", Path(__file__).resolve().parents[2] / "studies" / "dagger_seeds.py"
)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def _seed_rows(arm, episodes, rates_by_seed, n=10):
    """Rows as run_seeds collects them: seed s succeeds on the first round(rate * n) evaluation episodes."""
    return [
        {
            "arm": arm,
            "seed": s,
            "round": 0,
            "labels": 50 * episodes,
            "episodes": episodes,
            "successes": [j < round(rate * n) for j in range(n)],
            "perturbed": [j < round(rate * n) // 2 for j in range(n)],
            "floor": 1,
            "perturbed_floor": 0,
            "seconds": {},
        }
        for s, rate in enumerate(rates_by_seed)
    ]


def test_seed_curves_average_over_seeds_with_a_band_that_holds_the_mean():
    rows = _seed_rows("dagger", 4, [0.2, 0.4, 0.6]) + _seed_rows("bc", 4, [0.1, 0.1, 0.1])
    curves = bench.seed_curves(rows, n_resamples=500)
    p = curves["dagger"]["plain"][0]
    assert p["mean"] == pytest.approx(0.4) and p["per_seed"] == [0.2, 0.4, 0.6]
    assert 0.2 <= p["low"] <= 0.4 <= p["high"] <= 0.6
    assert curves["dagger"]["perturbed"][0]["mean"] == pytest.approx(0.2)  # its own key
    assert curves["bc"]["plain"][0]["low"] == pytest.approx(0.1)  # no spread, no band width


def test_paired_tests_pair_by_seed_and_count_discordant_episodes():
    rows = _seed_rows("dagger", 8, [0.9, 0.8, 0.9, 1.0, 0.9]) + _seed_rows("bc", 8, [0.3, 0.2, 0.4, 0.3, 0.2])
    t = bench.paired_tests(rows, 8)
    assert t["n_seeds"] == 5 and t["diff"] == pytest.approx(0.62)
    assert t["b"] == 31 and t["c"] == 0  # DAgger-only successes; none the other way
    assert t["t_p"] < 1e-3 and t["mcnemar_p"] < 1e-8
    same = bench.paired_tests(_seed_rows("dagger", 8, [0.5] * 3) + _seed_rows("bc", 8, [0.5] * 3), 8)
    assert same["t_p"] == 1.0 and same["mcnemar_p"] == 1.0
    assert bench.paired_tests(rows, 12) is None


def test_episodes_to_reach_needs_the_mean_and_the_band():
    pts = [
        {"episodes": 4, "mean": 0.95, "low": 0.7},
        {"episodes": 8, "mean": 0.89, "low": 0.85},
        {"episodes": 16, "mean": 0.92, "low": 0.81},
    ]
    assert bench.episodes_to_reach(pts) == 16
    assert bench.episodes_to_reach(pts[:2]) is None


def test_the_committed_five_seed_run_renders_the_figures_the_docs_cite(tmp_path, capsys):
    import shutil

    src = Path(__file__).resolve().parents[2] / "studies" / "dagger_seeds_fetchpush_mlp.json"
    shutil.copy(src, tmp_path / "summary.json")
    assert bench.main(["--from-summary", str(tmp_path / "summary.json")]) == 0
    text = capsys.readouterr().out
    assert "| nominal | 36 (1800) | 0.50 [0.40, 0.59] | 0.78 [0.69, 0.86] | -0.28 | 0.0333 |" in text
    assert (
        "| perturbed | 16 (800) | 0.35 [0.32, 0.38] | 0.25 [0.18, 0.31] | +0.10 | 0.0466 | 0.00667 |" in text
    )
    assert (tmp_path / "dagger_vs_bc_seeds_mlp.png").read_bytes()[:4] == b"\x89PNG"
