"""``bench/run_all.py`` (make bench): every bench script is covered, the generated section replaces only itself."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"


@pytest.fixture(scope="module")
def run_all():
    spec = importlib.util.spec_from_file_location("bench_run_all", BENCH / "run_all.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_every_bench_script_but_itself_runs(run_all):
    scripts = {b.script for b in run_all.benches()}
    expected = {p.name for p in BENCH.glob("*.py") if p.name != "run_all.py" and not p.name.startswith("_")}
    assert scripts == expected


def test_section_is_inserted_under_the_title_then_replaced_and_history_kept(run_all):
    history = "# Benchmark results\n\n## rh_diffusion\n\nhand-written numbers\n"
    first = run_all.write_section(history, f"{run_all.BEGIN}\nrun one\n{run_all.END}\n")
    assert first.startswith("# Benchmark results\n\n" + run_all.BEGIN)
    assert first.rstrip().endswith("hand-written numbers")
    second = run_all.write_section(first, f"{run_all.BEGIN}\nrun two\n{run_all.END}\n")
    assert "run two" in second and "run one" not in second
    assert second.count(run_all.BEGIN) == 1 and second.count("hand-written numbers") == 1


def test_rows_are_oriented_so_that_above_one_means_ours_is_better(run_all, tmp_path):
    env = tmp_path / "env.json"
    env.write_text(
        json.dumps(
            {
                "rows": [
                    {
                        "task": "FetchPush-v4",
                        "suite_steps_per_s": 900.0,
                        "raw_steps_per_s": 1000.0,
                        "raw_over_suite": 1000 / 900,
                        "baseline": "gymnasium-robotics gym.make",
                    }
                ]
            }
        )
    )
    (row,) = run_all._env_rows(env)
    assert row.ratio == pytest.approx(0.9)
    tok = tmp_path / "tok.json"
    base = {"tokens_per_chunk": 64.0, "mean_abs_error_all": 0.002, "encode_decode_values_per_s": 1e7}
    tok.write_text(
        json.dumps(
            {
                "tokenizers": [
                    {"name": "uniform256", **base},
                    {
                        "name": "rvq",
                        "tokens_per_chunk": 16.0,
                        "mean_abs_error_all": 0.01,
                        "encode_decode_values_per_s": 1e6,
                    },
                ]
            }
        )
    )
    rows = {r.measure.split(",")[0]: r.ratio for r in run_all._tok_rows(tok)}
    assert rows["tokens per chunk"] == pytest.approx(4.0)  # 4x fewer tokens: better
    assert rows["held-out mean abs error"] == pytest.approx(0.2)  # 5x the error: worse
    assert rows["encode+decode values/s"] == pytest.approx(0.1)
