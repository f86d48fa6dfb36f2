"""End to end: synthetic LeRobotDataset -> `lerobot-train --policy.type=rh_diffusion --steps=2` -> load -> act."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.policies.factory import make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy
from rh_helpers import ACTION_DIM, ENV_DIM, STATE_DIM, make_synthetic_dataset


def _lerobot_train() -> list[str]:
    exe = shutil.which("lerobot-train") or str(Path(sys.executable).parent / "lerobot-train")
    return [exe]


@pytest.fixture(scope="module")
def trained_checkpoint(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("rh_e2e")
    make_synthetic_dataset(tmp / "ds")
    env = dict(os.environ, HF_HUB_OFFLINE="1", OMP_NUM_THREADS="1", WANDB_MODE="disabled")
    cmd = [
        *_lerobot_train(),
        "--policy.type=rh_diffusion",
        "--dataset.repo_id=local/x",
        f"--dataset.root={tmp / 'ds'}",
        "--steps=2",
        "--batch_size=4",
        "--num_workers=0",
        "--save_freq=2",
        "--policy.push_to_hub=false",
        "--policy.device=cpu",
        "--wandb.enable=false",
        f"--output_dir={tmp / 'out'}",
    ]
    result = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return tmp / "out" / "checkpoints" / "000002" / "pretrained_model"


def test_lerobot_train_writes_a_loadable_checkpoint(trained_checkpoint):
    names = {p.name for p in trained_checkpoint.iterdir()}
    assert {
        "config.json",
        "model.safetensors",
        "policy_preprocessor.json",
        "policy_postprocessor.json",
    } <= names
    policy = RhDiffusionPolicy.from_pretrained(trained_checkpoint)
    assert isinstance(policy.config, RhDiffusionConfig)
    assert int(policy.ema_step) == 2  # lerobot-train called update() after each optimizer step
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(trained_checkpoint))
    policy.reset(seed=0)
    actions = []
    for step in range(policy.config.n_action_steps + 2):  # crosses a re-plan
        raw = {
            OBS_STATE: torch.from_numpy(np.full(STATE_DIM, 0.1 * step, dtype=np.float32)),
            OBS_ENV_STATE: torch.zeros(ENV_DIM),
        }
        action = post(policy.select_action(pre(raw)))
        assert action.shape == (1, ACTION_DIM)
        actions.append(action)
    actions = torch.cat(actions)
    assert torch.isfinite(actions).all()
    # MIN_MAX unnormalization with clipped samples keeps actions inside the dataset's action range
    assert actions.abs().max() <= 0.2 + 1e-5
    assert ACTION in policy.config.output_features
