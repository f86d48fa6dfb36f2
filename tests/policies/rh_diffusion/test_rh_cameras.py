"""rh_diffusion with several cameras: one shared encoder, random-shift augmentation, the pixels-only default, and a
refusal naming both camera sets when an observation lacks a camera the policy was trained on (the helpers
themselves: tests/policies/cameras/test_camera_helpers.py)."""

from __future__ import annotations

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy
from tiny import TINY_RH_DIFFUSION

CAMS = ("observation.images.front", "observation.images.wrist")
HW = 16


def _config(**overrides) -> RhDiffusionConfig:
    inputs = {
        OBS_STATE: PolicyFeature(FeatureType.STATE, (4,)),
        OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (3,)),
    }
    inputs |= {k: PolicyFeature(FeatureType.VISUAL, (3, HW, HW)) for k in CAMS}
    kwargs = {"input_features": inputs, "output_features": {ACTION: PolicyFeature(FeatureType.ACTION, (2,))},
              **TINY_RH_DIFFUSION, "device": "cpu", "push_to_hub": False, "image_feature_dim": 8,
              "spatial_softmax_num_keypoints": 4}  # fmt: skip
    return RhDiffusionConfig(**{**kwargs, **overrides})


def _batch(cfg: RhDiffusionConfig, b: int = 3, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    to = cfg.n_obs_steps
    out = {OBS_STATE: torch.rand(b, to, 4, generator=g), OBS_ENV_STATE: torch.rand(b, to, 3, generator=g)}
    out |= {k: torch.rand(b, to, 3, HW, HW, generator=g) for k in CAMS}
    out[ACTION] = torch.rand(b, cfg.horizon, 2, generator=g) * 2 - 1
    out["action_is_pad"] = torch.zeros(b, cfg.horizon, dtype=torch.bool)
    return out


def test_with_images_the_environment_state_is_left_out_unless_asked():
    auto = RhDiffusionPolicy(_config())
    assert sorted(auto.config.input_features) == sorted([OBS_STATE, *CAMS])
    assert auto.config.env_state_feature is None and auto.model.encoder.env_mlp is None
    everything = RhDiffusionPolicy(_config(observation="all"))
    assert OBS_ENV_STATE in everything.config.input_features and everything.model.encoder.env_mlp is not None
    with pytest.raises(ValueError, match=r"observation=pixels.*needs camera images"):
        RhDiffusionPolicy(_config(observation="pixels", input_features={
            OBS_STATE: PolicyFeature(FeatureType.STATE, (4,))}))  # fmt: skip
    with pytest.raises(ValueError, match="`observation` must be one of"):
        _config(observation="state")
    with pytest.raises(ValueError, match="image_random_shift"):
        _config(image_random_shift=-1)


def test_two_cameras_train_through_one_shared_encoder_and_the_shift_is_seeded():
    torch.manual_seed(0)
    policy = RhDiffusionPolicy(_config())
    assert policy.model.encoder.out_dim == 2 * (32 + 2 * 8)  # To * (state feature + N cameras x F)
    batch = _batch(policy.config)
    losses = []
    for seed in (1, 1, 2):
        torch.manual_seed(seed)
        losses.append(policy.forward(batch)[0].item())
    assert losses[0] == losses[1] != losses[2]  # the shift and the noise come from the seeded global RNG
    policy.eval()
    enc_in = policy._stack_observations(batch, with_time=True)
    with torch.no_grad():  # no shift at inference: the same features twice
        torch.testing.assert_close(policy.model.encoder(enc_in), policy.model.encoder(enc_in))


def test_an_observation_without_a_trained_camera_is_refused_naming_both_sets():
    policy = RhDiffusionPolicy(_config())
    policy.eval()
    obs = {k: v[:, -1] for k, v in _batch(policy.config).items() if k.startswith("observation.")}
    obs["observation.images.side"] = obs.pop("observation.images.wrist")
    with pytest.raises(
        ValueError,
        match=r"trained on the cameras \['observation.images.front', "
        r"'observation.images.wrist'\].*has \['observation.images.front', 'observation.images.side'\]",
    ):
        policy.select_action(obs)
