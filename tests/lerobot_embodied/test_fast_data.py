"""The fast data path: LeRobotDataset-identical windows, lerobot-train-identical losses, compatible checkpoints."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

BIN = Path(sys.executable).parent
TINY_DIFFUSION = [
    "policy=diffusion", "policy.horizon=8", "policy.n_action_steps=4", "policy.n_obs_steps=2",
    "policy.down_dims=[16,32]", "policy.diffusion_step_embed_dim=16", "policy.num_inference_steps=2",
    "policy.device=cpu",
]  # fmt: skip


@pytest.fixture(scope="module")
def demos(recorded_demos):
    return recorded_demos("FetchPush-v4", 4, 11, action_noise=0.05, repo_id="local/push").root


def _run(cmd, cwd):
    proc = subprocess.run(cmd, cwd=cwd, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout + proc.stderr


def _assert_every_index_equal(ds, win) -> None:
    """``win.batch([i])`` is ``ds[i]`` with a batch axis, key for key, dtype and value, on every index."""
    for i in range(len(ds)):
        item, got = ds[i], win.batch([i])
        assert set(got) == set(item), set(got) ^ set(item)
        for key, value in item.items():
            if isinstance(value, str):
                assert got[key] == [value]
            else:
                assert got[key].dtype == value.dtype, key
                assert torch.equal(got[key][0], value), (key, i)


@pytest.mark.parametrize("n_obs, horizon", [(2, 16), (1, 8), (3, 5)])
def test_windows_equal_lerobot_dataset_items_on_every_index(demos, n_obs, horizon):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from torch.utils.data import default_collate

    from lerobot_embodied.fast_data import InMemoryWindows

    fps = 25
    delta = {
        "observation.state": [i / fps for i in range(1 - n_obs, 1)],
        "observation.environment_state": [i / fps for i in range(1 - n_obs, 1)],
        "action": [i / fps for i in range(1 - n_obs, 1 - n_obs + horizon)],
    }
    ds = LeRobotDataset("local/push", root=demos, delta_timestamps=delta)
    win = InMemoryWindows(ds)
    assert len(win) == len(ds)
    _assert_every_index_equal(ds, win)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(ds), size=17).tolist()
    ref = default_collate([ds[i] for i in idx])
    got = win.batch(idx)
    for key in ref:
        if key == "task":
            assert got[key] == ref[key]
        else:
            assert torch.equal(got[key], ref[key]), key


@pytest.fixture(scope="module")
def pixel_demos(recorded_demos):
    return recorded_demos("FetchReach-v4", 2, 5, repo_id="local/px", obs_type="pixels_agent_pos",
                          observation_height=16, observation_width=16).root  # fmt: skip


def test_camera_image_windows_equal_lerobot_dataset_items_on_every_index(pixel_demos):
    """Frames stored as images are held as uint8 and come back as LeRobot's float32 (C, H, W) in [0, 1]."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_embodied.fast_data import InMemoryWindows

    fps = 25
    delta = {"observation.image": [-1 / fps, 0], "observation.state": [-1 / fps, 0],
             "action": [i / fps for i in range(-1, 7)]}  # fmt: skip
    ds = LeRobotDataset("local/px", root=pixel_demos, delta_timestamps=delta)
    win = InMemoryWindows(ds)
    assert win.columns["observation.image"].dtype == torch.uint8
    _assert_every_index_equal(ds, win)
    assert win.batch([3])["observation.image"].shape == (1, 2, 3, 16, 16)  # (B, T, C, H, W)


