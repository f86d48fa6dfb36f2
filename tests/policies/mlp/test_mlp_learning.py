"""Quick learning check on 20 recorded FetchReach-v4 demos: held-out action MSE against two controls.

16 episodes train, 4 are held out. The trained mlp must beat the predict-the-training-mean baseline by a wide margin,
and the same training on labels shuffled across frames (observations no longer tell the action) must not: so a
pass says the policy learned the observation -> action map, not that the threshold was loose.
"""

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_mlp import MlpConfig, make_mlp_pre_post_processors
from lerobot_policy_mlp.modeling_mlp import MlpPolicy


@pytest.fixture(scope="module")
def reach_demos_20(recorded_demos) -> tuple[str, Path]:
    """(repo_id, root) of 20 FetchReach-v4 expert episodes (seeds 100..119)."""
    d = recorded_demos("FetchReach-v4", 20, 100, repo_id="local/mlp_reach20")
    return d.repo_id, d.root


KEYS = (OBS_STATE, OBS_ENV_STATE, ACTION)


def _split(repo_id, root, n_train_episodes: int = 16):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    hf = LeRobotDataset(repo_id, root=root).hf_dataset.with_format(None)
    cols = {k: torch.from_numpy(np.stack(hf[k]).astype(np.float32)) for k in KEYS}  # (N, D) each
    train = torch.from_numpy(np.asarray(hf["episode_index"]) < n_train_episodes)  # (N,)
    return {k: v[train] for k, v in cols.items()}, {k: v[~train] for k, v in cols.items()}


def _stats(train):
    return {
        k: {"mean": v.mean(0), "std": v.std(0), "min": v.min(0).values, "max": v.max(0).values}
        for k, v in train.items()
    }


def _fit(train, steps: int, seed: int):
    """Train a default-recipe mlp (its optimizer and scheduler presets) on normalized frames; return pre/post/policy."""
    cfg = MlpConfig(
        input_features={k: PolicyFeature(FeatureType.STATE if k == OBS_STATE else FeatureType.ENV, tuple(train[k].shape[1:])) for k in KEYS[:2]},
        output_features={ACTION: PolicyFeature(FeatureType.ACTION, tuple(train[ACTION].shape[1:]))},
        device="cpu",
        push_to_hub=False,
    )  # fmt: skip
    pre, post = make_mlp_pre_post_processors(cfg, dataset_stats=_stats(train))
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        policy = MlpPolicy(cfg)
    data = pre(dict(train))  # normalized (N, D) tensors
    opt = cfg.get_optimizer_preset().build(policy.get_optim_params())
    sched = cfg.get_scheduler_preset().build(opt, num_training_steps=steps)
    g = torch.Generator().manual_seed(seed)
    n = len(data[ACTION])
    policy.train()
    for _ in range(steps):
        idx = torch.randint(0, n, (64,), generator=g)
        loss, _ = policy.forward({k: data[k][idx] for k in KEYS})
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    return pre, post, policy.eval()


def _held_out_mse(fitted, held) -> float:
    pre, post, policy = fitted
    obs = pre({k: held[k] for k in KEYS[:2]})
    pred = post(policy.predict_action_chunk(obs)[:, 0])  # (N, A) in action units
    return float((pred - held[ACTION]).pow(2).mean())


def test_mlp_beats_the_mean_and_shuffled_labels_on_held_out_reach_frames(reach_demos_20):
    train, held = _split(*reach_demos_20)
    baseline = float((held[ACTION] - train[ACTION].mean(0)).pow(2).mean())
    mse = _held_out_mse(_fit(train, steps=800, seed=0), held)
    perm = torch.randperm(len(train[ACTION]), generator=torch.Generator().manual_seed(1))
    shuffled = {**train, ACTION: train[ACTION][perm]}
    mse_shuffled = _held_out_mse(_fit(shuffled, steps=800, seed=0), held)
    assert mse < 0.2 * baseline, (mse, baseline)
    assert mse_shuffled > 0.8 * baseline, (mse_shuffled, baseline)
