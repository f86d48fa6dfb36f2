"""Sampled decoding follows LeRobot's seed by default (`inference_seed=None`) or an explicit `inference_seed`."""

import torch
from lerobot.utils.random_utils import set_seed
from lerobot_policy_tok_vla import TokVLAConfig
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
from tok_vla_helpers import batch, tiny_config


def _rollout(policy, lerobot_seed: int, steps: int = 6) -> torch.Tensor:
    """As lerobot-eval runs an episode: `set_seed`, `reset()`, then `select_action` per step -> (T, B, A)."""
    set_seed(lerobot_seed)
    policy.reset()
    return torch.stack([policy.select_action(batch(2, seed=s, with_action=False)) for s in range(steps)])


def test_default_sampling_follows_lerobot_seed():
    assert TokVLAConfig().inference_seed is None
    policy = TokVLAPolicy(tiny_config(temperature=2.0)).eval()  # sampled, not greedy
    a, b, c = _rollout(policy, 1000), _rollout(policy, 1000), _rollout(policy, 1001)
    assert torch.equal(a, b)  # the same seed, the same rollout
    assert not torch.equal(a, c)  # another seed, other draws


def test_explicit_inference_seed_wins_over_lerobot_seed():
    policy = TokVLAPolicy(tiny_config(temperature=2.0, inference_seed=5)).eval()
    assert torch.equal(_rollout(policy, 1000), _rollout(policy, 1001))
