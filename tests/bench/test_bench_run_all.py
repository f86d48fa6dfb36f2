"""``bench/run_all.py`` (make bench): every bench script is covered, the rows are oriented (the writer: test_bench_results_writer.py)."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"


@pytest.fixture(scope="module")
def run_all():
    spec = importlib.util.spec_from_file_location("bench_run_all", BENCH / "run_all.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_every_bench_script_but_itself_runs(run_all):
    """Every script runs, except those listed in SEPARATE with a reason (they set up their own environment)."""
    scripts = {b.script for b in run_all.benches()}
    expected = {p.name for p in BENCH.glob("*.py") if p.name != "run_all.py" and not p.name.startswith("_")}
    assert set(run_all.SEPARATE) <= expected and all(run_all.SEPARATE.values())
    assert scripts == expected - set(run_all.SEPARATE)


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


def test_every_parser_reads_the_json_its_script_writes(run_all, tmp_path):
    docs = {
        "success": {"budget_s": 90.0, "episodes": 50, "eval_episodes": 50, "threads": 2, "mcnemar_p": 0.125,
                    "floor": 5,
                    "policies": {"rh_diffusion": {"steps": 6000, "step_s": 0.025, "successes": 11, "trials": 50,
                                                  "beyond_floor": 6},
                                 "diffusion down_dims=[64,128,256]": {"steps": 1293, "step_s": 0.116,
                                                                      "successes": 7, "trials": 50,
                                                                      "beyond_floor": 2}}},
        "data": {"episodes": 50, "batch": 64, "steps": [20, 120], "threads": 2, "ratio": 9.2,
                 "fast_data": {"samples_per_s": 2054.7, "t1": 16.4, "t2": 19.5},
                 "lerobot_train": {"samples_per_s": 223.8, "t1": 24.4, "t2": 53.0}},
        "dagger": {"dagger": [{"success_rate": 0.1, "ci_low": 0.04, "ci_high": 0.21, "eval_episodes": 50,
                               "expert_labels_total": 2000}],
                   "bc": [{"success_rate": 0.12, "ci_low": 0.06, "ci_high": 0.24, "eval_episodes": 50,
                           "expert_labels_total": 2000}]},
        "generic": {"rows": [{"measure": "m", "ours": "1 ms", "reference": "2 ms", "ratio": 2.0, "note": "n"}]},
    }  # fmt: skip
    paths = {}
    for name, doc in docs.items():
        paths[name] = tmp_path / f"{name}.json"
        paths[name].write_text(json.dumps(doc))
    (success,) = run_all._success_rows(paths["success"])
    assert success.ratio == pytest.approx(11 / 7) and "McNemar exact p = 0.125" in success.note
    assert "floor 5/50, beyond 6/45" in success.ours and "floor 5/50, beyond 2/45" in success.reference
    (data,) = run_all._data_rows(paths["data"])
    assert data.ratio == pytest.approx(9.2)
    dagger, imitation = run_all._dagger_rows(paths["dagger"])
    assert dagger.ratio == pytest.approx(0.1 / 0.12) and "overlap" in dagger.note
    assert imitation.ratio is None and "cannot be installed beside lerobot 0.6.1" in imitation.note
    assert "dagger_imitation.py" in imitation.note
    assert "dagger_imitation.py" not in {b.script for b in run_all.benches()}  # it installs its own venv
    (generic,) = run_all._generic_rows("tok_vla")(paths["generic"])
    assert (generic.bench, generic.ratio) == ("tok_vla", 2.0)
