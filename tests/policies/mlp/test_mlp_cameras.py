"""mlp with several cameras: one encoder per camera, random-shift augmentation, the pixels-only default, and a
refusal naming both camera sets when an observation lacks a camera the policy was trained on (the helpers
themselves: tests/policies/cameras/test_camera_helpers.py)."""

from __future__ import annotations

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_mlp import MlpConfig
from lerobot_policy_mlp.modeling_mlp import MlpPolicy

CAMS = ("observation.images.front", "observation.images.side")
HW = 16


def _config(**overrides) -> MlpConfig:
    inputs = {
        OBS_STATE: PolicyFeature(FeatureType.STATE, (4,)),
        OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (3,)),
    }
    inputs |= {k: PolicyFeature(FeatureType.VISUAL, (3, HW, HW)) for k in CAMS}
    kwargs = {"input_features": inputs, "output_features": {ACTION: PolicyFeature(FeatureType.ACTION, (2,))},
              "device": "cpu", "push_to_hub": False, "hidden_dims": (32,), "image_encoder_channels": (4, 8),
              "image_feature_dim": 8}  # fmt: skip
    return MlpConfig(**{**kwargs, **overrides})


def _batch(b: int = 3, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    out = {OBS_STATE: torch.rand(b, 4, generator=g), OBS_ENV_STATE: torch.rand(b, 3, generator=g)}
    out |= {k: torch.rand(b, 3, HW, HW, generator=g) for k in CAMS}
    out[ACTION] = torch.rand(b, 2, generator=g) * 2 - 1
    return out


def test_with_images_the_environment_state_is_left_out_unless_asked():
    auto = MlpPolicy(_config())
    assert auto.model.vector_keys == [OBS_STATE] and auto.model.image_keys == sorted(CAMS)
    assert len(auto.model.image_encoders) == 2  # one encoder per camera
    assert MlpPolicy(_config(observation="all")).model.vector_keys == [OBS_STATE, OBS_ENV_STATE]


def test_training_shifts_under_the_seed_and_inference_does_not():
    policy = MlpPolicy(_config())
    batch = _batch()
    losses = []
    for seed in (3, 3, 4):
        torch.manual_seed(seed)
        losses.append(policy.forward(batch)[0].item())
    assert losses[0] == losses[1] != losses[2]
    policy.eval()
    obs = {k: v for k, v in batch.items() if k != ACTION}
    torch.testing.assert_close(policy.predict_action_chunk(obs), policy.predict_action_chunk(obs))


def test_an_observation_without_a_trained_camera_is_refused_naming_both_sets():
    policy = MlpPolicy(_config())
    policy.eval()
    obs = {k: v for k, v in _batch().items() if k != ACTION}
    obs["observation.images.wrist"] = obs.pop("observation.images.side")
    with pytest.raises(
        ValueError,
        match=r"trained on the cameras \['observation.images.front', "
        r"'observation.images.side'\].*has \['observation.images.front', 'observation.images.wrist'\]",
    ):
        policy.select_action(obs)
