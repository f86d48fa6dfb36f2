"""Scripted privileged experts: success rates on seeds 0..49, statelessness, the plain-function form."""

from __future__ import annotations

import lerobot_env_embodied as le
import numpy as np
import pytest
from env_helpers import make, rollout

SEEDS = range(50)
ALL = [(t, task) for t, tasks in le.TASKS.items() for task in tasks]


@pytest.mark.parametrize(("env_type", "task"), ALL)
def test_expert_success_rate(env_type, task):
    env = make(env_type, task=task)
    successes = [rollout(env, seed, stop_on_success=True)[0] for seed in SEEDS]
    env.close()
    rate = float(np.mean(successes))
    failed = [s for s, ok in zip(SEEDS, successes) if not ok]
    assert rate >= 0.95, f"{task}: expert success {rate:.2f} on seeds 0..49, failed seeds {failed}"


@pytest.mark.parametrize(("env_type", "task"), ALL)
def test_expert_is_a_pure_function_of_state(env_type, task):
    """Calling the expert twice gives the same action and leaves the simulator untouched."""
    env = make(env_type, task=task)
    env.reset(seed=3)
    u = env.unwrapped
    data = u._raw.data if env_type == "fetch" else u.data
    for _ in range(5):
        before = (data.qpos.copy(), data.qvel.copy(), data.time)
        a1 = u.expert_action()
        a2 = u.expert_action()
        np.testing.assert_array_equal(a1, a2)
        np.testing.assert_array_equal(before[0], data.qpos)
        np.testing.assert_array_equal(before[1], data.qvel)
        assert before[2] == data.time
        assert a1.dtype == np.float32 and a1.shape == env.action_space.shape
        assert np.all(np.abs(a1) <= 1.0)
        _obs, *_ = env.step(a1)
    # a second env in the same state (same seed, same actions) gets the same label
    env2 = make(env_type, task=task)
    env2.reset(seed=3)
    for _ in range(5):
        env2.step(env2.unwrapped.expert_action())
    np.testing.assert_array_equal(env.unwrapped.expert_action(), env2.unwrapped.expert_action())
    env.close()
    env2.close()


@pytest.mark.parametrize("task", le.TASKS["fetch"])
def test_fetch_plain_function_matches_env(task):
    env = make("fetch", task=task)
    obs, _ = env.reset(seed=7)
    for _ in range(10):
        label = le.fetch_expert_action(task, obs["agent_pos"], obs["environment_state"])
        np.testing.assert_allclose(label, env.unwrapped.expert_action(), atol=1e-5)
        obs, *_ = env.step(label)
    env.close()


def test_fetch_expert_labels_off_distribution_states():
    """The expert labels states it would never visit itself (here: after random actions) and still recovers."""
    env = make("fetch", task="FetchReach-v4")
    rng = np.random.default_rng(0)
    successes = []
    for seed in range(10):
        env.reset(seed=seed)
        for _ in range(10):  # drive somewhere random first
            env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        ok = False
        for _ in range(20):
            _, _, _, _, info = env.step(env.unwrapped.expert_action())
            ok = ok or info["is_success"]
        successes.append(ok)
    env.close()
    assert np.mean(successes) >= 0.9


def test_fetch_expert_rejects_unknown_task():
    with pytest.raises(ValueError, match="FetchReach-v4"):
        le.fetch_expert_action("FetchSlide-v4", np.zeros(10), np.zeros(15))


@pytest.mark.parametrize(("env_type", "task"), ALL)
def test_seeded_episodes_are_deterministic(env_type, task):
    """Same seed -> bit-identical observations, with randomization on as well."""
    rnd = le.RandomizationConfig(friction=[0.5, 1.5], mass_scale=[0.8, 1.2], damping_scale=[0.8, 1.2])
    runs = []
    for _ in range(2):
        env = make(env_type, task=task, randomize=rnd)
        _, info, traj = rollout(env, 11)
        env.close()
        runs.append(
            (info, np.concatenate([np.concatenate([o["agent_pos"], o["environment_state"]]) for o in traj]))
        )
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert runs[0][0]["is_success"] == runs[1][0]["is_success"]


def test_fetch_slide_is_not_offered():
    with pytest.raises(ValueError, match="FetchPickAndPlace-v4"):
        le.FetchEnv(task="FetchSlide-v4")
    with pytest.raises(ValueError, match="FetchPush-v4"):
        le.FetchTaskEnv(task="FetchSlide-v4")
