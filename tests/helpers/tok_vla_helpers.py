"""Helpers of the tok_vla policy tests: tiny configs, synthetic batches, recorded Fetch pixel demos."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_IMAGE, OBS_STATE
from lerobot_policy_tok_vla import TokVLAConfig

IMAGE_SIZE, STATE_DIM, ACTION_DIM, CHUNK = 32, 4, 2, 4
TASKS = ["reach the goal", "push the block to the red target"]


def tiny_config(**overrides) -> TokVLAConfig:
    """A tiny-backbone config on 32 px images, state (4,), action (2,), H=4, Ta=2 (K = 8 uniform tokens)."""
    kwargs = {
        "input_features": {
            OBS_IMAGE: PolicyFeature(FeatureType.VISUAL, (3, IMAGE_SIZE, IMAGE_SIZE)),
            OBS_STATE: PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
        },
        "output_features": {ACTION: PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
        "chunk_size": CHUNK,
        "n_action_steps": 2,
        "tiny_image_size": IMAGE_SIZE,
        "tiny_extra_words": [w for t in TASKS for w in t.split()],
        "device": "cpu",
        "push_to_hub": False,
    }
    kwargs.update(overrides)
    return TokVLAConfig(**kwargs)


def batch(batch_size: int = 3, seed: int = 0, with_action: bool = True) -> dict:
    """Random images in [0, 1], normalized state in [-1, 1], task strings and actions (B, H, A) in [-1, 1]."""
    g = torch.Generator().manual_seed(seed)
    out = {
        OBS_IMAGE: torch.rand((batch_size, 3, IMAGE_SIZE, IMAGE_SIZE), generator=g),
        OBS_STATE: torch.rand((batch_size, STATE_DIM), generator=g) * 2 - 1,
        "task": [TASKS[i % len(TASKS)] for i in range(batch_size)],
    }
    if with_action:
        out[ACTION] = torch.rand((batch_size, CHUNK, ACTION_DIM), generator=g) * 2 - 1
    return out


def record_fetch(
    root: Path, task: str = "FetchReach-v4", episodes: int = 4, seed: int = 0, size: int = 32
) -> Path:
    """Record `episodes` scripted-expert episodes of a Fetch task with a `size` px camera (obs_type=pixels_agent_pos)."""
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied import record
    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    env_cfg = EnvConfig.get_choice_class("fetch")(
        task=task, obs_type="pixels_agent_pos", observation_height=size, observation_width=size
    )
    cfg = record.RecordDemosConfig(
        env=env_cfg, episodes=episodes, repo_id="local/fetch_px", root=str(root), seed=seed
    )
    return Path(record.record_demos(cfg)[0])


@functools.cache
def recorded_fetch(task: str = "FetchReach-v4", episodes: int = 4, seed: int = 0) -> Path:
    """`record_fetch` once per process (shared by the learning and end-to-end tests) into a fresh temp folder."""
    return record_fetch(Path(tempfile.mkdtemp(prefix="tok_vla_fetch_")) / "ds", task, episodes, seed)


def make_pixel_dataset(root: Path, n_episodes: int = 2, length: int = 20, seed: int = 0) -> Path:
    """A LeRobotDataset `local/tok_px` (10 fps): 32 px image, state (4,), action (2,), one of `TASKS` per episode."""
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        OBS_IMAGE: {
            "dtype": "image",
            "shape": (IMAGE_SIZE, IMAGE_SIZE, 3),
            "names": ["height", "width", "channel"],
        },
        OBS_STATE: {"dtype": "float32", "shape": (STATE_DIM,), "names": None},
        ACTION: {"dtype": "float32", "shape": (ACTION_DIM,), "names": None},
    }
    ds = LeRobotDataset.create(repo_id="local/tok_px", fps=10, root=root, features=features, use_videos=False)
    rng = np.random.default_rng(seed)
    for e in range(n_episodes):
        for _ in range(length):
            ds.add_frame(
                {
                    OBS_IMAGE: rng.integers(0, 256, (IMAGE_SIZE, IMAGE_SIZE, 3), dtype=np.uint8),
                    OBS_STATE: rng.uniform(-1, 1, STATE_DIM).astype(np.float32),
                    ACTION: rng.uniform(-1, 1, ACTION_DIM).astype(np.float32),
                    "task": TASKS[e % len(TASKS)],
                }
            )
        ds.save_episode()
    ds.finalize()
    return root
