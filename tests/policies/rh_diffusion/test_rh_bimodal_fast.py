"""The multimodality claim in the default tier (issue 18 item 10; the Obstacle-v0 statistics stay slow-tier): on
demonstrations that go one of two opposite ways from the same observation, rh_diffusion's samples take one way or
the other, while an MSE regressor of the same data predicts their average, a way nobody demonstrated."""

import torch
from lerobot.utils.constants import ACTION
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy
from rh_helpers import observation, tiny_config


def _bimodal_batch(config, b: int, g: torch.Generator) -> dict[str, torch.Tensor]:
    batch = observation(b, seed=0, history=config.n_obs_steps)  # the same observations every step
    way = torch.where(torch.rand(b, generator=g) < 0.5, -0.8, 0.8)  # (B,) left or right
    batch[ACTION] = way[:, None, None].expand(b, config.horizon, 2).clone()  # (B, H, A)
    batch["action_is_pad"] = torch.zeros(b, config.horizon, dtype=torch.bool)
    return batch


def test_diffusion_samples_both_ways_where_mse_averages_them():
    torch.manual_seed(0)
    cfg = tiny_config(n_action_steps=1, use_ema=False, num_inference_steps=10)
    policy = RhDiffusionPolicy(cfg)
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    for _ in range(400):
        loss, _ = policy.forward(_bimodal_batch(cfg, 64, g), generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
    policy.eval()
    obs = observation(64, seed=0, history=cfg.n_obs_steps)
    chunks = policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(1))  # (B, H, A)
    mean_action = chunks.mean(dim=(1, 2))  # (B,)
    left, right = (mean_action < -0.4).float().mean(), (mean_action > 0.4).float().mean()
    assert left > 0.2 and right > 0.2, f"one mode only: left {left:.2f}, right {right:.2f}"
    assert left + right > 0.8, f"{1 - left - right:.2f} of the samples sit between the two ways"
    # An MSE regressor of the same size class, trained on the same batches, predicts the average of the two ways.
    torch.manual_seed(0)
    dim = sum(v.shape[-1] for v in obs.values()) * cfg.n_obs_steps
    mlp = torch.nn.Sequential(torch.nn.Linear(dim, 64), torch.nn.ReLU(), torch.nn.Linear(64, cfg.horizon * 2))
    opt = torch.optim.AdamW(mlp.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    for _ in range(400):
        batch = _bimodal_batch(cfg, 64, g)
        x = torch.cat([batch[k].flatten(1) for k in sorted(obs)], dim=1)  # (B, To * (Ds + De))
        loss = torch.nn.functional.mse_loss(mlp(x), batch[ACTION].flatten(1))
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = mlp(torch.cat([obs[k].flatten(1) for k in sorted(obs)], dim=1))  # (B, H * A)
    assert pred.abs().max() < 0.3, "MSE should land between the two ways (near 0), where nobody demonstrated"
