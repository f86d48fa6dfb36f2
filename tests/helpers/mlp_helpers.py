"""Helpers of the mlp tests: tiny configs and random normalized observations / training batches."""

import torch
from lerobot.utils.constants import ACTION
from lerobot_policy_mlp import MlpConfig
from tiny import ACTION_DIM, ENV_DIM, STATE_DIM, observation, state_features  # noqa: F401  (re-exported)


def tiny_config(**overrides) -> MlpConfig:
    """A small state + env-state config (2 x 32 hidden units), per-step unless overridden."""
    kwargs = {
        "input_features": state_features()[0],
        "output_features": state_features()[1],
        "hidden_dims": (32, 32),
        "device": "cpu",
        "push_to_hub": False,
    }
    kwargs.update(overrides)
    return MlpConfig(**kwargs)


def training_batch(config: MlpConfig, batch_size: int = 4, seed: int = 0) -> dict[str, torch.Tensor]:
    """A batch shaped as LeRobot builds it from `config`'s delta indices.

    Observations (B, D) for To = 1 else (B, To, D); `action` (B, A) for H = 1 else (B, H, A) + `action_is_pad`.
    """
    history = None if config.observation_delta_indices is None else config.n_obs_steps
    batch = observation(batch_size, seed, history=history)
    g = torch.Generator().manual_seed(seed + 1)
    if config.action_delta_indices is None:
        batch[ACTION] = torch.rand((batch_size, ACTION_DIM), generator=g) * 2 - 1
    else:
        batch[ACTION] = torch.rand((batch_size, config.horizon, ACTION_DIM), generator=g) * 2 - 1
        batch[f"{ACTION}_is_pad"] = torch.zeros(batch_size, config.horizon, dtype=torch.bool)
    return batch
