"""rh_diffusion with several cameras: one shared encoder, random-shift augmentation, the pixels-only default, and a
refusal naming both camera sets when an observation lacks a camera the policy was trained on."""

from __future__ import annotations

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy, random_shift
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


def test_random_shift_is_a_seeded_pad_and_crop_shared_over_time():
    imgs = torch.rand(4, 2, 3, 3, 8, 8)  # (B, T, N, C, H, W)
    assert random_shift(imgs, 0) is imgs
    a = random_shift(imgs, 2, torch.Generator().manual_seed(7))
    b = random_shift(imgs, 2, torch.Generator().manual_seed(7))
    c = random_shift(imgs, 2, torch.Generator().manual_seed(8))
    assert a.shape == imgs.shape and torch.equal(a, b) and not torch.equal(a, c)
    off = torch.randint(0, 5, (4 * 3, 2), generator=torch.Generator().manual_seed(7))  # the same draws
    padded = torch.nn.functional.pad(imgs.flatten(0, 3), (2, 2, 2, 2), mode="replicate").view(
        4, 2, 3, 3, 12, 12
    )
    for bi in range(4):
        for n in range(3):
            dy, dx = off[bi * 3 + n].tolist()
            for t in range(2):  # one offset for both steps of a sample
                torch.testing.assert_close(a[bi, t, n], padded[bi, t, n, :, dy : dy + 8, dx : dx + 8])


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
