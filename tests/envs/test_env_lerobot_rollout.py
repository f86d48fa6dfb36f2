"""LeRobot's own plumbing on the suite's envs: make_env, preprocess_observation, rollout(), check_env."""

from __future__ import annotations

import gymnasium as gym
import lerobot_env_embodied as le
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from lerobot.envs.factory import make_env
from lerobot.processor import PolicyProcessorPipeline
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from lerobot.scripts.lerobot_eval import rollout
from lerobot.utils.constants import OBS_ENV_STATE, OBS_IMAGE, OBS_STATE


class _VectorExpert(torch.nn.Module):
    """Answers with the vector env's expert labels: (B, A). A plumbing stand-in for a policy."""

    def __init__(self, env: gym.vector.VectorEnv):
        super().__init__()
        self.env = env
        self.tasks: list[str] = []

    def reset(self):
        pass

    def select_action(self, observation: dict) -> torch.Tensor:
        self.tasks = list(observation["task"])
        return torch.from_numpy(np.stack(self.env.call("expert_action")))


@pytest.mark.parametrize(
    "cfg",
    [le.FetchEnv(task="FetchPush-v4"), le.ObstacleEnv(obs_type="pixels_agent_pos", observation_height=32)],
    ids=["fetch-push-state", "obstacle-pixels"],
)
def test_lerobot_rollout_with_expert(cfg):
    env = make_env(cfg, n_envs=2)[cfg.type][0]
    pre, post = cfg.get_env_processors()
    identity = PolicyProcessorPipeline(steps=[])
    identity_action = PolicyProcessorPipeline(
        steps=[], to_transition=policy_action_to_transition, to_output=transition_to_policy_action
    )
    policy = _VectorExpert(env)
    out = rollout(env, policy, pre, post, identity, identity_action, seeds=[0, 1], return_observations=True)
    env.close()
    assert out["success"].any(dim=1).all()
    assert policy.tasks == [le.TASK_DESCRIPTIONS[cfg.task]] * 2
    ds, de, a = le.TASK_DIMS[cfg.task]
    obs = out["observation"]
    assert obs[OBS_STATE].shape[-1] == ds and obs[OBS_ENV_STATE].shape[-1] == de
    assert out["action"].shape[-1] == a
    if cfg.obs_type == "pixels_agent_pos":
        assert obs[OBS_IMAGE].shape[-3:] == (3, 32, 96)


@pytest.mark.parametrize("task", [t for tasks in le.TASKS.values() for t in tasks])
def test_gymnasium_env_checker(task):
    env_type = "obstacle" if task.startswith("Obstacle") else "fetch"
    cfg = le.ObstacleEnv(task=task) if env_type == "obstacle" else le.FetchEnv(task=task)
    env = gym.make(cfg.gym_id, **cfg.gym_kwargs)
    with pytest.warns(UserWarning, match="infinity"):  # unbounded Box, as in gymnasium-robotics
        check_env(env.unwrapped, skip_render_check=False)
    env.close()
