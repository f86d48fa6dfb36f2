"""rh_diffusion's image-encoder options from pixels: ``image_pool="flatten"`` (the last conv map flattened into the
Linear, as the mlp's encoder) and ``image_encoder_per_camera`` (one encoder per camera instead of one shared); the
measurement that compares them is ``studies/pixel_policy_gap.py`` (docs/notes/cameras.md)."""

from __future__ import annotations

import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy, SmallConvImageEncoder
from tiny import TINY_RH_DIFFUSION

CAMS = ("observation.images.front", "observation.images.side")
HW = 16


def _policy(**overrides) -> RhDiffusionPolicy:
    inputs = {OBS_STATE: PolicyFeature(FeatureType.STATE, (4,))}
    inputs |= {k: PolicyFeature(FeatureType.VISUAL, (3, HW, HW)) for k in CAMS}
    cfg = RhDiffusionConfig(input_features=inputs, output_features={ACTION: PolicyFeature(FeatureType.ACTION, (2,))},
                            **TINY_RH_DIFFUSION, device="cpu", push_to_hub=False, image_feature_dim=8,
                            spatial_softmax_num_keypoints=4, **overrides)  # fmt: skip
    torch.manual_seed(0)
    return RhDiffusionPolicy(cfg)


def _obs(policy: RhDiffusionPolicy, b: int = 3) -> dict:
    g = torch.Generator().manual_seed(0)
    to = policy.config.n_obs_steps
    out = {OBS_STATE: torch.rand(b, to, 4, generator=g)}
    out |= {k: torch.rand(b, to, 3, HW, HW, generator=g) for k in CAMS}
    return policy._stack_observations(out, with_time=True)


def test_flatten_pool_keeps_the_8x8_map_and_feeds_it_to_the_linear():
    enc = SmallConvImageEncoder(3, 64, image_hw=(64, 64), pool="flatten")
    assert enc.proj.in_features == 64 * 8 * 8  # widths (16, 32, 64, 64), strides 2, 2, 2, 1: an 8 x 8 map
    assert enc(torch.zeros(5, 3, 64, 64)).shape == (5, 64)  # (B, F)
    assert RhDiffusionConfig(image_pool="flatten").image_pool == "flatten"


def test_per_camera_encoders_each_read_only_their_own_camera():
    policy = _policy(image_encoder_per_camera=True)
    enc = policy.model.encoder
    assert enc.image_encoder is None and len(enc.image_encoders) == len(CAMS)
    obs = _obs(policy)
    policy.eval()
    with torch.no_grad():
        before = enc(obs)  # (B, To * (state F + N * 8))
        assert before.shape == (3, enc.out_dim) and enc.out_dim == 2 * (32 + 2 * 8)
        for p in enc.image_encoders[1].parameters():  # perturb the side camera's encoder only
            p.add_(1.0)
        after = enc(obs)
    per_step = before.view(3, 2, -1)  # (B, To, 32 + 16): [state 32 | front 8 | side 8]
    changed = (after.view(3, 2, -1) - per_step).abs().amax(dim=(0, 1))  # (48,)
    assert changed[: 32 + 8].max() == 0 and changed[32 + 8 :].min() > 0


def test_shared_encoder_stays_the_default_and_both_options_train_and_sample():
    assert RhDiffusionConfig().image_encoder_per_camera is False
    assert _policy().model.encoder.image_encoders is None
    for overrides in ({"image_pool": "flatten"}, {"image_encoder_per_camera": True, "image_pool": "flatten"}):
        policy = _policy(**overrides)
        g = torch.Generator().manual_seed(1)
        batch = {
            OBS_STATE: torch.rand(3, 2, 4, generator=g),
            ACTION: torch.rand(3, policy.config.horizon, 2) * 2 - 1,
        }
        batch |= {k: torch.rand(3, 2, 3, HW, HW, generator=g) for k in CAMS}
        loss, _ = policy.forward(batch)
        loss.backward()
        assert torch.isfinite(loss)
        policy.eval()
        chunk = policy.predict_action_chunk({k: v for k, v in batch.items() if k != ACTION})
        assert chunk.shape == (3, policy.config.horizon, 2)


def test_aux_regression_adds_the_heads_error_to_the_denoising_loss_and_is_off_by_default():
    import pytest

    assert RhDiffusionConfig().aux_regression_weight == 0 and _policy().model.aux_head is None
    with pytest.raises(ValueError, match="aux_regression_weight"):
        RhDiffusionConfig(aux_regression_weight=-1.0)
    policy = _policy(aux_regression_weight=0.5)
    assert policy.model.aux_head.out_features == policy.config.horizon * 2
    g = torch.Generator().manual_seed(1)
    batch = {
        OBS_STATE: torch.rand(3, 2, 4, generator=g),
        ACTION: torch.rand(3, policy.config.horizon, 2) * 2 - 1,
    }
    batch |= {k: torch.rand(3, 2, 3, HW, HW, generator=g) for k in CAMS}
    torch.manual_seed(3)
    with_aux, info = policy.forward(batch)
    policy.config.aux_regression_weight = 0.0  # same weights, same noise: the denoising loss alone
    torch.manual_seed(3)
    alone, _ = policy.forward(batch)
    torch.testing.assert_close(with_aux - alone, torch.tensor(0.5 * info["aux_loss"]))
