"""``env.objective=reach``: FetchReach's objective, instruction and expert in another Fetch task's scene."""

from __future__ import annotations

import gymnasium as gym
import lerobot_env_embodied as le
import numpy as np
import pytest


def _make(**kw):
    cfg = le.FetchEnv(task="FetchPush-v4", **kw)
    return gym.make(cfg.gym_id, **cfg.gym_kwargs)


def test_reach_objective_in_the_push_scene_shares_its_states_and_changes_instruction_and_success():
    push, reach = _make(), _make(objective="reach")
    assert push.unwrapped.task_description == "push the block to the red target"
    assert reach.unwrapped.task_description == "move the gripper to the red target"
    op, _ = push.reset(seed=2)
    orc, _ = reach.reset(seed=2)
    for key in op:  # the same start: only the instruction tells the two objectives apart
        np.testing.assert_array_equal(orc[key], op[key])
    assert not np.allclose(reach.unwrapped.expert_action(), push.unwrapped.expert_action())
    reached = False
    for _ in range(50):
        _, reward, *_, info = reach.step(reach.unwrapped.expert_action())
        raw = reach.unwrapped._raw._get_obs()
        near = np.linalg.norm(raw["observation"][0:3] - raw["desired_goal"]) < 0.05
        assert info["is_success"] == near and reward == (0.0 if near else -1.0)  # the gripper's test
        reached = reached or info["is_success"]
    assert reached
    push.close()
    reach.close()


def test_unknown_objective_names_the_choices():
    with pytest.raises(
        ValueError, match=r"Unknown Fetch objective 'stack'.*\['reach'\].*env.objective=reach"
    ):
        le.FetchEnv(task="FetchPush-v4", objective="stack")
    assert le.FetchEnv(task="FetchPush-v4", objective="reach").gym_kwargs["objective"] == "reach"
