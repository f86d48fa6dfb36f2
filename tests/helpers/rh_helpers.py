"""Helpers of the rh_diffusion tests: tiny configs, observations, a synthetic LeRobotDataset builder."""

from pathlib import Path

import numpy as np
import torch
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from tiny import ACTION_DIM, ENV_DIM, STATE_DIM, TINY_RH_DIFFUSION, observation, state_features


def tiny_config(**overrides) -> RhDiffusionConfig:
    """A small state + env-state config (H=8, Ta=4, To=2) that samples in a few ms."""
    kwargs = {
        "input_features": state_features()[0],
        "output_features": state_features()[1],
        **TINY_RH_DIFFUSION,
        "device": "cpu",
        "push_to_hub": False,
    }
    kwargs.update(overrides)
    return RhDiffusionConfig(**kwargs)


def training_batch(config: RhDiffusionConfig, batch_size: int = 4, seed: int = 0) -> dict[str, torch.Tensor]:
    """(B, To, D) observations and (B, H, A) actions."""
    batch = observation(batch_size, seed, history=config.n_obs_steps)
    g = torch.Generator().manual_seed(seed + 1)
    batch[ACTION] = torch.rand((batch_size, config.horizon, ACTION_DIM), generator=g) * 2 - 1
    batch["action_is_pad"] = torch.zeros(batch_size, config.horizon, dtype=torch.bool)
    return batch


def make_synthetic_dataset(root: Path, n_episodes: int = 2, length: int = 30, seed: int = 0):
    """A LeRobotDataset `local/x` (10 fps) with state (4,), environment_state (3,), action (2,), no videos."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        OBS_STATE: {"dtype": "float32", "shape": (STATE_DIM,), "names": None},
        OBS_ENV_STATE: {"dtype": "float32", "shape": (ENV_DIM,), "names": None},
        ACTION: {"dtype": "float32", "shape": (ACTION_DIM,), "names": None},
    }
    ds = LeRobotDataset.create(repo_id="local/x", fps=10, root=root, features=features, use_videos=False)
    rng = np.random.default_rng(seed)
    for _ in range(n_episodes):
        pos = rng.uniform(-1, 1, STATE_DIM).astype(np.float32)
        goal = rng.uniform(-1, 1, ENV_DIM).astype(np.float32)
        for _ in range(length):
            act = np.clip(goal[:ACTION_DIM] - pos[:ACTION_DIM], -0.2, 0.2).astype(np.float32)
            ds.add_frame({OBS_STATE: pos.copy(), OBS_ENV_STATE: goal.copy(), ACTION: act, "task": "reach"})
            pos[:ACTION_DIM] += act
        ds.save_episode()
    ds.finalize()
    return ds
