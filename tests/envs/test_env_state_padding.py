"""``env.env_state_dim``: Fetch's environment_state zero-padded to one width, so tasks share a dataset and a policy."""

from __future__ import annotations

import json

import gymnasium as gym
import lerobot_env_embodied as le
import numpy as np
import pytest
from lerobot_env_embodied import fetch

from lerobot_embodied.args import CliError
from lerobot_embodied.obs_layout import check_dataset_on_env, check_policy_on_env


def test_reach_padded_to_pushs_width_keeps_its_entries_then_zeros():
    plain, padded = le.FetchEnv(task="FetchReach-v4"), le.FetchEnv(task="FetchReach-v4", env_state_dim=15)
    assert padded.features["environment_state"].shape == (15,)
    assert padded.feature_names["environment_state"] == [f"environment_state_{i}" for i in range(15)]
    assert padded.gym_kwargs["env_state_dim"] == 15 and plain.gym_kwargs["env_state_dim"] is None
    a, b = gym.make(plain.gym_id, **plain.gym_kwargs), gym.make(padded.gym_id, **padded.gym_kwargs)
    assert b.observation_space["environment_state"].shape == (15,)
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    for _ in range(3):
        np.testing.assert_array_equal(ob["environment_state"][:6], oa["environment_state"])
        np.testing.assert_array_equal(ob["environment_state"][6:], np.zeros(9, np.float32))
        np.testing.assert_array_equal(ob["agent_pos"], oa["agent_pos"])
        act = a.unwrapped.expert_action()
        np.testing.assert_array_equal(b.unwrapped.expert_action(), act)  # the expert reads the raw state
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)
    a.close()
    b.close()


def test_padding_to_the_native_width_changes_nothing_but_the_names():
    cfg = le.FetchEnv(task="FetchPush-v4", env_state_dim=15)
    assert cfg.features["environment_state"].shape == (15,)
    assert fetch.fetch_layout_of(cfg.feature_names["environment_state"]) is None  # generic: says no layout
    state = np.arange(15, dtype=np.float32)
    assert fetch.pad_env_state(state, 15) is state and fetch.pad_env_state(state, None) is state


@pytest.mark.parametrize("bad", [5, 0, -1, True])
def test_a_width_below_the_tasks_own_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match=r"at least FetchReach-v4's 6 entries.*env_state_dim=15"):
        le.FetchEnv(task="FetchReach-v4", env_state_dim=bad)


def _padded_checkpoint(tmp_path):
    """A checkpoint folder as `lerobot train` writes it for a padded multi-task dataset (generic names)."""
    names = fetch.padded_env_state_names(15)
    data = tmp_path / "data"
    (data / "meta").mkdir(parents=True)
    feats = {"observation.environment_state": {"dtype": "float32", "shape": [15], "names": names}}
    (data / "meta" / "info.json").write_text(json.dumps({"features": feats}))
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "train_config.json").write_text(json.dumps({
        "dataset": {"root": str(data)},
        "env": {"type": "fetch", "task": "FetchPush-v4", "obs_layout": "relative", "env_state_dim": 15}}))  # fmt: skip
    (ckpt / "config.json").write_text(json.dumps({"input_features": {
        "observation.state": {"type": "STATE", "shape": [10]},
        "observation.environment_state": {"type": "ENV", "shape": [15]}}}))  # fmt: skip
    return ckpt, data


@pytest.mark.parametrize("task", ["FetchReach-v4", "FetchPush-v4"])
def test_a_padded_multitask_checkpoint_runs_on_either_padded_env(tmp_path, task):
    ckpt, data = _padded_checkpoint(tmp_path)
    check_policy_on_env(ckpt, le.FetchEnv(task=task, env_state_dim=15))
    check_dataset_on_env(data, le.FetchEnv(task=task, env_state_dim=15))


def test_a_padded_checkpoint_on_an_unpadded_env_is_refused_naming_the_flag(tmp_path):
    ckpt, _ = _padded_checkpoint(tmp_path)
    with pytest.raises(CliError, match=r"15 entries trained, 6 given.*env.env_state_dim=15"):
        check_policy_on_env(ckpt, le.FetchEnv(task="FetchReach-v4"))
