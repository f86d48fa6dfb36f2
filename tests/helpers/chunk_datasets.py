"""A tiny synthetic LeRobotDataset of action chunks written with LeRobot's own writer (the tokenizer tests' data;
the root conftest's ``tiny_dataset`` / ``no_action_dataset`` fixtures)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_dataset(
    root: Path,
    *,
    episodes: int = 6,
    length: int = 40,
    action_dim: int = 4,
    with_action: bool = True,
    seed: int = 0,
) -> Path:
    """A LeRobotDataset of smooth Fetch-like actions in [-1, 1] (last dim a +-1 gripper), one episode each."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    key = "action" if with_action else "command"
    features = {
        key: {"dtype": "float32", "shape": (action_dim,), "names": [f"a{i}" for i in range(action_dim)]},
        "observation.state": {"dtype": "float32", "shape": (2,), "names": ["s0", "s1"]},
    }
    ds = LeRobotDataset.create(
        repo_id="local/tok_test", fps=25, root=root, features=features, use_videos=False
    )
    rng = np.random.default_rng(seed)
    for e in range(episodes):
        t = np.arange(length)[:, None]
        freq = rng.uniform(0.05, 0.2, size=(1, action_dim))
        phase = rng.uniform(0, 2 * np.pi, size=(1, action_dim))
        act = np.clip(1.3 * np.sin(freq * t + phase) * np.exp(-t / 60), -1, 1)
        act[:, -1] = np.where(t[:, 0] < length // 2 + e, 1.0, -1.0)
        for i in range(length):
            ds.add_frame(
                {key: act[i].astype(np.float32), "observation.state": np.zeros(2, np.float32), "task": "x"}
            )
        ds.save_episode()
    ds.finalize()
    return root
