"""Helpers of the rollout-backend tests: tiny untrained stochastic checkpoints saved like lerobot-train's."""

import torch
from lerobot.configs.types import FeatureType
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot_policy_rh_diffusion import RhDiffusionConfig


def save_tiny_rh_diffusion(out, env_cfg, *, num_inference_steps: int = 3):
    """A tiny untrained rh_diffusion (stochastic: every plan draws noise) as a ``pretrained_model`` folder for
    ``env_cfg``, with identity normalization statistics."""
    cfg = RhDiffusionConfig(horizon=8, n_action_steps=4, n_obs_steps=2, down_dims=(32, 64), state_encoder_dim=32,
                            diffusion_step_embed_dim=32, num_inference_steps=num_inference_steps, device="cpu",
                            push_to_hub=False)  # fmt: skip
    torch.manual_seed(0)  # weight init
    policy = make_policy(cfg, env_cfg=env_cfg)
    policy.save_pretrained(out)
    stats = {}
    for key, ft in {**cfg.input_features, **cfg.output_features}.items():
        if ft.type is not FeatureType.VISUAL:
            one = torch.ones(ft.shape)
            stats[key] = {"mean": 0 * one, "std": one, "min": -one, "max": one}
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return str(out)
