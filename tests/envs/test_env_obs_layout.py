"""Fetch observation layouts: what each entry means, the expert reads both, and mismatches fail with both names."""

from __future__ import annotations

import json

import gymnasium as gym
import lerobot_env_embodied as le
import numpy as np
import pytest
from lerobot_env_embodied import fetch

from lerobot_embodied.args import CliError
from lerobot_embodied.obs_layout import check_dataset_on_env, check_policy_on_env


def _raw_obs(env) -> dict:
    return env.unwrapped._raw._get_obs()


@pytest.mark.parametrize("task", ["FetchPush-v4", "FetchPickAndPlace-v4"])
def test_relative_layout_entries_mean_what_their_names_say(task):
    cfg = le.FetchEnv(task=task)
    assert cfg.obs_layout == "relative"
    env = gym.make(cfg.gym_id, **cfg.gym_kwargs)
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        obs, *_ = env.step(env.unwrapped.expert_action())
    raw = _raw_obs(env)
    names = cfg.feature_names["environment_state"]
    e = dict(zip(names, obs["environment_state"].astype(np.float64), strict=True))
    grip, block, goal = raw["observation"][0:3], raw["observation"][3:6], raw["desired_goal"]
    for i, axis in enumerate("xyz"):
        assert e[f"block_{axis}"] == pytest.approx(block[i], abs=1e-6)
        assert e[f"block_minus_gripper_{axis}"] == pytest.approx(block[i] - grip[i], abs=1e-6)
        assert e[f"goal_minus_block_{axis}"] == pytest.approx(goal[i] - block[i], abs=1e-6)
        assert e[f"goal_{axis}"] == pytest.approx(goal[i], abs=1e-6)
    # block velocity in the world frame: gymnasium-robotics' object_velp is relative to the gripper
    velp_world = raw["observation"][14:17] + raw["observation"][20:23]
    assert obs["environment_state"][9:12] == pytest.approx(velp_world.astype(np.float32), abs=1e-6)
    assert not any("euler" in n or "angvel" in n for n in names)  # nothing that wraps at +-pi
    env.close()


def test_reach_relative_has_goal_minus_gripper_and_world_keeps_the_goal_only():
    rel, world = le.FetchEnv(task="FetchReach-v4"), le.FetchEnv(task="FetchReach-v4", obs_layout="world")
    assert rel.features["environment_state"].shape == (6,) and world.features["environment_state"].shape == (
        3,
    )
    env = gym.make(rel.gym_id, **rel.gym_kwargs)
    obs, _ = env.reset(seed=0)
    raw = _raw_obs(env)
    assert obs["environment_state"][3:6] == pytest.approx(
        raw["desired_goal"] - raw["observation"][0:3], abs=1e-6
    )
    env.close()


@pytest.mark.parametrize("task", fetch.FETCH_TASKS)
def test_expert_is_the_same_in_both_layouts(task):
    """The layouts keep the block at 0:3 and the goal last: the scripted expert labels states identically."""
    cfg = le.FetchEnv(task=task)
    env = gym.make(cfg.gym_id, **cfg.gym_kwargs)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        raw = _raw_obs(env)
        a_rel = fetch.fetch_expert_action(task, *fetch.split_fetch_obs(task, raw, "relative"))
        a_world = fetch.fetch_expert_action(task, *fetch.split_fetch_obs(task, raw, "world"))
        np.testing.assert_array_equal(a_rel, a_world)
    env.close()


def test_world_layout_is_the_older_one():
    raw = {"observation": np.arange(25, dtype=np.float64), "desired_goal": np.array([100.0, 101, 102])}
    _, env_state = fetch.split_fetch_obs("FetchPush-v4", raw, "world")
    np.testing.assert_array_equal(env_state, [3, 4, 5, 11, 12, 13, 14, 15, 16, 17, 18, 19, 100, 101, 102])
    assert fetch.fetch_layout_of(fetch.fetch_env_state_names("FetchPush-v4", "world")) == "world"
    assert fetch.fetch_layout_of(["environment_state_0"]) is None


def test_unknown_layout_names_the_choices():
    with pytest.raises(ValueError, match=r"Unknown Fetch observation layout 'polar'.*relative.*world"):
        le.FetchEnv(task="FetchPush-v4", obs_layout="polar")


def _fake_dataset(root, layout: str, task: str = "FetchPush-v4"):
    names = fetch.fetch_env_state_names(task, layout)
    feats = {"observation.environment_state": {"dtype": "float32", "shape": [len(names)], "names": names}}
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text(json.dumps({"features": feats}))
    return root


def test_checkpoint_from_the_other_layout_fails_naming_both(tmp_path):
    data = _fake_dataset(tmp_path / "data", "world")
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "train_config.json").write_text(json.dumps({"dataset": {"root": str(data)}}))
    with pytest.raises(
        CliError, match=r"policy .* expects the Fetch 'world' layout.*gives the Fetch 'relative' layout"
    ):
        check_policy_on_env(ckpt, le.FetchEnv(task="FetchPush-v4"))
    check_policy_on_env(ckpt, le.FetchEnv(task="FetchPush-v4", obs_layout="world"))  # same layout: fine


def test_legacy_train_config_env_section_means_world(tmp_path):
    (tmp_path / "train_config.json").write_text(
        json.dumps({"env": {"type": "fetch", "task": "FetchPush-v4"}})
    )
    with pytest.raises(CliError, match="obs_layout=world"):
        check_policy_on_env(tmp_path, le.FetchEnv(task="FetchPush-v4"))


def test_training_on_a_dataset_of_the_other_layout_is_refused(tmp_path):
    data = _fake_dataset(tmp_path / "data", "relative")
    with pytest.raises(CliError, match=r"dataset .* holds the Fetch 'relative' layout.*'world' layout"):
        check_dataset_on_env(data, le.FetchEnv(task="FetchPush-v4", obs_layout="world"))
    check_dataset_on_env(data, le.FetchEnv(task="FetchPush-v4"))


@pytest.mark.parametrize("command", ["eval", "compare"])
def test_front_door_refuses_a_checkpoint_of_the_other_layout_before_any_rollout(command, tmp_path, capsys):
    from lerobot_embodied.cli import main

    (tmp_path / "train_config.json").write_text(
        json.dumps({"env": {"type": "fetch", "task": "FetchPush-v4"}})
    )
    argv = {
        "eval": ["eval", f"policy.path={tmp_path}", "env=fetch", "env.task=FetchPush-v4", "eval.n_episodes=1"],
        "compare": ["compare", f"policy_a={tmp_path}", f"policy_b={tmp_path}", "env=fetch", "trials=2",
                    f"out={tmp_path / 'cmp'}"],
    }[command]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "expects the Fetch 'world' layout" in err and "gives the Fetch 'relative' layout" in err
    assert not (tmp_path / "cmp").exists()
