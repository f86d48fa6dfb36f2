"""bench/action_tokenizers.py rewrites only its own ``## tokenizers`` section of bench/RESULTS.md."""

from __future__ import annotations

import importlib.util
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "bench" / "action_tokenizers.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_tokenizers", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_replace_section_keeps_the_other_sections():
    b = _bench()
    text = "# Benchmark results\n\n## rh_diffusion\n\nA\n\n## tokenizers\n\nold\n\n## zeta\n\nZ\n"
    new = b.replace_section(text, "## tokenizers\n\nnew\n")
    assert new == "# Benchmark results\n\n## rh_diffusion\n\nA\n\n## tokenizers\n\nnew\n\n## zeta\n\nZ\n"
    appended = b.replace_section("# Benchmark results\n\n## rh_diffusion\n\nA\n", "## tokenizers\n\nnew\n")
    assert appended == "# Benchmark results\n\n## rh_diffusion\n\nA\n\n## tokenizers\n\nnew\n"
    assert b.replace_section(appended, "## tokenizers\n\nnewer\n").count("## tokenizers") == 1
