"""Verdicts come from the valid test for the design that ran (issue 18 item 3)."""

from __future__ import annotations

from pathlib import Path

from lerobot_embodied_eval import report


def _cmp(p: float, d: float) -> dict:
    return {"policy_a": "dagger", "policy_b": "bc", "difference": d, "difference_low": d - 0.1,
            "difference_high": d + 0.1, "primary_test": "mcnemar", "p_primary": p, "p_holm": p}  # fmt: skip


def test_fixed_n_design_uses_the_holm_p():
    assert report.decide(_cmp(0.01, 0.2), 0.95) == {"significant": True, "better": "dagger", "basis": "fixed_n",
                                                     "p": 0.01}  # fmt: skip
    assert not report.decide(_cmp(0.2, 0.2), 0.95)["significant"]
    assert report.verdict(_cmp(0.01, -0.2), 0.95).startswith("bc is better than dagger")


def test_sequential_design_uses_the_sequential_decision():
    seq = {"decision": "no_difference", "n_pairs": 40}
    dec = report.decide(_cmp(0.01, 0.2), 0.95, seq)
    assert dec["basis"] == "sequential" and not dec["significant"] and dec["better"] is None
    text = report.verdict(_cmp(0.01, 0.2), 0.95, seq)
    assert text.startswith("No significant difference") and "sequential test: no_difference after 40" in text
    assert "reference only" in text
    win = report.verdict(_cmp(0.3, -0.1), 0.95, {"decision": "b_better", "n_pairs": 12})
    assert win.startswith("bc is better than dagger")


def test_report_md_verdict_follows_the_sequential_test(tmp_path):
    an = report.Analysis(level=0.95, method="wilson", comparisons=[{**_cmp(0.01, 0.2), "task": "t", "design": "paired",
                                                                   "p_bh": 0.01}])  # fmt: skip
    an.sequential = {"test": {"decision": "futility", "n_pairs": 20, "discordant": 5, "s": 1},
                     "design": {"max_discordant": 30, "alpha": 0.05, "spending": "obrien_fleming",
                                "exact_type1": 0.04, "achieved_power": 0.8, "theta1": 0.75,
                                "efficacy": [30] * 30, "futility": [-1] * 30}}  # fmt: skip
    md = report.write_report(an, tmp_path)["markdown"]
    text = Path(md).read_text()
    assert "- No significant difference between dagger and bc" in text
