"""bench/dagger.py writes only its own ``### <task>`` subsections under ``## dagger``; other sections are kept."""

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "bench_dagger", Path(__file__).resolve().parents[2] / "bench" / "dagger.py"
)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def test_merge_results_keeps_other_sections_and_replaces_only_its_task():
    text = "# Benchmark results\n\n## rh_diffusion\n\nkeep me\n"
    text = bench.merge_results(text, "### FetchPush-v4\n\npush 1\n", "FetchPush-v4")
    text = bench.merge_results(text, "### FetchReach-v4\n\nreach 1\n", "FetchReach-v4")
    text += "\n## tokenizers\n\nkeep me too\n"
    text = bench.merge_results(text, "### FetchPush-v4\n\npush 2\n", "FetchPush-v4")
    assert "keep me\n" in text and "keep me too" in text
    assert "push 2" in text and "push 1" not in text and "reach 1" in text
    assert text.count("## dagger") == 1 and text.index("## dagger") < text.index("## tokenizers")
