"""studies/camera_probe.py: the targets it reads per task, its probe on a learnable map, and a tiny end-to-end run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

STUDY = Path(__file__).resolve().parents[2] / "studies" / "camera_probe.py"


@pytest.fixture(autouse=True)
def _egl(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))


def test_push_targets_are_the_block_then_the_goal_on_the_table(load_bench):
    study = load_bench("camera_probe")
    assert study.target_names("FetchReach-v4") == ["goal_x", "goal_y", "goal_z"]
    assert study.target_names("FetchPush-v4") == [
        "block_x",
        "block_y",
        "block_z",
        "goal_x",
        "goal_y",
        "goal_z",
    ]
    images, targets = study.render_first_frames(("front", "side"), 32, [0, 1, 2], task="FetchPush-v4")
    assert images.shape == (3, 2, 3, 32, 32) and images.dtype == np.uint8 and targets.shape == (3, 6)
    # Push: block and goal both lie on the table (z ~ 0.42 m), their x / y vary with the seed and differ
    assert np.all(np.abs(targets[:, [2, 5]] - 0.425) < 0.02), targets
    assert np.ptp(targets[:, 0]) > 1e-3 and np.abs(targets[:, :2] - targets[:, 3:5]).max() > 1e-2


def test_the_probe_reads_a_position_drawn_into_the_image(load_bench):
    """A bright dot at a known (row, col) per camera: the trained probe reads it far better than the mean does."""
    study = load_bench("camera_probe")
    rng = np.random.default_rng(0)
    n, size = 320, 16
    pos = rng.uniform(0.2, 0.8, (n, 2)).astype(np.float32)  # (N, 2) in image fractions
    x = np.zeros((n, 1, 3, size, size), np.uint8)
    for i, (r, c) in enumerate((pos * size).astype(int)):
        x[i, 0, :, r, c] = 255
    res = study.train_probe(x[:256], pos[:256], x[256:], pos[256:], shared=True, epochs=40)
    baseline = np.abs(pos[256:] - pos[:256].mean(0)).mean(0) * 100  # "cm" of the predict-the-mean readout
    assert len(res["mae_cm"]) == 2 and all(m < 0.6 * b for m, b in zip(res["mae_cm"], baseline, strict=True))


def test_tiny_push_run_writes_one_row_per_set_with_six_targets(tmp_path):
    out = tmp_path / "probe.json"
    subprocess.run(
        [sys.executable, str(STUDY), "--task", "FetchPush-v4", "--sets", "front", "front,side", "--sizes", "32",
         "--train", "6", "--test", "3", "--epochs", "1", "--cache", str(tmp_path / "cache"), "--json", str(out)],
        check=True, capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    rows = json.loads(out.read_text())["rows"]
    assert [r["cameras"] for r in rows] == [["front"], ["front", "side"]]
    assert all(r["task"] == "FetchPush-v4" and len(r["mae_cm"]) == 6 == len(r["targets"]) for r in rows)
    assert all(np.isfinite(r["mae_cm"]).all() for r in rows)
