"""Texts that state what the code does or what the suite measured (issue 18 item 9)."""

from __future__ import annotations

import ast
from pathlib import Path

import lerobot_embodied.experiments as experiments
import lerobot_embodied.experiments.randomization as randomization

ROOT = Path(__file__).resolve().parents[1]


def test_experiment_texts_do_not_state_the_refuted_randomization_claim():
    # the randomization finding (docs/notes/bench-findings.md): "The claim ... is not reproduced here."
    assert "not reproduced here" in (ROOT / "docs" / "notes" / "bench-findings.md").read_text()
    for doc in (experiments.__doc__, randomization.__doc__):
        assert "trades peak success for a bounded worst case" not in doc
        assert "not reproduce" in doc


def test_bench_dagger_docstring_matches_its_warm_start_default():
    tree = ast.parse((ROOT / "bench" / "dagger.py").read_text())
    doc = ast.get_docstring(tree)
    default = next(
        kw.value.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and node.args and getattr(node.args[0], "value", None) == "--warm-start"
        for kw in node.keywords
        if kw.arg == "default"
    )
    assert default is False and "retrained from scratch" in doc and "warm-started," not in doc
