"""A tiny tok_vla's action-token loss falls over a few dozen steps on recorded FetchReach pixel demos."""

from __future__ import annotations

import lerobot_env_embodied  # noqa: F401
import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors
from lerobot.utils.constants import ACTION
from lerobot.utils.feature_utils import dataset_to_policy_features
from lerobot_policy_tok_vla import TokVLAConfig
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
from tok_vla_helpers import recorded_fetch


def _setup(**overrides):
    root = recorded_fetch()
    meta_ds = LeRobotDataset("local/fetch_px", root=root)
    feats = dataset_to_policy_features(meta_ds.meta.features)
    cfg = TokVLAConfig(
        input_features={k: f for k, f in feats.items() if k in ("observation.image", "observation.state")},
        output_features={ACTION: PolicyFeature(FeatureType.ACTION, feats[ACTION].shape)},
        chunk_size=4,
        n_action_steps=2,
        n_bins=64,
        device="cpu",
        push_to_hub=False,
        **overrides,
    )
    fps = meta_ds.meta.fps
    ds = LeRobotDataset(
        "local/fetch_px", root=root, delta_timestamps={ACTION: [i / fps for i in range(cfg.chunk_size)]}
    )
    policy = TokVLAPolicy(cfg, dataset_stats=ds.meta.stats, dataset_meta=ds.meta)
    pre, _ = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    return ds, policy, pre


def _train(ds, policy, pre, steps: int, lr: float) -> list[float]:
    loader = torch.utils.data.DataLoader(
        ds, batch_size=16, shuffle=True, generator=torch.Generator().manual_seed(0), drop_last=True
    )
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=lr)
    policy.train()
    losses = []
    while len(losses) < steps:
        for raw in loader:
            loss, _ = policy.forward(pre(raw))
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(loss.item())
            if len(losses) == steps:
                break
    return losses


@pytest.mark.parametrize(
    ("overrides", "lr", "steps", "ratio"),
    # The default quantile bins are equal-mass, so the codes' marginal is flat (CE at init ~ln 64) and no early
    # fall comes from learning the marginal, as it does with uniform bins; the soft-label loss also keeps the
    # targets' entropy (~2 nats at sigma 2). Measured here: parallel 0.86 and autoregressive 0.66 of the first
    # loss after 90 steps (uniform bins: 0.63 after 30). LoRA adapts a frozen random backbone (no pretrained
    # features to steer), so it is judged on uniform bins with one-hot CE, whose floor is 0 (0.95 on quantile bins
    # after 90 steps: too slow to tell from noise in a fast test).
    [
        ({"decoding": "autoregressive"}, 3e-3, 90, 0.8),
        ({}, 3e-3, 90, 0.93),
        (
            {"lora_rank": 8, "label_sigma": 0.0, "l1_weight": 0.0, "action_tokenizer": "uniform"},
            1e-2,
            30,
            0.92,
        ),
    ],
    ids=["autoregressive", "parallel", "lora"],
)
def test_loss_falls_on_recorded_demos(overrides, lr, steps, ratio):
    ds, policy, pre = _setup(**overrides)
    tokenizer = policy.processor.tokenizer
    assert tokenizer.convert_tokens_to_ids("gripper") != tokenizer.unk_token_id  # the dataset's task words
    losses = _train(ds, policy, pre, steps=steps, lr=lr)
    first, last = sum(losses[:5]) / 5, sum(losses[-5:]) / 5
    print(f"{overrides}: first-5 mean {first:.3f}, last-5 mean {last:.3f}")
    assert last < ratio * first, (first, last, losses)
