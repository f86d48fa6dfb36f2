"""Meta-World through LeRobot's own MetaworldEnv (``--env.type=embodied_metaworld``): config, observation, expert."""

from __future__ import annotations

import gymnasium as gym
import lerobot_env_embodied as le
import numpy as np
import pytest
from lerobot.envs.configs import EnvConfig
from lerobot.envs.metaworld import MetaworldEnv
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE
from lerobot_env_embodied import metaworld as mw


def _make(**kw):
    cfg = le.EmbodiedMetaworldEnv(**kw)
    return cfg, gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)


def test_config_registry_features_and_errors():
    assert EnvConfig.get_choice_class("embodied_metaworld") is le.EmbodiedMetaworldEnv
    cfg = le.EmbodiedMetaworldEnv(task="metaworld-push-v3")  # LeRobot's prefixed name is accepted
    assert cfg.task == "push-v3"
    assert (cfg.fps, cfg.episode_length, cfg.obs_type, cfg.render_quality) == (80, 500, "state", "fast")
    assert {k: f.shape for k, f in cfg.features.items()} == {
        ACTION: (4,),
        "agent_pos": (4,),
        "environment_state": (39,),
    }
    assert cfg.features_map["environment_state"] == OBS_ENV_STATE
    assert cfg.features_map["agent_pos"] == OBS_STATE
    pix = le.EmbodiedMetaworldEnv(obs_type="pixels_agent_pos", observation_height=24, observation_width=32)
    assert pix.features["pixels"].shape == (24, 32, 3) and pix.features_map["pixels"] == OBS_IMAGE
    assert len(cfg.feature_names["environment_state"]) == 39
    assert mw.task_description("push-v3") == "Push the puck to a goal"
    with pytest.raises(ValueError, match=r"Unknown Meta-World task 'push-v9'.*--env.task=push-v3"):
        le.EmbodiedMetaworldEnv(task="push-v9")
    with pytest.raises(ValueError, match=r"render_quality.*'ugly'.*--env.render_quality=fast"):
        le.EmbodiedMetaworldEnv(render_quality="ugly")
    with pytest.raises(ValueError, match=r"episode_length.*<= 500.*Got 600"):
        le.EmbodiedMetaworldEnv(episode_length=600)


def test_mt10_tasks_are_metaworlds_own_set_and_lerobot_knows_each():
    from metaworld.env_dict import MT10_V3

    assert tuple(MT10_V3) == mw.MT10_TASKS
    assert set(mw.MT10_TASKS) <= set(mw.metaworld_tasks())
    assert all(mw.task_description(t) for t in (*mw.MT10_TASKS, *mw.BENCHMARK_TASKS))


def test_env_is_lerobots_and_observation_is_the_raw_39():
    """The env subclasses LeRobot's MetaworldEnv; environment_state is exactly the raw env's 39-dim observation."""
    _, env = _make(task="push-v3")
    try:
        assert isinstance(env.unwrapped, MetaworldEnv)
        obs, _ = env.reset(seed=3)
        assert set(obs) == {"agent_pos", "environment_state"}  # state mode: nothing rendered
        raw = env.unwrapped._env
        prev = obs["environment_state"][:18].copy()
        for _ in range(3):
            obs, *_ = env.step(env.unwrapped.expert_action())
            es = obs["environment_state"]
            assert es.shape == (39,) and obs["agent_pos"].shape == (4,)
            np.testing.assert_allclose(es[:18], raw._get_curr_obs_combined_no_goal(), atol=1e-6)
            np.testing.assert_allclose(
                es[18:36], prev, atol=1e-6
            )  # the previous frame, as Meta-World stacks it
            np.testing.assert_allclose(es[36:], raw._get_pos_goal(), atol=1e-6)
            np.testing.assert_array_equal(obs["agent_pos"], es[:4])
            prev = es[:18].copy()
    finally:
        env.close()


def test_expert_action_has_no_side_effect_and_seeds_fix_the_scene():
    _, env = _make(task="push-v3")
    try:
        a_obs, _ = env.reset(seed=5)
        qpos = env.unwrapped._env.data.qpos.copy()
        first = env.unwrapped.expert_action()
        second = env.unwrapped.expert_action()
        np.testing.assert_array_equal(first, second)
        np.testing.assert_array_equal(env.unwrapped._env.data.qpos, qpos)
        assert first.shape == (4,) and first.dtype == np.float32 and np.all(np.abs(first) <= 1)
        b_obs, _ = env.reset(seed=5)
        c_obs, _ = env.reset(seed=6)
        np.testing.assert_array_equal(a_obs["environment_state"], b_obs["environment_state"])
        assert not np.allclose(
            a_obs["environment_state"][36:], c_obs["environment_state"][36:]
        )  # another goal
    finally:
        env.close()


@pytest.mark.parametrize("task", ["push-v3", "drawer-open-v3"])
def test_expert_solves_seeds(task):
    """Meta-World's scripted expert through the adapter solves the evaluation seeds (LeRobot's rollout: 10/10)."""
    cfg, env = _make(task=task)
    try:
        for seed in (1000, 1001, 1002):
            env.reset(seed=seed)
            success = False
            for _ in range(cfg.episode_length):
                _, _, terminated, truncated, info = env.step(env.unwrapped.expert_action())
                success = success or bool(info["is_success"])
                if terminated or truncated:
                    break
            assert success, f"{task} seed {seed}"
    finally:
        env.close()


def test_pixels_at_the_chosen_size_and_render_quality():
    frames = {}
    for quality in ("fast", "lerobot"):
        _, env = _make(
            task="push-v3",
            obs_type="pixels_agent_pos",
            observation_height=24,
            observation_width=32,
            render_quality=quality,
        )
        try:
            obs, _ = env.reset(seed=0)
            assert obs["pixels"].shape == (24, 32, 3) and obs["pixels"].dtype == np.uint8
            assert obs["pixels"].std() > 5  # a scene, not a blank frame
            assert env.render().shape == (24, 32, 3)
            model = env.unwrapped._env.model
            assert (model.vis.quality.shadowsize == 0) == (quality == "fast")
            frames[quality] = obs["pixels"].astype(float)
        finally:
            env.close()
    assert np.abs(frames["fast"] - frames["lerobot"]).mean() > 0.1  # shadows / anti-aliasing change the frame


def test_lerobots_own_metaworld_env_gets_the_same_expert():
    """``--env.type=metaworld`` (LeRobot's, built only through create_envs) gets an expert through the adapter that
    rebuilds the 39-dim observation without side effects: equal to our env's, step by step."""
    from lerobot.envs.configs import MetaworldEnv as LeRobotMetaworldConfig
    from lerobot_env_embodied.single_env import make_single_env

    theirs = make_single_env(LeRobotMetaworldConfig(task="metaworld-push-v3"))
    _, ours = _make(task="push-v3")
    try:
        assert isinstance(theirs.unwrapped, MetaworldEnv) and not isinstance(
            theirs.unwrapped, type(ours.unwrapped)
        )
        theirs.reset(seed=1000)
        obs, _ = ours.reset(seed=1000)
        for _ in range(4):
            np.testing.assert_allclose(theirs.adapter.observation(), obs["environment_state"], atol=1e-5)
            action = theirs.expert_action()
            np.testing.assert_allclose(action, ours.unwrapped.expert_action(), atol=1e-6)
            theirs.step(action)
            obs, *_ = ours.step(action)
    finally:
        theirs.close()
        ours.close()
