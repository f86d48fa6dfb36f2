"""End to end on Meta-World (``env=embodied_metaworld``): record the scripted expert from pixels at a tiny image size
(record-demos' own writer, in process),
train a tiny policy two steps through ``lerobot train``, evaluate one episode through ``lerobot eval`` and through
LeRobot's own ``lerobot-eval`` (plugin discovery)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cli_run import BIN, run_ok

ENV = ["env=embodied_metaworld", "env.task=push-v3", "env.obs_type=pixels_agent_pos"]
SIZE = ["env.observation_height=16", "env.observation_width=16"]


@pytest.fixture(scope="module")
def metaworld_run(tmp_path_factory) -> Path:
    """A folder with ``data`` (2 expert episodes, seeds 0-1) and ``train`` (a tiny mlp trained 2 steps)."""
    from lerobot_env_embodied import EmbodiedMetaworldEnv

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    work = tmp_path_factory.mktemp("metaworld")
    env_cfg = EmbodiedMetaworldEnv(
        task="push-v3", obs_type="pixels_agent_pos", observation_height=16, observation_width=16
    )
    record_demos(RecordDemosConfig(env=env_cfg, episodes=2, repo_id="local/mw_push", root=str(work / "data")))
    run_ok(
        [str(BIN / "lerobot"), "train", "policy=mlp", "policy.device=cpu", "dataset.repo_id=local/mw_push",
         f"dataset.root={work / 'data'}", "steps=2", "batch_size=8", "num_workers=0",
         f"output_dir={work / 'train'}"],
        cwd=work,
    )  # fmt: skip
    return work


def test_record_demos_writes_the_expert_with_image_state_and_instruction(metaworld_run):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/mw_push", root=metaworld_run / "data")
    assert ds.num_episodes == 2
    assert ds.features["observation.image"]["shape"] == (16, 16, 3)
    assert ds.features["observation.state"]["shape"] == (4,)
    assert ds.features["observation.environment_state"]["shape"] == (39,)
    assert ds[0]["task"] == "Push the puck to a goal"
    success = np.concatenate([np.asarray(s).reshape(-1) for s in ds.hf_dataset["next.success"]])
    assert success.sum() >= 2  # the expert solved both episodes (an episode ends at success)
    rec = json.loads((metaworld_run / "data" / "meta" / "recording.json").read_text())  # how it was rendered
    assert rec["env"]["type"] == "embodied_metaworld" and rec["env"]["render_quality"] == "fast"
    assert (
        rec["env"]["observation_height"] == 16
        and rec["episode_seeds"] == [0, 1]
        and rec["expert_successes"] == 2
    )


@pytest.mark.parametrize(
    "front_door",
    [
        True,
        pytest.param(False, marks=pytest.mark.slow),
    ],  # LeRobot's own script: the same env, one more start-up
    ids=["lerobot_eval", "lerobot-eval"],
)
def test_eval_scores_the_checkpoint_on_metaworld(metaworld_run, tmp_path, front_door):
    ckpt = metaworld_run / "train" / "checkpoints" / "last" / "pretrained_model"
    out = tmp_path / "eval"
    if front_door:
        cmd = [str(BIN / "lerobot"), "eval", f"policy.path={ckpt}", *ENV, *SIZE, "env.episode_length=10",
               "eval.n_episodes=1", "eval.batch_size=1", "seed=1000", f"output_dir={out}"]  # fmt: skip
    else:
        cmd = [str(BIN / "lerobot-eval"), f"--policy.path={ckpt}", "--env.type=embodied_metaworld",
               "--env.task=push-v3", "--env.obs_type=pixels_agent_pos", "--env.observation_height=16",
               "--env.observation_width=16", "--env.episode_length=10", "--eval.n_episodes=1",
               "--eval.batch_size=1", "--eval.use_async_envs=false", "--seed=1000",
               f"--output_dir={out}"]  # fmt: skip
    proc = run_ok(cmd, cwd=tmp_path)
    info = json.loads((out / "eval_info.json").read_text())
    assert len(info["per_task"][0]["metrics"]["successes"]) == 1
    if front_door:
        assert "floor" in proc.stdout + proc.stderr


def test_lerobots_metaworld_config_maps_the_image_it_returns():
    """LeRobot's ``metaworld`` config names ``pixels/top`` while its env returns ``pixels``: record-demos maps the
    returned key with LeRobot's own default name (``observation.image``)."""
    from lerobot.envs.configs import MetaworldEnv as LeRobotMetaworldConfig

    from lerobot_embodied.record import dataset_features, frame_from_obs

    cfg = LeRobotMetaworldConfig(task="metaworld-push-v3")
    feats = dataset_features(cfg)
    assert feats["observation.image"]["shape"] == (480, 480, 3)
    obs = {"pixels": np.zeros((480, 480, 3), np.uint8), "agent_pos": np.arange(4, dtype=np.float64)}
    frame = frame_from_obs(obs, cfg, feats)
    assert set(frame) == {"observation.image", "observation.state"}
    assert frame["observation.image"].dtype == np.uint8 and frame["observation.state"].dtype == np.float32