def test_video_augmentation_and_oversized_frames_are_refused_with_the_fix(pixel_demos, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_embodied import fast_data

    feats = {"observation.image": {"dtype": "video", "shape": [16, 16, 3]}, "action": {"dtype": "float32"}}
    (why,) = fast_data.in_memory_blockers(feats, 100)
    assert "video features ['observation.image']" in why and "video=false" in why
    img = {"observation.image": {"dtype": "image", "shape": [64, 64, 3]}}
    assert fast_data.in_memory_blockers(img, 5000) == []
    depth = {"observation.depth": {"dtype": "image", "shape": [64, 64, 1], "info": {"is_depth_map": True}}}
    assert "depth-map features ['observation.depth']" in fast_data.in_memory_blockers(depth, 10)[0]
    monkeypatch.setattr(fast_data, "MAX_IMAGE_BYTES", 64 * 64 * 3 * 4999)
    (why,) = fast_data.in_memory_blockers(img, 5000)
    assert "too large to hold in memory" in why
    monkeypatch.undo()
    ds = LeRobotDataset("local/px", root=pixel_demos, image_transforms=lambda x: x)
    with pytest.raises(ValueError, match=r"image augmentation .*fast_data=false"):
        fast_data.InMemoryWindows(ds)


def _losses(log: str) -> list[float]:
    return [float(x) for x in re.findall(r"loss:([0-9.]+)", log)]


def test_same_losses_as_lerobot_train_and_checkpoints_interoperate(demos, tmp_path):
    common = [*TINY_DIFFUSION, "dataset.repo_id=local/push", f"dataset.root={demos}", "steps=6", "batch_size=8",
              "log_freq=1", "seed=3", "num_workers=0", "save_freq=3"]  # fmt: skip
    ref_log = _run([str(BIN / "lerobot"), "train", *common, "fast_data=false", f"output_dir={tmp_path / 'ref'}"],
                   tmp_path)  # fmt: skip
    fast_log = _run([str(BIN / "lerobot"), "train", *common, "fast_data=true", f"output_dir={tmp_path / 'fast'}"],
                    tmp_path)  # fmt: skip
    assert "fast data path" in fast_log and "fast data path" not in ref_log
    ref, fast = _losses(ref_log), _losses(fast_log)
    assert len(ref) == len(fast) == 6, (ref, fast)
    np.testing.assert_allclose(fast, ref, atol=1.5e-3)  # logs print 3 decimals

    ckpt = tmp_path / "fast" / "checkpoints" / "000006" / "pretrained_model"
    assert {"config.json", "model.safetensors", "train_config.json"} <= {p.name for p in ckpt.iterdir()}
    # lerobot-train resumes the fast path's step-3 checkpoint and continues to step 6.
    resume_cfg = tmp_path / "fast" / "checkpoints" / "000003" / "pretrained_model" / "train_config.json"
    resumed = _run([str(BIN / "lerobot-train"), f"--config_path={resume_cfg}", "--resume=true"], tmp_path)
    # (Losses after a resume are not compared: lerobot-train's own resume does not continue the global RNG stream.)
    assert "Resuming data order at epoch" in resumed and len(_losses(resumed)) == 3
    # lerobot-eval loads the fast path's checkpoint.
    out = tmp_path / "eval"
    _run([str(BIN / "lerobot-eval"), f"--policy.path={ckpt}", "--env.type=fetch", "--env.task=FetchPush-v4",
          "--eval.n_episodes=1", "--eval.batch_size=1", "--eval.use_async_envs=false", f"--output_dir={out}"],
         tmp_path)  # fmt: skip
    assert len(json.loads((out / "eval_info.json").read_text())["per_task"][0]["metrics"]["successes"]) == 1


def test_fast_path_pins_the_lerobot_train_it_mirrors():
    """The fast path mirrors one LeRobot ``train()``: a different one must not be mirrored silently."""
    from lerobot_embodied import fast_data

    assert fast_data.lerobot_train_sha256() == fast_data.MIRRORED_TRAIN_SHA256, (
        "lerobot.scripts.lerobot_train.train changed: re-read it against lerobot_embodied.fast_data.fast_train "
        "(processor overrides, sampler, resume offsets, checkpoint writer), port the changes, then update "
        "MIRRORED_TRAIN_SHA256 and MIRRORED_LEROBOT"
    )


def test_configs_the_fast_path_does_not_reproduce_are_refused(monkeypatch):
    from types import SimpleNamespace

    from lerobot_embodied import fast_data

    def cfg(augment=False, **policy):
        dataset = SimpleNamespace(streaming=False, image_transforms=SimpleNamespace(enable=augment))
        return SimpleNamespace(policy=SimpleNamespace(**policy), dataset=dataset,
                               peft=None, env=None, env_eval_freq=0, steps=10, wandb=SimpleNamespace(enable=False),
                               job=SimpleNamespace(is_remote=False))  # fmt: skip

    assert fast_data.fast_path_blockers(cfg()) == []
    assert fast_data.fast_path_blockers(cfg(augment=True)) == [
        "image augmentation (dataset.image_transforms.enable=true)"
    ]
    assert fast_data.fast_path_blockers(cfg(use_relative_actions=True)) == [
        "relative actions (policy.use_relative_actions: lerobot-train's relative/absolute processors)"
    ]
    monkeypatch.setattr(fast_data, "MIRRORED_TRAIN_SHA256", "0" * 64)
    assert any("is not the 0.6.1 one" in r for r in fast_data.fast_path_blockers(cfg()))
