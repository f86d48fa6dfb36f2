"""Pixel observations and render(): MuJoCo EGL offscreen, shadows off, size from the config."""

from __future__ import annotations

import lerobot_env_embodied as le
import numpy as np
import pytest
from env_helpers import make


@pytest.mark.parametrize(("env_type", "task"), [("fetch", "FetchPush-v4"), ("obstacle", "Obstacle-v0")])
def test_pixels_observation(env_type, task):
    env = make(env_type, task=task, obs_type="pixels_agent_pos", observation_height=64, observation_width=80)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"agent_pos", "environment_state", "pixels"}
    assert obs["pixels"].shape == (64, 80, 3) and obs["pixels"].dtype == np.uint8
    assert env.observation_space["pixels"].shape == (64, 80, 3)
    assert obs["pixels"].std() > 5  # not a blank frame
    first = obs["pixels"]
    for _ in range(5):
        obs, *_ = env.step(env.unwrapped.expert_action())
    assert obs["pixels"].shape == (64, 80, 3)
    assert np.any(obs["pixels"] != first)  # the scene moved
    frame = env.render()
    assert frame.shape == (64, 80, 3) and frame.dtype == np.uint8
    m = env.unwrapped._raw.model if env_type == "fetch" else env.unwrapped.model
    assert m.vis.quality.shadowsize == 0
    env.close()


def test_state_env_renders_too():
    env = make("obstacle")
    env.reset(seed=0)
    assert env.render().shape == (96, 96, 3)
    env.close()


def test_same_seed_same_pixels():
    cfg = {"obs_type": "pixels_agent_pos", "observation_height": 32, "observation_width": 32}
    a = make("obstacle", **cfg).reset(seed=4)[0]["pixels"]
    b = make("obstacle", **cfg).reset(seed=4)[0]["pixels"]
    np.testing.assert_array_equal(a, b)
    assert le.ObstacleEnv(**cfg).features["pixels"].shape == (32, 32, 3)
