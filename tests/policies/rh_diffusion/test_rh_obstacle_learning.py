"""Slow statistical learning test on the bimodal `obstacle` task (issue 4's target).

50 seeded bimodal expert demos (left/right detour, 1/2 each) -> rh_diffusion trained 2500 steps in process ->
40 seeded evaluation episodes. Claims, each with an interval or an exact test rather than one lucky number:
  - rh_diffusion succeeds: Wilson 95% lower bound of the success rate >= 0.7 (at n = 40 that needs >= 34/40;
    the issue targets a >= 90% point estimate, printed in the report);
  - it uses both modes: left share of detours in [0.3, 0.7] and its Wilson interval excludes 0.1 and 0.9;
  - an MSE policy of similar size (MLP -> chunk) on the same data collides in the majority of episodes
    (Wilson lower bound of its collision rate > 0.5), and rh_diffusion's success count beats it by Fisher's
    exact test (one-sided p < 1e-3).
"""

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from lerobot_embodied.experiments.common import fit
from lerobot_embodied.experiments.multimodality import MseChunkPolicy

pytestmark = pytest.mark.slow

N_DEMOS, TRAIN_STEPS, N_EVAL, BATCH = 50, 2500, 40, 64


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval (lo, hi) of a binomial proportion."""
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def fisher_greater(a: int, n1: int, b: int, n2: int) -> float:
    """One-sided Fisher exact p-value that arm 1 (a of n1) has a higher success rate than arm 2 (b of n2)."""
    total, k = n1 + n2, a + b
    denom = math.comb(total, k)
    return sum(math.comb(n1, i) * math.comb(n2, k - i) for i in range(a, min(n1, k) + 1)) / denom


def test_wilson_and_fisher_known_answers():
    lo, hi = wilson(40, 40)
    assert lo == pytest.approx(0.9124, abs=1e-4) and hi == pytest.approx(1.0)
    assert fisher_greater(3, 3, 0, 3) == pytest.approx(1 / 20)


@pytest.fixture(scope="module")
def obstacle_data(tmp_path_factory):
    import lerobot_env_embodied  # noqa: F401  (a broken install fails, it does not skip)
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.envs.configs import EnvConfig
    from lerobot.policies.factory import make_policy_config, make_pre_post_processors

    from lerobot_embodied import record
    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    root = Path(tmp_path_factory.mktemp("obstacle")) / "ds"
    env_cfg = EnvConfig.get_choice_class("obstacle")()
    record.record_demos(
        record.RecordDemosConfig(env=env_cfg, episodes=N_DEMOS, repo_id="local/obs", root=str(root))
    )
    cfg = make_policy_config("rh_diffusion", device="cpu", push_to_hub=False, optimizer_lr=1e-3)
    meta_ds = LeRobotDataset("local/obs", root=root)
    ds = LeRobotDataset("local/obs", root=root, delta_timestamps=resolve_delta_timestamps(cfg, meta_ds.meta))
    pre, post = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    full = next(iter(torch.utils.data.DataLoader(ds, batch_size=len(ds), shuffle=False, num_workers=0)))
    full = {k: v for k, v in pre(full).items() if isinstance(v, torch.Tensor)}
    return cfg, ds.meta, full, pre, post


def _evaluate(policy, pre, post, n: int) -> dict:
    from lerobot_env_embodied.obstacle import ObstacleTaskEnv

    out = {"success": 0, "collision": 0, "left": 0, "right": 0}
    env = ObstacleTaskEnv()
    for ep in range(n):
        obs, info = env.reset(seed=10_000 + ep)
        if hasattr(policy, "config"):
            policy.reset(seed=ep)
        else:
            policy.reset()
        for _ in range(100):
            raw = {
                "observation.state": torch.from_numpy(obs["agent_pos"]),
                "observation.environment_state": torch.from_numpy(obs["environment_state"]),
            }
            batch = pre(raw)
            action = post(policy.select_action({k: batch[k] for k in raw}))[0].numpy()
            obs, _, terminated, _, info = env.step(action)
            if terminated:
                break
        out["success"] += bool(info["is_success"])
        out["collision"] += bool(info["collision"])
        if info["detour_side"] in ("left", "right"):
            out[info["detour_side"]] += 1
    env.close()
    return out


# per-step re-planning (the default Ta = 1): 40 episodes x up to 100 denoiser calls; ~12 min at a load of 5
@pytest.mark.timeout(2400)
def test_rh_diffusion_solves_bimodal_obstacle_and_mse_does_not(obstacle_data):
    from lerobot.policies.factory import make_policy

    cfg, meta, full, pre, post = obstacle_data
    torch.manual_seed(0)  # weight init
    policy = make_policy(cfg, ds_meta=meta)
    train_s = fit(policy, policy.get_optim_params(), lambda b, g: policy.forward(b, generator=g)[0], full,
                  steps=TRAIN_STEPS, lr=1e-3, batch_size=BATCH, after_step=policy.update, progress=False)  # fmt: skip
    rh = _evaluate(policy, pre, post, N_EVAL)

    torch.manual_seed(0)
    in_dim = full["observation.state"].shape[-1] + full["observation.environment_state"].shape[-1]
    mse = MseChunkPolicy(cfg, in_dim, full["action"].shape[-1])
    n_rh = sum(p.numel() for p in policy.get_optim_params())
    n_mse = sum(p.numel() for p in mse.parameters())
    assert 0.5 < n_mse / n_rh < 2.0  # similar size

    def mse_loss(b, g):
        obs = torch.cat([b["observation.state"], b["observation.environment_state"]], dim=-1)  # (B, To, D)
        return nn.functional.mse_loss(mse.chunk(obs), b["action"])

    fit(mse, mse.parameters(), mse_loss, full, steps=TRAIN_STEPS, lr=1e-3, batch_size=BATCH, progress=False)
    base = _evaluate(mse, pre, post, N_EVAL)
    report = f"rh_diffusion {rh} (train {train_s:.0f} s), mse {base}"
    print(report)

    assert wilson(rh["success"], N_EVAL)[0] >= 0.7, report
    detours = rh["left"] + rh["right"]
    share = rh["left"] / detours
    lo, hi = wilson(rh["left"], detours)
    assert 0.3 <= share <= 0.7 and lo > 0.1 and hi < 0.9, report
    assert wilson(base["collision"], N_EVAL)[0] > 0.5, report
    assert fisher_greater(rh["success"], N_EVAL, base["success"], N_EVAL) < 1e-3, report
    assert np.isfinite(share)