@pytest.mark.slow  # LeRobot's env renders 480x480 with shadows: ~45 s an episode on 2 cores, 500 steps to score
def test_record_demos_through_lerobots_own_metaworld_env(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    proc = run_ok(
        [str(BIN / "lerobot"), "record-demos", "env=metaworld", "env.task=metaworld-push-v3", "episodes=1",
         "repo_id=local/lr_push", f"root={tmp_path / 'data'}", "seed=0"],
        cwd=tmp_path,
    )  # fmt: skip
    assert "expert success rate 1/1" in proc.stdout
    ds = LeRobotDataset("local/lr_push", root=tmp_path / "data")
    assert ds.features["observation.image"]["shape"] == (480, 480, 3)
    assert ds[0]["task"] == "Push the puck to a goal"
    # A checkpoint of LeRobot's own env's features, scored by LeRobot's own lerobot-eval on that env.
    run_ok(
        [str(BIN / "lerobot"), "train", "policy=mlp", "policy.device=cpu", "policy.hidden_dims=[16]",
         "dataset.repo_id=local/lr_push", f"dataset.root={tmp_path / 'data'}", "steps=2", "batch_size=4",
         "num_workers=0", f"output_dir={tmp_path / 'train'}"],
        cwd=tmp_path,
    )  # fmt: skip
    out = tmp_path / "eval"
    run_ok(
        [str(BIN / "lerobot-eval"), f"--policy.path={tmp_path / 'train/checkpoints/last/pretrained_model'}",
         "--env.type=metaworld", "--env.task=metaworld-push-v3", "--eval.n_episodes=1", "--eval.batch_size=1",
         "--eval.use_async_envs=false", "--seed=1000", f"--output_dir={out}"],
        cwd=tmp_path,
    )  # fmt: skip
    info = json.loads((out / "eval_info.json").read_text())
    assert len(info["per_task"][0]["metrics"]["successes"]) == 1


#: A tiny DAgger run on Meta-World from state: Meta-World's scripted expert labels, an mlp learner, one round.
DAGGER_RUN = ["dagger", "env=embodied_metaworld", "env.task=push-v3", "env.episode_length=150",
              "policy.learner.type=mlp", "policy.learner.hidden_dims=[32,32]", "rounds=1", "demo_episodes=2",
              "episodes_per_round=1", "beta=constant:0.5", "steps_per_round=3", "batch_size=8", "eval_episodes=1",
              "n_envs=1", "repo_id=local/dagger_mw"]  # fmt: skip


def test_dagger_labels_with_metaworlds_expert(tmp_path):
    """``lerobot dagger env=embodied_metaworld``: round 0 is Meta-World's expert alone (it solves both seeds, so the
    expert behind ``expert_action()`` is the real one), round 1 mixes the learner in and labels every frame."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_embodied.cli import main

    out = tmp_path / "run"
    assert main([*DAGGER_RUN, f"out={out}"]) == 0
    rounds = json.loads((out / "rounds.json").read_text())["rounds"]
    assert [r["round"] for r in rounds] == [0, 1]
    assert rounds[0]["rollout_success_rate"] == 1.0 and rounds[0]["expert_executed"] == rounds[0]["frames"]
    assert rounds[1]["expert_labels"] == rounds[1]["frames"] > 0  # window labels: one per visited state
    ds = LeRobotDataset("local/dagger_mw", root=out / "dataset")
    assert ds.features["observation.environment_state"]["shape"] == (39,)
    assert {ds[0]["task"], ds[len(ds) - 1]["task"]} == {"Push the puck to a goal"}


def test_tasks_merge_into_one_multitask_dataset_with_their_instructions(tmp_path):
    """Multi-task data the LeRobot way: one ``record-demos`` per task (same features: agent_pos, the 39-dim state),
    then LeRobot's own ``lerobot-edit-dataset --operation.type=merge``; each episode keeps its task's instruction."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_env_embodied import EmbodiedMetaworldEnv

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    tasks = {"push-v3": "Push the puck to a goal", "drawer-open-v3": "Open a drawer"}
    roots = []
    for i, task in enumerate(tasks):
        root = tmp_path / task
        cfg = EmbodiedMetaworldEnv(task=task, episode_length=150)
        record_demos(RecordDemosConfig(env=cfg, episodes=1, repo_id=f"local/mw_{i}", root=str(root), seed=i))
        roots.append(str(root))
    run_ok(
        [str(BIN / "lerobot-edit-dataset"), "--new_repo_id=local/mw_multi", f"--new_root={tmp_path / 'multi'}",
         "--operation.type=merge", "--operation.repo_ids=[local/mw_0,local/mw_1]",
         f"--operation.roots=[{','.join(roots)}]"],
        cwd=tmp_path,
    )  # fmt: skip
    ds = LeRobotDataset("local/mw_multi", root=tmp_path / "multi")
    assert ds.num_episodes == 2
    first = ds.meta.episodes[0]["dataset_to_index"]  # the first frame of the second episode
    assert [ds[0]["task"], ds[first]["task"]] == list(tasks.values())
    assert ds.features["observation.environment_state"]["shape"] == (39,)
