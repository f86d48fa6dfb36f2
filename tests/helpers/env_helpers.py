"""Shared helpers of the env tests: make one env from a config, roll out a controller."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import lerobot_env_embodied as le
import numpy as np


def make(env_type: str, **kwargs) -> gym.Env:
    """One env through ``gym.make(cfg.gym_id, **cfg.gym_kwargs)``, exactly as the config advertises."""
    cfg = le.FetchEnv(**kwargs) if env_type == "fetch" else le.ObstacleEnv(**kwargs)
    return gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)


def rollout(
    env: gym.Env,
    seed: int,
    controller: Callable[[gym.Env, dict], np.ndarray] | None = None,
    *,
    stop_on_success: bool = False,
) -> tuple[bool, dict, list[dict]]:
    """Run one episode (expert by default); returns (success at any step, last info, observations).

    Success at any step is LeRobot's eval definition, so ``stop_on_success`` may end the episode there.
    """
    obs, info = env.reset(seed=seed)
    observations = [obs]
    success = info["is_success"]
    while True:
        action = env.unwrapped.expert_action() if controller is None else controller(env, obs)
        obs, _, terminated, truncated, info = env.step(action)
        observations.append(obs)
        success = success or info["is_success"]
        if terminated or truncated or (stop_on_success and success):
            return success, info, observations
