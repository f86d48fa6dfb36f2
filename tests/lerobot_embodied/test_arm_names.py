"""Plots and reports name the arms as the user did, and draw the do-nothing floor (issue 18 item 5)."""

from __future__ import annotations

import json

import numpy as np
from lerobot_embodied_eval import report
from lerobot_embodied_eval.plots import forest_plot

from lerobot_embodied import compare


def test_arm_label_uses_the_given_name_else_the_policy_type_and_path(tmp_path):
    ckpt = tmp_path / "pretrained_model"
    ckpt.mkdir()
    (ckpt / "config.json").write_text(json.dumps({"type": "rh_diffusion"}))
    assert compare.arm_label(str(ckpt), "dagger") == "dagger"
    label = compare.arm_label(str(ckpt))
    assert label.startswith("rh_diffusion ") and label.endswith("pretrained_model") and len(label) <= 13 + 48
    assert compare.arm_label("lerobot/some_hub_id") == "lerobot/some_hub_id"


def test_the_report_names_arms_by_name_a_and_name_b(tmp_path):
    args = compare.parse_args(
        ["policy_a=/x/a", "policy_b=/x/b", "env=fetch", "name_a=dagger", "name_b=bc", f"out={tmp_path}"]
    )
    recs = [{"block": i, "seed": 1000 + i, "arm": arm, "success": (i + (arm == "a")) % 2 == 0, "return": 0.0}
            for i in range(6) for arm in "ab"]  # fmt: skip
    an = compare.analyse_records(recs, args, None)
    assert [a["policy"] for a in an.arms] == ["dagger", "bc"]
    assert (an.comparisons[0]["policy_a"], an.comparisons[0]["policy_b"]) == ("dagger", "bc")
    same = compare.parse_args(["policy_a=/x/a", "policy_b=/x/a", "env=fetch"])
    assert compare.arm_labels(same) == ("/x/a (a)", "/x/a (b)")


def test_forest_plot_draws_the_floor_line(tmp_path):
    from PIL import Image

    args = (["dagger / FetchPush-v4", "bc / FetchPush-v4"], [0.3, 0.2], [0.2, 0.1], [0.4, 0.3])
    plain = forest_plot(*args, tmp_path / "plain.png")
    floored = forest_plot(*args, tmp_path / "floor.png", floors=[0.09, 0.09])
    a, b = (np.asarray(Image.open(p).convert("L"), dtype=float) for p in (plain, floored))
    assert a.shape == b.shape and np.abs(a - b).sum() > 0


def test_report_passes_each_arms_floor_to_the_plot(tmp_path, monkeypatch):
    seen = {}

    def fake_forest(labels, est, lo, hi, path, **kw):
        seen.setdefault("calls", []).append(kw.get("floors"))
        return str(path)

    import lerobot_embodied_eval.plots as plots

    monkeypatch.setattr(plots, "forest_plot", fake_forest)
    an = report.Analysis(level=0.95, method="wilson")
    an.arms = [{"policy": "dagger", "task": "FetchPush-v4", "estimate": 0.3, "low": 0.2, "high": 0.4,
                "successes": 3, "trials": 10}]  # fmt: skip
    an.floors = {"FetchPush-v4": {"solved": 1, "trials": 10, "rate": 0.1}}
    report.write_report(an, tmp_path)
    assert seen["calls"][0] == [0.1]
