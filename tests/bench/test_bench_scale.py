"""``bench/scale.py``: the results block from a run's JSON (no Ray, no processes), written by the one writer."""

from __future__ import annotations

DOC = {
    "command": "python bench/scale.py --episodes 40", "date": "2026-12-21 01:00 UTC", "cpus": 2, "load": [0.4, 1.1],
    "loads": {"serial": [0.4], "workers=1": [0.6], "workers=2": [0.9]}, "episodes": 40, "task": "FetchPush-v4",
    "rounds": 1, "success": "39/40", "worker_niceness": 0, "same_records": True,
    "episodes_per_s": {"serial": 1.4, "workers=1": 1.2, "workers=2": 2.2},
    "startup_s": {"serial": 0.5, "workers=1": 20.0, "workers=2": 30.0},
    "process_s": {"serial": 40.0, "workers=1": 60.0, "workers=2": 50.0},
    "speedup_2_over_1": 1.83, "speedups": [1.83], "ray1_over_serial": 0.86, "host_parallelism": [1.95],
}  # fmt: skip


def test_block_states_the_ratio_against_the_target_and_the_load(load_bench, tmp_path):
    scale = load_bench("scale")
    text = scale.render([DOC])
    assert "workers=2 over workers=1: **1.83x** (per round: 1.83); meets the 1.6x target" in text
    assert "| workers=2 | 2.200 | 30.0 | 50.0 |" in text and "1-min load 0.40 at the start" in text
    assert "identical seed by seed" in text and "1.95x one process's throughput" in text
    assert "misses the 1.6x target" in scale.render([{**DOC, "speedup_2_over_1": 0.82, "speedups": [0.82]}])
    results = tmp_path / "RESULTS.md"
    results.write_text("# Benchmark results\n\nkept\n")
    scale.write_results_block(scale.SECTION, scale.COMMAND, text, path=results)
    out = results.read_text()
    assert "kept" in out and out.count("<!-- BEGIN scale:") == 1 and "<!-- END scale -->" in out
