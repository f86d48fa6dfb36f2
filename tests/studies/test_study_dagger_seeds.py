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


def test_seed_curves_average_over_seeds_with_a_t_band():
    rows = _seed_rows("dagger", 4, [0.2, 0.4, 0.6]) + _seed_rows("bc", 4, [0.1, 0.1, 0.1])
    curves = bench.seed_curves(rows)
    p = curves["dagger"]["plain"][0]
    assert p["mean"] == pytest.approx(0.4) and p["per_seed"] == [0.2, 0.4, 0.6]
    # Student t over 3 seeds: 0.4 +- 4.303 * 0.2 / sqrt(3), clipped to [0, 1] (a percentile bootstrap of three means
    # would stay inside [0.2, 0.6]).
    assert p["low"] == 0.0 and p["high"] == pytest.approx(0.896828, abs=1e-6)
    assert p["floors"] == [1, 1, 1]
    assert curves["dagger"]["perturbed"][0]["mean"] == pytest.approx(0.2)  # its own key
    assert curves["bc"]["plain"][0]["low"] == pytest.approx(0.1)  # no spread, no band width


def test_paired_tests_pair_by_seed_and_pool_no_episodes():
    rows = _seed_rows("dagger", 8, [0.9, 0.8, 0.9, 1.0, 0.9]) + _seed_rows("bc", 8, [0.3, 0.2, 0.4, 0.3, 0.2])
    t = bench.paired_tests(rows, 8)
    assert t["n_seeds"] == 5 and t["diff"] == pytest.approx(0.62)
    assert t["t_p"] < 1e-3 and "mcnemar_p" not in t  # 250 pairs from 5 models are not 250 independent pairs
    assert t["low"] < 0.62 < t["high"] and t["h_low"] < 0.62 < t["h_high"] and t["tost"] is False
    same = bench.paired_tests(_seed_rows("dagger", 8, [0.5] * 3) + _seed_rows("bc", 8, [0.5] * 3), 8)
    assert same["t_p"] == 1.0 and same["tost"] is True
    assert bench.paired_tests(rows, 12) is None


def test_holm_over_the_family_of_budgets():
    rows = []
    for eps, (d, b) in {8: ([0.9, 0.8, 0.9, 1.0, 0.9], [0.3, 0.2, 0.4, 0.3, 0.2]),
                        16: ([0.5, 0.6, 0.4, 0.5, 0.6], [0.4, 0.5, 0.5, 0.4, 0.5])}.items():  # fmt: skip
        rows += _seed_rows("dagger", eps, d) + _seed_rows("bc", eps, b)
    tests = {("nominal", e): bench.paired_tests(rows, e) for e in (8, 16)}
    adj = bench.holm_family(tests)
    raw = sorted(t["t_p"] for t in tests.values())
    assert sorted(adj.values()) == pytest.approx([2 * raw[0], max(2 * raw[0], raw[1])])


def test_overlapping_seed_ranges_are_refused(tmp_path):
    base = ["--learner", "mlp", "--out", str(tmp_path / "out")]
    with pytest.raises(SystemExit, match=r"seed ranges overlap: demos \(training seed 1\).*twice"):
        bench.main([*base, "--seeds", "0", "1", "1"])
    with pytest.raises(SystemExit, match="do not fit the 'demos' seed range"):
        bench.main([*base, "--seeds", "0", "1", "--bc-episodes", "2000"])
    with pytest.raises(SystemExit, match="round 10 would collect on the evaluation seeds"):
        bench.main([*base, "--seeds", "0", "1", "--rounds", "10"])
    with pytest.raises(SystemExit, match="training seed 250 has no env-seed block"):
        bench.main([*base, "--seeds", "0", "250"])
    assert not (tmp_path / "out").exists()  # refused before anything ran


def test_study_ranges_are_disjoint_across_training_seeds():
    import argparse

    from lerobot_embodied import seeds

    args = argparse.Namespace(seeds=[0, 1, 2, 3, 4], demo_episodes=4, rounds=8, episodes_per_round=4,
                              eval_episodes=50)  # fmt: skip
    ranges = bench.study_seed_ranges(args, [4, 8, 100])
    seeds.check_disjoint(ranges)  # does not raise
    assert ranges["demos (training seed 1)"] == range(10_000_000, 10_000_100)
    assert ranges["evaluation (training seed 0)"] == range(
        1_000_000, 1_000_050
    )  # seed 0: the seeds used before
    assert ranges["evaluation (training seed 4)"] == range(41_000_000, 41_000_050)


