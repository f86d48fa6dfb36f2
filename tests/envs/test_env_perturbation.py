"""Test-time perturbations (``--env.perturb.*``): off by default, seeded, the shove moves the block sideways."""

from __future__ import annotations

import lerobot_env_embodied as le
import numpy as np
import pytest
from env_helpers import make
from lerobot_env_embodied.perturbation import shove_offset


def _block_xy(env) -> np.ndarray:
    u = env.unwrapped._raw.unwrapped
    return u._utils.get_joint_qpos(u.model, u.data, "object0:joint")[:2].copy()


def _states(env, seed: int, steps: int, action=None) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        obs, *_ = env.step(np.zeros(4) if action is None else action)
        out.append(np.concatenate([obs["agent_pos"], obs["environment_state"]]))
    return np.stack(out)  # (T, Ds + De)


def test_off_by_default_gives_the_nominal_episode():
    a, b = (
        make("fetch", task="FetchPush-v4"),
        make("fetch", task="FetchPush-v4", perturb={"action_noise": 0.0}),
    )
    np.testing.assert_array_equal(_states(a, 3, 5), _states(b, 3, 5))


def test_action_noise_moves_a_still_arm_and_is_the_same_for_a_seed():
    env = make("fetch", task="FetchPush-v4", perturb={"action_noise": 0.3})
    first, again = _states(env, 5, 6), _states(env, 5, 6)
    np.testing.assert_array_equal(first, again)  # the noise is drawn from the reset seed
    still = _states(make("fetch", task="FetchPush-v4"), 5, 6)
    assert np.abs(first[:, :3] - still[:, :3]).max() > 1e-3  # the gripper moved although the policy said zero
    assert not np.array_equal(first, _states(env, 6, 6)[:, :])


def test_shove_moves_the_block_sideways_of_its_line_to_the_goal_at_the_given_step():
    env = make("fetch", task="FetchPush-v4", perturb={"shove": 0.05, "shove_step": 3})
    env.reset(seed=11)
    u = env.unwrapped._raw.unwrapped
    for _ in range(3):
        env.step(np.zeros(4))
    before = _block_xy(env)
    env.step(np.zeros(4))
    moved = _block_xy(env) - before
    assert np.linalg.norm(moved) == pytest.approx(0.05, abs=0.005)
    to_goal = u.goal[:2] - before
    cos = abs(moved @ to_goal) / (np.linalg.norm(moved) * np.linalg.norm(to_goal))
    assert cos < 0.1  # perpendicular to block -> goal


def test_shove_offset_is_perpendicular_and_has_the_asked_length():
    off = shove_offset(np.array([0.0, 0.0]), np.array([1.0, 0.0]), 0.05, -1.0)
    np.testing.assert_allclose(off, [0.0, -0.05], atol=1e-12)
    np.testing.assert_allclose(shove_offset(np.zeros(2), np.zeros(2), 0.02, 1.0), [0.0, 0.02], atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"task": "FetchReach-v4", "perturb": {"shove": 0.05}}, "has none"),
        ({"perturb": {"action_noise": -0.1}}, "perturb.action_noise"),
        ({"perturb": {"shove": float("nan")}}, "perturb.shove"),
        ({"perturb": {"shove_step": -2}}, "perturb.shove_step"),
        ({"perturb": {"gust": 1.0}}, "Unknown perturbation key"),
    ],
)
def test_bad_perturbations_are_refused_with_the_fix(kwargs, needle):
    with pytest.raises((ValueError, TypeError), match=needle):
        le.FetchEnv(**kwargs)
