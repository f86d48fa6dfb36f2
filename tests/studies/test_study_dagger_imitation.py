"""studies/dagger_imitation.py's pieces that run without its separate imitation venv (nothing is installed here)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO / "studies" / "dagger_imitation.py"


def test_fetch_expert_loads_without_lerobot():
    """The imitation venv has no lerobot: fetch.py must load from its file with every lerobot import blocked."""
    code = f"""
import importlib.util, sys
import numpy as np
sys.modules["lerobot"] = None  # any `import lerobot...` now raises ImportError
spec = importlib.util.spec_from_file_location("bench_mod", {str(BENCH)!r})
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)
fetch = bench.load_fetch_module()
assert fetch.__file__ == str(bench.FETCH_PKG_DIR / "fetch.py"), fetch.__file__
assert not any(m == "lerobot" or m.startswith("lerobot.") for m in sys.modules if sys.modules[m] is not None)
agent = np.zeros(10, np.float32); agent[:3] = [1.30, 0.75, 0.50]
a = fetch.fetch_expert_action("FetchReach-v4", agent, np.array([1.32, 0.75, 0.50], np.float32))
print(" ".join(f"{{x:.6f}}" for x in a))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    # 2 cm towards +x in 5 cm action units
    np.testing.assert_allclose([float(x) for x in out.stdout.split()], [0.4, 0.0, 0.0, 0.0], atol=1e-5)


@pytest.mark.parametrize(("k", "n"), [(0, 50), (9, 50), (25, 50), (50, 50), (3, 7)])
def test_wilson_matches_eval_harness(k, n, load_bench):
    from lerobot_embodied_eval.intervals import wilson_bounds

    np.testing.assert_allclose(load_bench("dagger_imitation").wilson(k, n), wilson_bounds(k, n), atol=1e-9)


def _run_json(successes: list[int], floor: int = 4) -> dict:
    return {
        "zero_action_successes": floor,
        "settings": {"eval_episodes": 50},
        "records": [
            {"round": i, "expert_labels_total": 200 * (i + 1), "successes": k, "eval_episodes": 50}
            for i, k in enumerate(successes)
        ],
    }


def test_seed_summary_means_and_bands(load_bench):
    bench = load_bench("dagger_imitation")
    by_arm = {
        "dagger": {0: _run_json([10, 20]), 1: _run_json([20, 30]), 2: _run_json([30, 40])},
        "bc": {0: _run_json([10, 15]), 1: _run_json([20, 25]), 2: _run_json([30, 35])},
    }
    by_arm["bc"][1]["zero_action_successes"] = 6  # each seed's own evaluation seeds: its own floor
    summary = bench.summarize_seeds(by_arm)
    dagger = summary["dagger"]
    assert [p["labels"] for p in dagger] == [200, 400]
    np.testing.assert_allclose([p["mean"] for p in dagger], [0.4, 0.6])
    assert dagger[1]["per_seed"] == [0.4, 0.6, 0.8]
    # t over 3 seeds: 0.6 +- 4.303 * 0.2 / sqrt(3) (wider than the seeds' own range, as a t interval of 3 is)
    assert (dagger[1]["low"], dagger[1]["high"]) == pytest.approx((0.103172, 1.0), abs=1e-6)
    assert (
        summary["floor"] == 4 and summary["eval_episodes"] == 50 and summary["floors"] == {0: 4, 1: 6, 2: 4}
    )
    table = bench.seeds_markdown("FetchPush", summary)
    assert "| 400 | 0.60 [0.10, 1.00]" in table and "3 training seeds" in table and "s1 6/50" in table


def test_each_training_seed_draws_its_own_seeds_and_repeats_are_refused(load_bench):
    import argparse

    bench = load_bench("dagger_imitation")
    assert bench.round_seeds(0, 0, 2) == [0, 1] and bench.round_seeds(2, 1, 2) == [20_100_000, 20_100_001]
    bench.check_seed_ranges(argparse.Namespace(seeds=[0, 1, 2], rounds=3, eval_episodes=50))
    with pytest.raises(SystemExit, match="repeats training seed 1"):
        bench.check_seed_ranges(argparse.Namespace(seeds=[0, 1, 1], rounds=3, eval_episodes=50))
    with pytest.raises(SystemExit, match="round 10 would collect on the evaluation seeds"):
        bench.check_seed_ranges(argparse.Namespace(seeds=[0, 1], rounds=10, eval_episodes=50))


def test_seed_runs_override_seed_out_and_beta(load_bench, tmp_path):
    bench = load_bench("dagger_imitation")
    import argparse

    args = argparse.Namespace(seeds=[0, 3], bc=True, out=str(tmp_path))
    runs = bench.seed_runs(args)
    assert [(arm, s) for arm, s, _, _ in runs] == [("dagger", 0), ("dagger", 3), ("bc", 0), ("bc", 3)]
    _, _, out, extra = runs[3]
    assert out == tmp_path / "bc_seed3"
    assert extra == ["--seed", "3", "--out", str(tmp_path / "bc_seed3"), "--beta-decay", "1"]


def test_beside_ours_puts_both_studies_per_label_budget_with_t_bands(load_bench):
    from lerobot_embodied_eval.replicates import t_interval

    bench = load_bench("dagger_imitation")

    def row(arm, seed, labels, k):
        outcomes = [True] * k + [False] * (10 - k)
        return {"arm": arm, "seed": seed, "labels": labels, "episodes": labels // 50, "successes": outcomes,
                "perturbed": outcomes, "floor": 0, "perturbed_floor": 0}  # fmt: skip

    ours = {"rows": [row("dagger", 0, 200, 2), row("dagger", 1, 200, 4), row("dagger", 0, 400, 5),
                     row("dagger", 1, 400, 7), row("bc", 0, 400, 6), row("bc", 1, 400, 8),
                     row("bc", 0, 5000, 9), row("bc", 1, 5000, 9)]}  # fmt: skip
    imitation = {"dagger": [{"labels": 200, "mean": 0.5, "low": 0.4, "high": 0.6}], "bc": []}
    curves = bench.ours_curves(ours)
    assert [p["labels"] for p in curves["dagger"]] == [200, 400] and curves["bc"][0]["per_seed"] == [0.6, 0.8]
    band = t_interval([0.2, 0.4])
    assert curves["dagger"][0]["low"] == pytest.approx(max(0.0, band.low))
    table = bench.beside_ours_markdown(imitation, ours).splitlines()
    assert table[0] == "| expert labels | ours: DAgger | imitation: DAgger | ours: BC | imitation: BC |"
    assert table[2].startswith("| 200 | 0.30 [") and table[2].endswith("| 0.50 [0.40, 0.60] | - | - |")
    assert table[3].startswith("| 400 | 0.60 [") and "| 0.70 [" in table[3]
    assert len(table) == 4  # budgets above 1800 labels (BC's plateau runs) are left out
