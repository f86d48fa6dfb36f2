"""rh_diffusion's conv image encoder keeps *where* things are (LeRobot's SpatialSoftmax), not only *what*.

FetchReach from 64 px is a two-pixel target on a table: a global average pool hands the policy what is in view but
averages its position away (14/100 from pixels, docs/notes/learning.md). The claim, at a tiny size: regressing a dot's
(x, y) from 64 px images works through the spatial-softmax encoder and fails through the average-pooled one (at 32 px
and below the average-pooled net's last map is 2 x 2 or smaller and it still can; 64 px is the size the bench uses).
"""

import pytest
import torch
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import SmallConvImageEncoder


def _dots(n: int, g: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """n images (n, 3, 64, 64) each with one 2x2 red dot; targets (n, 2): its (row, col) in [-1, 1]."""
    pos = torch.randint(1, 61, (n, 2), generator=g)
    img = torch.zeros(n, 3, 64, 64)
    for i, (r, c) in enumerate(pos.tolist()):
        img[i, 0, r : r + 2, c : c + 2] = 1.0
    return img, (pos.float() - 30.5) / 30.5


def _fit(pool: str) -> float:
    torch.manual_seed(0)
    enc = SmallConvImageEncoder(3, 2, image_hw=(64, 64), pool=pool, num_keypoints=8)
    opt = torch.optim.Adam(enc.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(1)
    for _ in range(200):
        x, y = _dots(64, g)
        loss = torch.nn.functional.mse_loss(enc(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    x, y = _dots(256, torch.Generator().manual_seed(2))  # held-out dots
    with torch.no_grad():
        return float((enc(x) - y).abs().mean())


def test_spatial_softmax_reads_a_dot_position_that_average_pooling_loses():
    ss, avg = _fit("spatial_softmax"), _fit("avg")
    assert ss < 0.05, ss  # 60 positions mapped to [-1, 1]: 0.05 is 1.5 pixels
    assert avg > 0.1 and avg > 4 * ss, (ss, avg)


def test_encoder_shapes_and_config_choices():
    enc = SmallConvImageEncoder(3, 64, image_hw=(64, 64))
    assert enc(torch.zeros(5, 3, 64, 64)).shape == (5, 64)  # (B, F)
    assert RhDiffusionConfig().image_pool == "spatial_softmax"
    with pytest.raises(ValueError, match="image_pool"):
        RhDiffusionConfig(image_pool="max")
