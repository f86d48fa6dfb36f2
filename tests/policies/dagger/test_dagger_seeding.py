"""A dagger policy's sampling is its learner's: LeRobot's seed by default, or the learner's `inference_seed`."""

import torch
from dagger_helpers import tiny_learner
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot.utils.random_utils import set_seed
from lerobot_policy_dagger import DaggerConfig

DS, DE, A = 10, 3, 4


def _policy(**learner_overrides):
    from lerobot_policy_dagger.modeling_dagger import DaggerPolicy

    cfg = DaggerConfig(
        learner=tiny_learner(**learner_overrides),
        input_features={
            OBS_STATE: PolicyFeature(FeatureType.STATE, (DS,)),
            OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (DE,)),
        },
        output_features={ACTION: PolicyFeature(FeatureType.ACTION, (A,))},
        device="cpu",
    )
    return DaggerPolicy(cfg).eval()


def _obs(step: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(step)
    return {
        OBS_STATE: torch.rand(2, DS, generator=g) * 2 - 1,
        OBS_ENV_STATE: torch.rand(2, DE, generator=g) * 2 - 1,
    }


def _rollout(policy, lerobot_seed: int, steps: int = 9) -> torch.Tensor:
    """As DAgger's evaluation runs an episode: `set_seed`, `reset()`, then `select_action` per step -> (T, B, A)."""
    set_seed(lerobot_seed)
    policy.reset()
    return torch.stack([policy.select_action(_obs(s)) for s in range(steps)])


def test_default_sampling_follows_lerobot_seed():
    policy = _policy()
    assert policy.config.learner.inference_seed is None
    a, b, c = _rollout(policy, 1000), _rollout(policy, 1000), _rollout(policy, 1001)
    assert torch.equal(a, b)  # the same seed, the same rollout
    assert not torch.equal(a, c)


def test_learner_inference_seed_wins_over_lerobot_seed():
    policy = _policy(inference_seed=5)
    assert torch.equal(_rollout(policy, 1000), _rollout(policy, 1001))
