"""The camera helpers shared by rh_diffusion and mlp (``lerobot_embodied_cameras``): one copy, used by both."""

from __future__ import annotations

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_embodied_cameras import check_cameras, random_shift, select_observations

FEATURES = {
    OBS_STATE: PolicyFeature(FeatureType.STATE, (4,)),
    OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (3,)),
    "observation.images.front": PolicyFeature(FeatureType.VISUAL, (3, 8, 8)),
}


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


def test_random_shift_under_the_global_seed_is_reproducible():
    imgs = torch.rand(3, 1, 2, 3, 8, 8)
    torch.manual_seed(5)
    a = random_shift(imgs, 3)
    torch.manual_seed(5)
    assert torch.equal(a, random_shift(imgs, 3))


def test_select_observations_keeps_the_environment_state_out_of_a_pixel_policy_unless_asked():
    assert list(select_observations(FEATURES, "auto")) == [OBS_STATE, "observation.images.front"]
    assert list(select_observations(FEATURES, "pixels")) == [OBS_STATE, "observation.images.front"]
    assert list(select_observations(FEATURES, "all")) == list(FEATURES)
    state_only = {k: v for k, v in FEATURES.items() if v.type is not FeatureType.VISUAL}
    assert list(select_observations(state_only, "auto")) == [OBS_STATE, OBS_ENV_STATE]
    with pytest.raises(ValueError, match=r"observation=pixels.*needs camera images"):
        select_observations(state_only, "pixels")
    with pytest.raises(ValueError, match=r"`observation` must be one of \['auto', 'pixels', 'all'\]"):
        select_observations(FEATURES, "state")


def test_check_cameras_names_both_camera_sets():
    check_cameras(["observation.images.front"], {"observation.images.front": 0, ACTION: 0})
    with pytest.raises(
        ValueError,
        match=r"trained on the cameras \['observation.images.front', 'observation.images.side'\], but the "
        r"observation has \['observation.images.front', 'observation.images.wrist'\] "
        r"\(missing \['observation.images.side'\]\)",
    ):
        check_cameras(
            ["observation.images.front", "observation.images.side"],
            {"observation.images.front": 0, "observation.images.wrist": 0, OBS_STATE: 0},
        )


def test_both_policies_use_the_one_copy():
    import lerobot_embodied_cameras as cams
    from lerobot_policy_mlp import configuration_mlp, modeling_mlp
    from lerobot_policy_rh_diffusion import configuration_rh_diffusion, modeling_rh_diffusion

    for mod in (modeling_mlp, modeling_rh_diffusion):
        assert mod.random_shift is cams.random_shift and mod.check_cameras is cams.check_cameras
    for mod in (configuration_mlp, configuration_rh_diffusion):
        assert mod.select_observations is cams.select_observations
