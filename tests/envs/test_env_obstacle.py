"""The two-mode obstacle task: bimodal expert, straight line and mode-averaging both collide."""

from __future__ import annotations

import lerobot_env_embodied as le
import numpy as np
import pytest
from env_helpers import make, rollout

SEEDS = range(50)


@pytest.fixture
def env():
    e = make("obstacle")
    yield e
    e.close()


def test_expert_is_bimodal(env):
    modes, sides = [], []
    for seed in SEEDS:
        ok, info, _ = rollout(env, seed)
        assert ok and not info["collision"]
        modes.append(info["mode"])
        sides.append(info["detour_side"])
    assert set(modes) == {"left", "right"}
    assert sides == modes  # the expert goes around on its episode's side
    share_left = modes.count("left") / len(modes)
    assert 0.3 <= share_left <= 0.7, share_left


def test_mode_is_seeded(env):
    first = [env.reset(seed=s)[1]["mode"] for s in range(10)]
    again = [env.reset(seed=s)[1]["mode"] for s in range(10)]
    assert first == again


def test_straight_line_collides(env):
    def straight(_env, obs):
        return le.straight_line_action(obs["agent_pos"], obs["environment_state"])

    for seed in range(10):
        ok, info, traj = rollout(env, seed, straight)
        assert not ok and info["collision"] and info["detour_side"] is None
        assert len(traj) < 100  # the collision ended the episode early


def test_mean_of_the_two_modes_collides(env):
    """What an MSE-trained policy learns from 50/50 demonstrations: the average of the two modes' actions."""

    def mean_action(_env, obs):
        a = [
            le.obstacle_expert_action(obs["agent_pos"], obs["environment_state"], s)
            for s in ("left", "right")
        ]
        return 0.5 * (a[0] + a[1])

    collided = [rollout(env, seed, mean_action)[1]["collision"] for seed in range(10)]
    assert all(collided)


def test_expert_keeps_the_side_it_is_already_on():
    goal = np.array([0.0, 0.75])
    # clearly right of centre below the obstacle: continue right even when the episode's mode is "left"
    a = le.obstacle_expert_action(np.array([0.3, -0.4, 0.0, 0.0]), goal, "left")
    assert a[0] > 0
    # near the centre the episode's mode decides
    assert le.obstacle_expert_action(np.array([0.05, -0.8, 0, 0]), goal, "left")[0] < 0
    assert le.obstacle_expert_action(np.array([-0.05, -0.8, 0, 0]), goal, "right")[0] > 0
    # past the obstacle: straight to the goal whatever the mode
    past = np.array([0.3, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(
        le.obstacle_expert_action(past, goal, "left"), le.obstacle_expert_action(past, goal, "right")
    )
    with pytest.raises(ValueError, match="left"):
        le.obstacle_expert_action(past, goal, "up")


def test_expert_recovers_from_a_perturbed_start(env):
    """Drive to a random spot off the expert's path, then let the expert finish the episode."""
    rng = np.random.default_rng(0)
    successes = []
    for seed in range(20):
        env.reset(seed=seed)
        push = rng.uniform(-1, 1, 2).astype(np.float32)
        for _ in range(5):
            _, _, terminated, _, info = env.step(push)
        ok, terminated = info["is_success"], terminated
        while not terminated:
            _, _, terminated, truncated, info = env.step(env.unwrapped.expert_action())
            ok = ok or info["is_success"]
            terminated = terminated or truncated
        successes.append(ok)
    assert np.mean(successes) >= 0.9


def test_info_keys_every_step(env):
    _, info = env.reset(seed=0)
    assert set(info) >= {"is_success", "collision", "mode", "detour_side"}
    assert info["detour_side"] is None
    _, _, _, _, info = env.step(env.unwrapped.expert_action())
    assert type(info["is_success"]) is bool and type(info["collision"]) is bool
