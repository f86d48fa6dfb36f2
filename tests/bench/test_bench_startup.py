"""``bench/startup.py``: the importtime aggregation and the results block, on known inputs (no processes timed)."""

from __future__ import annotations

LOG = """import time: self [us] | cumulative | imported package
import time:       100 |        100 |   scipy._lib
import time:    400000 |     400100 | scipy.stats
import time:      2000 |       2000 |     torch._C
import time:   1500000 |    1502000 |   torch
import time:     50000 |    1552000 | lerobot.policies
"""


def test_import_self_time_is_summed_per_top_level_package(load_bench):
    bench = load_bench("startup")
    got = bench.self_time_by_package(LOG)
    assert list(got) == ["torch", "scipy", "lerobot"]  # largest first
    assert got["torch"] == 1.502 and got["scipy"] == 0.4001 and got["lerobot"] == 0.05


def test_results_block_states_each_target_and_the_evidence(load_bench):
    bench = load_bench("startup")
    report = {
        "rows": {"lerobot info": {"median_s": 3.4}, "lerobot stats ci 42 50": {"median_s": 0.9},
                 "import scipy.stats (SciPy)": {"median_s": 0.7}},
        "evidence": {"lerobot info": {"torch": 1.5, "lerobot": 0.05}},
        "load_1min": [1.0, 1.4], "repeats": 5, "date": "2026-12-21 00:00 UTC",
    }  # fmt: skip
    text = bench.results_text(report, "python bench/startup.py")
    assert "| `lerobot info` | 3.40 | <= 3 s: not met |" in text
    assert "| `lerobot stats ci 42 50` | 0.90 | <= 1 s: met |" in text
    assert "| `import scipy.stats (SciPy)` | 0.70 |  |" in text
    assert "1-min load 1.0-1.4" in text and "- `lerobot info`: torch 1.50, lerobot 0.05" in text
