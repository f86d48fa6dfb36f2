"""A blocked gripper's finger readings (physics noise) are reported as exactly 0; a working gripper's are not."""

import gymnasium as gym
import numpy as np
import pytest
from lerobot_env_embodied import FetchEnv
from lerobot_env_embodied.fetch import fetch_gripper_blocked


@pytest.mark.parametrize("task", ["FetchReach-v4", "FetchPush-v4", "FetchPickAndPlace-v4"])
def test_finger_dims_are_zero_only_when_the_gripper_is_blocked(task):
    cfg = FetchEnv(task=task)
    env = gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)
    try:
        obs, _ = env.reset(seed=0)
        fingers = [obs["agent_pos"][6:10]]
        for _ in range(15):
            obs, *_ = env.step(env.get_wrapper_attr("expert_action")())
            fingers.append(obs["agent_pos"][6:10])
    finally:
        env.close()
    fingers = np.stack(fingers)  # (16, 4)
    if fetch_gripper_blocked(task):
        assert np.array_equal(fingers, np.zeros_like(fingers))
    else:
        assert np.abs(fingers[1:, :2]).min() > 0.01  # the fingers open after reset: real, moving readings
