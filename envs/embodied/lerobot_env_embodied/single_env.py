"""One gym env with ``expert_action()`` from any LeRobot env config, for the commands that step a single env.

The suite's own env types register gym ids, so ``gym.make(cfg.gym_id)`` builds them. Some of LeRobot's env types
build only through ``cfg.create_envs`` (Meta-World: ``--env.type=metaworld``); :func:`make_single_env` then takes
the one env out of the vector env it returns, caps it at ``cfg.episode_length`` steps, and, where LeRobot's env has a
scripted policy but no ``expert_action()``, adds one (:class:`ExpertWrapper`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from lerobot_env_embodied._lifecycle import track


class ExpertWrapper(gym.Wrapper):
    """Gives an env ``expert_action()`` through an adapter that watches resets and steps (see the adapters)."""

    def __init__(self, env: gym.Env, adapter):
        super().__init__(env)
        self.adapter = adapter

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self.adapter.after_reset()
        return out

    def step(self, action):
        self.adapter.before_step()
        return self.env.step(action)

    def expert_action(self) -> np.ndarray:
        """The expert's action (A,) for the current state."""
        return self.adapter.expert_action()


def _adapter_for(env: gym.Env):
    """An expert adapter for an env of LeRobot's that has a scripted policy, or None."""
    try:
        from lerobot.envs.metaworld import MetaworldEnv
    except ImportError:  # Meta-World not installed: no env of that kind can exist
        return None
    if isinstance(env.unwrapped, MetaworldEnv) and not hasattr(env.unwrapped, "expert_action"):
        from lerobot_env_embodied.metaworld_env import LeRobotMetaworldExpert

        return LeRobotMetaworldExpert(env.unwrapped)
    return None


def make_single_env(cfg) -> gym.Env:
    """One env for ``cfg`` (a LeRobot ``EnvConfig``): ``gym.make`` where its gym id is registered, else the first env
    of ``cfg.create_envs(n_envs=1)`` capped at ``cfg.episode_length``, with ``expert_action()`` where one exists.

    Raises:
        ValueError: when the env can be built neither way (naming the env type and task).
    """
    if cfg.gym_id in gym.registry:
        return gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)
    try:
        vec_by_group = cfg.create_envs(n_envs=1, use_async_envs=False)
    except (ImportError, ModuleNotFoundError, gym.error.Error) as e:
        raise ValueError(f"env {cfg.type!r} task {cfg.task!r} cannot be built here: {e}") from e
    vec = next(iter(next(iter(vec_by_group.values())).values()))
    env = vec.envs[0]
    steps = getattr(cfg, "episode_length", None) or getattr(env, "_max_episode_steps", None)
    if steps:
        env = gym.wrappers.TimeLimit(env, max_episode_steps=int(steps))
    track(env)  # LeRobot's env renders through EGL: close it before EGL shuts down
    adapter = _adapter_for(env)
    return ExpertWrapper(env, adapter) if adapter is not None else env
