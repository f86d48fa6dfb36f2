"""Helpers of the rh_diffusion tests: tiny configs, observations, a synthetic LeRobotDataset builder."""

from pathlib import Path

import numpy as np
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from tiny import TINY_RH_DIFFUSION

STATE_DIM, ENV_DIM, ACTION_DIM = 4, 3, 2


def tiny_config(**overrides) -> RhDiffusionConfig:
    """A small state + env-state config (H=8, Ta=4, To=2) that samples in a few ms."""
    kwargs = {
        "input_features": {
            OBS_STATE: PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
            OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (ENV_DIM,)),
        },
        "output_features": {ACTION: PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
        **TINY_RH_DIFFUSION,
        "device": "cpu",
        "push_to_hub": False,
    }
    kwargs.update(overrides)
    return RhDiffusionConfig(**kwargs)


def observation(batch_size: int = 2, seed: int = 0, history: int | None = None) -> dict[str, torch.Tensor]:
    """Random normalized observation: (B, D) or, with `history`, (B, history, D)."""
    g = torch.Generator().manual_seed(seed)
    lead = (batch_size,) if history is None else (batch_size, history)
    return {
        OBS_STATE: torch.rand((*lead, STATE_DIM), generator=g) * 2 - 1,
        OBS_ENV_STATE: torch.rand((*lead, ENV_DIM), generator=g) * 2 - 1,
    }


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
