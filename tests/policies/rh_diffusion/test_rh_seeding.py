"""Sampling follows LeRobot's seed by default (`inference_seed=None`) or an explicit `inference_seed`."""

import torch
from lerobot.utils.random_utils import set_seed
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy
from rh_helpers import observation, tiny_config


def _rollout(policy, lerobot_seed: int, steps: int = 9) -> torch.Tensor:
    """As lerobot-eval runs an episode: `set_seed`, `reset()`, then `select_action` per step -> (T, B, A)."""
    set_seed(lerobot_seed)
    policy.reset()
    return torch.stack([policy.select_action(observation(2, seed=s)) for s in range(steps)])


def test_default_sampling_follows_lerobot_seed():
    policy = RhDiffusionPolicy(tiny_config()).eval()
    assert policy.config.inference_seed is None
    a, b, c = _rollout(policy, 1000), _rollout(policy, 1000), _rollout(policy, 1001)
    assert torch.equal(a, b)  # the same seed, the same rollout
    assert not torch.equal(a, c)  # another seed, other noise


def test_explicit_inference_seed_wins_over_lerobot_seed():
    policy = RhDiffusionPolicy(tiny_config(inference_seed=5)).eval()
    assert torch.equal(_rollout(policy, 1000), _rollout(policy, 1001))
