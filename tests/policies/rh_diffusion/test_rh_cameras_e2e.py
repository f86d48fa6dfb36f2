"""Two cameras end to end: record-demos writes one ``observation.images.<name>`` per camera; LeRobot's own
``lerobot-train`` and the front door's fast path both train rh_diffusion on it; the checkpoint reads both cameras and
not the privileged environment state; ``lerobot eval`` refuses an env with another camera set (naming both) and
records every camera with ``rerun=``; ``lerobot view`` shows every camera."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rerun_readback import rrd_rows

BIN = Path(sys.executable).parent
CAMS = ("front", "wrist")
PIXELS = ["env.obs_type=pixels_agent_pos", "env.observation_height=16", "env.observation_width=16"]
TINY = ["policy=rh_diffusion", "policy.down_dims=[16,32]", "policy.state_encoder_dim=16", "policy.image_feature_dim=8",
        "policy.spatial_softmax_num_keypoints=4", "policy.diffusion_step_embed_dim=16",
        "policy.num_inference_steps=2", "policy.device=cpu", "batch_size=4", "num_workers=0"]  # fmt: skip


@pytest.fixture(scope="module")
def two_camera_demos(recorded_demos):
    return recorded_demos("FetchPush-v4", 2, 0, repo_id="local/push_two_cams", obs_type="pixels_agent_pos",
                          observation_height=16, observation_width=16, cameras=CAMS)  # fmt: skip


@pytest.fixture(scope="module")
def fast_checkpoint(two_camera_demos, tiny_checkpoint):
    return tiny_checkpoint(two_camera_demos, [*TINY, "fast_data=true"], 2)


def test_record_demos_writes_one_image_feature_per_camera(two_camera_demos):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(two_camera_demos.repo_id, root=two_camera_demos.root)
    assert ds.meta.camera_keys == [f"observation.images.{c}" for c in CAMS]
    assert ds[0]["observation.images.wrist"].shape == (3, 16, 16)
    assert "observation.image" not in ds.features


def test_fast_path_trains_on_both_cameras_without_the_environment_state(fast_checkpoint):
    assert "fast data path: in-memory windows" in fast_checkpoint.log
    cfg = json.loads(
        (fast_checkpoint.out / "checkpoints" / "000002" / "pretrained_model" / "config.json").read_text()
    )
    assert sorted(cfg["input_features"]) == ["observation.images.front", "observation.images.wrist",
                                             "observation.state"]  # fmt: skip
    assert cfg["observation"] == "auto" and cfg["image_random_shift"] == 4


def test_lerobots_own_train_loop_reads_the_two_camera_dataset(two_camera_demos, tmp_path):
    out = tmp_path / "native"
    cmd = [str(BIN / "lerobot-train"), *[f"--{t.replace('policy=', 'policy.type=')}" for t in TINY],
           f"--dataset.repo_id={two_camera_demos.repo_id}", f"--dataset.root={two_camera_demos.root}", "--steps=2",
           "--save_freq=2", f"--output_dir={out}", "--policy.push_to_hub=false", "--wandb.enable=false"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=tmp_path, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    cfg = json.loads((out / "checkpoints" / "000002" / "pretrained_model" / "config.json").read_text())
    assert {"observation.images.front", "observation.images.wrist"} <= set(cfg["input_features"])


def test_eval_refuses_another_camera_set_and_records_every_camera(fast_checkpoint, tmp_path, capsys):
    from lerobot_embodied.cli import main

    ckpt = fast_checkpoint.out / "checkpoints" / "000002" / "pretrained_model"
    base = ["eval", f"policy.path={ckpt}", "env=fetch", "env.task=FetchPush-v4", *PIXELS, "eval.n_episodes=1",
            "eval.batch_size=1"]  # fmt: skip
    assert main([*base, "env.cameras=[front,side]", f"output_dir={tmp_path / 'bad'}"]) == 2
    err = capsys.readouterr().err
    assert "['observation.images.front', 'observation.images.wrist']" in err
    assert "['observation.images.front', 'observation.images.side']" in err
    rrd = tmp_path / "rollout.rrd"
    assert main([*base, "env.cameras=[front,wrist]", f"output_dir={tmp_path / 'ok'}", f"rerun={rrd}"]) == 0
    rows = rrd_rows(rrd)
    assert rows["/observation.images.front"] == rows["/observation.images.wrist"] == 50


def test_view_shows_every_camera(two_camera_demos, tmp_path):
    from lerobot_embodied.cli import main

    rrd = tmp_path / "ep0.rrd"
    assert main(["view", f"dataset.repo_id={two_camera_demos.repo_id}", f"dataset.root={two_camera_demos.root}",
                 "episode=0", f"save={rrd}"]) == 0  # fmt: skip
    rows = rrd_rows(rrd)
    assert rows["/observation.images.front"] == rows["/observation.images.wrist"] == 50
