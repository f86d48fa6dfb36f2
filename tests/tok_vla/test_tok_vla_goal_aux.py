"""`bench/tok_vla.py --multitask --goal-aux-weight w`: the auxiliary goal readout of the image features.

The readout must see the backbone's image features with gradients reaching the vision tower (otherwise the loss
cannot teach the tower to see the goal), and a few steps on a fixed batch must fit it.
"""

from __future__ import annotations

import pytest
import torch
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
from tok_vla_helpers import batch, tiny_config


@pytest.fixture
def bench(load_bench):
    return load_bench("tok_vla")


def test_goal_readout_trains_the_vision_tower(bench):
    torch.manual_seed(0)
    policy = TokVLAPolicy(tiny_config())
    b = batch(batch_size=6)
    feats = bench.image_features(policy, b)  # (B, N, D)
    assert feats.ndim == 3 and feats.shape[0] == 6
    head = bench.GoalHead(*feats.shape[1:])
    goal = torch.randn(6, 3, generator=torch.Generator().manual_seed(1))  # (B, 3) standardized targets
    loss = torch.nn.functional.mse_loss(head(feats), goal)
    loss.backward()
    tower = [p for n, p in policy.named_parameters() if "vision" in n]
    assert tower and any(p.grad is not None and p.grad.abs().sum() > 0 for p in tower)

    opt = torch.optim.Adam([*policy.parameters(), *head.parameters()], lr=1e-2)
    first = loss.item()
    for _ in range(30):
        loss = torch.nn.functional.mse_loss(head(bench.image_features(policy, b)), goal)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.2 * first, (first, loss.item())


def test_negative_weight_is_rejected(bench, tmp_path):
    with pytest.raises(ValueError, match="goal_aux_weight"):
        bench.run_multitask(tmp_path, episodes=1, steps=1, goal_aux_weight=-1.0, log=lambda *_: None)