def test_episodes_to_reach_needs_the_mean_and_the_band():
    pts = [
        {"episodes": 4, "mean": 0.95, "low": 0.7},
        {"episodes": 8, "mean": 0.89, "low": 0.85},
        {"episodes": 16, "mean": 0.92, "low": 0.81},
    ]
    assert bench.episodes_to_reach(pts) == 16
    assert bench.episodes_to_reach(pts[:2]) is None


def test_the_shared_seed_five_seed_run_renders_with_t_bands_holm_and_its_seed_caveat(tmp_path, capsys):
    """The 2026-12-20 run (before lerobot_embodied.seeds; kept as ..._shared_seeds.json) says it is not replicates."""
    import shutil

    src = Path(__file__).resolve().parents[2] / "studies" / "dagger_seeds_fetchpush_mlp_shared_seeds.json"
    shutil.copy(src, tmp_path / "summary.json")
    assert bench.main(["--from-summary", str(tmp_path / "summary.json")]) == 0
    text = capsys.readouterr().out
    # The figures: t's [0.35, 0.65] at 1800 labels, not the bootstrap's [0.40, 0.59]; the README's p = 0.047
    # at 800 perturbed labels is 0.373 after Holm over the 10 budgets x conditions.
    assert "| nominal | 36 (1800) | 0.50 [0.35, 0.65] | 0.78 [0.64, 0.92] | -0.28 [-0.52, -0.04] |" in text
    assert "| perturbed | 16 (800) | 0.35 [0.30, 0.40] | 0.25 [0.15, 0.34] | +0.10 [+0.00, +0.21] |" in text
    assert "| 0.0466 | 0.373 | no |" in text
    assert (
        "NOT independent replicates" in text
        and "Differences significant after Holm (family-wise 0.05): none" in text
    )
    assert (tmp_path / "dagger_vs_bc_seeds_mlp.png").read_bytes()[:4] == b"\x89PNG"


def test_the_committed_rerun_is_five_independent_replicates_with_their_own_floors(tmp_path, capsys):
    """The rerun (2026-12-22): every training seed its own seed block, its floor printed, the README's figures."""
    import json
    import shutil

    src = Path(__file__).resolve().parents[2] / "studies" / "dagger_seeds_fetchpush_mlp.json"
    summary = json.loads(src.read_text())
    evals = {r["seed"]: r["eval_seeds"][0] for r in summary["rows"]}
    assert evals == {
        s: 10_000_000 * s + 1_000_000 for s in range(5)
    }  # lerobot_embodied.seeds' evaluation range
    shutil.copy(src, tmp_path / "summary.json")
    assert bench.main(["--from-summary", str(tmp_path / "summary.json")]) == 0
    text = capsys.readouterr().out
    assert "so the seeds are independent replicates" in text and "NOT independent" not in text
    assert "nominal s0 4/50, s1 4/50, s2 2/50, s3 5/50, s4 2/50" in text  # each seed's own do-nothing floor
    assert "| nominal | 36 (1800) | 0.49 [0.36, 0.62] | 0.84 [0.72, 0.96] | -0.35 [-0.53, -0.16] |" in text
    assert "| 0.00658 | 0.0658 | no |" in text and "significant after Holm (family-wise 0.05): none" in text


def test_a_partial_run_says_which_seeds_finished(tmp_path, capsys):
    import json

    rows = _seed_rows("dagger", 8, [0.9, 0.8]) + _seed_rows("bc", 8, [0.3, 0.2])
    for r in rows:
        r["eval_seeds"] = [1_000_000 + 10_000_000 * r["seed"], 10]
    args = json.loads(
        (Path(__file__).resolve().parents[2] / "studies" / "dagger_seeds_fetchpush_mlp.json").read_text()
    )["args"]
    summary = {"args": {**args, "seeds": [0, 1, 2]}, "rows": rows, "seconds": 1.0, "command": "c", "load": [1, 1],
               "when": "now", "complete": False}  # fmt: skip
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    assert bench.main(["--from-summary", str(tmp_path / "summary.json")]) == 0
    text = capsys.readouterr().out
    assert "### FetchPush-v4, mlp, 2 training seeds" in text and "**Partial run**" in text
    assert "independent replicates." in text and "NOT independent" not in text  # each seed its own eval seeds
