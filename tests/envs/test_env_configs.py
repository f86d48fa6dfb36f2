"""Config contract: registry, validation errors, features, draccus parsing, gym plumbing."""

from __future__ import annotations

from dataclasses import dataclass

import draccus
import gymnasium as gym
import lerobot_env_embodied as le
import numpy as np
import pytest
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env_config
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

EXPECTED_DIMS = {  # task -> (Ds, De, A)
    "FetchReach-v4": (10, 6, 4),  # relative layout (world: 3)
    "FetchPush-v4": (10, 15, 4),
    "FetchPickAndPlace-v4": (10, 15, 4),
    "Obstacle-v0": (4, 2, 2),
}
ALL = [(t, task) for t, tasks in le.TASKS.items() for task in tasks]


def _cfg(env_type: str, **kw) -> EnvConfig:
    return make_env_config(env_type, **kw)


def test_registry_resolves_types():
    assert EnvConfig.get_choice_class("fetch") is le.FetchEnv
    assert EnvConfig.get_choice_class("obstacle") is le.ObstacleEnv
    assert isinstance(_cfg("fetch"), le.FetchEnv)
    assert isinstance(_cfg("obstacle"), le.ObstacleEnv)
    assert set(le.TASKS) == {"fetch", "obstacle"}
    assert set(le.TASKS["fetch"]) == {"FetchReach-v4", "FetchPush-v4", "FetchPickAndPlace-v4"}


def test_defaults():
    f, o = le.FetchEnv(), le.ObstacleEnv()
    assert (f.task, f.fps, f.episode_length, f.obs_type) == ("FetchPush-v4", 25, 50, "state")
    assert (o.task, o.fps, o.episode_length, o.obs_type) == ("Obstacle-v0", 20, 100, "state")
    for c in (f, o):
        assert (c.observation_height, c.observation_width, c.render_mode) == (96, 96, "rgb_array")
        assert not c.randomize.enabled
        assert c.package_name == "lerobot_env_embodied"
        assert c.gym_id == f"lerobot_env_embodied/{c.task}"


@pytest.mark.parametrize(("env_type", "task"), ALL)
@pytest.mark.parametrize("obs_type", ["state", "pixels_agent_pos"])
def test_features_match_env(env_type, task, obs_type):
    cfg = _cfg(env_type, task=task, obs_type=obs_type, observation_height=48, observation_width=64)
    ds, de, a = EXPECTED_DIMS[task]
    assert cfg.features[ACTION].shape == (a,)
    assert cfg.features["agent_pos"].shape == (ds,)
    assert cfg.features["environment_state"].shape == (de,)
    assert cfg.features_map == {
        ACTION: ACTION,
        "agent_pos": OBS_STATE,
        "environment_state": OBS_ENV_STATE,
        "pixels": OBS_IMAGE,
    }
    assert set(cfg.features) <= set(cfg.features_map)
    if obs_type == "pixels_agent_pos":
        assert cfg.features["pixels"].shape == (48, 64, 3)
    else:
        assert "pixels" not in cfg.features
    if obs_type == "state":  # the env agrees with the advertised features (pixels: see test_rendering)
        env = gym.make(cfg.gym_id, **cfg.gym_kwargs)
        obs, info = env.reset(seed=0)
        assert set(obs) == {"agent_pos", "environment_state"}
        assert obs["agent_pos"].shape == (ds,) and obs["agent_pos"].dtype == np.float32
        assert obs["environment_state"].shape == (de,) and obs["environment_state"].dtype == np.float32
        assert env.action_space.shape == (a,) and env.action_space.dtype == np.float32
        assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
        assert type(info["is_success"]) is bool
        _, _, _, _, info = env.step(env.action_space.sample())
        assert type(info["is_success"]) is bool
        assert env.spec.max_episode_steps == cfg.episode_length
        assert env.metadata["render_fps"] == cfg.fps
        desc = env.get_wrapper_attr("task_description")
        assert isinstance(desc, str) and len(desc.split()) >= 3
        env.close()


def test_task_descriptions():
    assert le.TASK_DESCRIPTIONS["FetchPush-v4"] == "push the block to the red target"
    assert set(le.TASK_DESCRIPTIONS) == {task for _, task in ALL}


def test_unknown_task_names_valid_tasks():
    with pytest.raises(ValueError, match="FetchPsh-v4") as err:
        le.FetchEnv(task="FetchPsh-v4")
    for task in le.TASKS["fetch"]:
        assert task in str(err.value)
    with pytest.raises(ValueError, match="Obstacle-v0"):
        le.ObstacleEnv(task="FetchPush-v4")


def test_bad_obs_type_and_ranges():
    with pytest.raises(ValueError, match=r"'pixels'.*--env.obs_type=state"):
        le.FetchEnv(obs_type="pixels")
    with pytest.raises(ValueError, match=r"friction.*\[1.5, 0.5\].*swap"):
        le.RandomizationConfig(friction=[1.5, 0.5])
    with pytest.raises(ValueError, match=r"mass_scale.*two numbers"):
        le.RandomizationConfig(mass_scale=[1.0])
    with pytest.raises(ValueError, match=r"damping_scale.*0 < low"):
        le.RandomizationConfig(damping_scale=[-1.0, 2.0])
    with pytest.raises(ValueError, match="observation_height"):
        le.ObstacleEnv(observation_height=0)


def test_draccus_command_line():
    @dataclass
    class Cli:
        env: EnvConfig

    cli = draccus.parse(
        Cli,
        args=[
            "--env.type=fetch",
            "--env.task=FetchReach-v4",
            "--env.obs_type=pixels_agent_pos",
            "--env.randomize.friction=[0.5,1.5]",
            "--env.randomize.mass_scale=[0.8,1.2]",
        ],
    )
    assert isinstance(cli.env, le.FetchEnv)
    assert cli.env.task == "FetchReach-v4"
    assert cli.env.randomize.friction == [0.5, 1.5] and cli.env.randomize.mass_scale == [0.8, 1.2]
    assert cli.env.randomize.damping_scale is None
    assert cli.env.features["pixels"].shape == (96, 96, 3)
    assert cli.env.features["environment_state"].shape == (6,)
    cli = draccus.parse(Cli, args=["--env.type=obstacle"])
    assert isinstance(cli.env, le.ObstacleEnv)


def test_create_envs_and_vector_expert_call():
    cfg = le.FetchEnv(task="FetchPush-v4")
    envs = cfg.create_envs(n_envs=2)["fetch"][0]
    try:
        assert isinstance(envs, gym.vector.SyncVectorEnv)
        obs, _info = envs.reset(seed=[0, 1])
        assert obs["agent_pos"].shape == (2, 10) and obs["environment_state"].shape == (2, 15)
        actions = envs.call("expert_action")
        assert len(actions) == 2
        for i, a in enumerate(actions):
            assert a.shape == (4,) and a.dtype == np.float32
            np.testing.assert_array_equal(a, envs.envs[i].unwrapped.expert_action())
        assert not np.allclose(obs["environment_state"][0], obs["environment_state"][1])  # seeds 0 and 1
        assert list(envs.call("task_description")) == ["push the block to the red target"] * 2
        assert envs.call("_max_episode_steps")[0] == 50
        envs.step(np.stack(actions))
    finally:
        envs.close()
