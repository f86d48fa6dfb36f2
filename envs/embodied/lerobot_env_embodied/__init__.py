"""lerobot_env_embodied: MuJoCo tasks for LeRobot 0.6 with scripted privileged experts and domain randomization.

Importing this package registers the LeRobot env types ``fetch`` and ``obstacle`` (``--env.type=...``) and the gym
ids ``lerobot_env_embodied/<task>`` (async vector-env workers re-import it, so registration lives here).

    import gymnasium as gym
    import lerobot_env_embodied
    cfg = lerobot_env_embodied.FetchEnv(task="FetchPush-v4")
    env = gym.make(cfg.gym_id, **cfg.gym_kwargs)
    obs, info = env.reset(seed=0)         # obs["agent_pos"] (10,), obs["environment_state"] (15,)
    a = env.unwrapped.expert_action()     # (4,) float32 in [-1, 1]
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    # Headless default; must be set before mujoco is first imported to take effect.
    os.environ["MUJOCO_GL"] = "egl"

import gymnasium as gym

from lerobot_env_embodied import metaworld as _metaworld
from lerobot_env_embodied.configs import (
    PACKAGE_NAME,
    TASK_DIMS,
    TASKS,
    FetchEnv,
    ObstacleEnv,
    RandomizationConfig,
)
from lerobot_env_embodied.fetch import (
    FETCH_EXPERTS,
    FETCH_TASK_DESCRIPTIONS,
    FetchTaskEnv,
    fetch_expert_action,
    split_fetch_obs,
)
from lerobot_env_embodied.floor import do_nothing_floor
from lerobot_env_embodied.metaworld import EmbodiedMetaworldEnv
from lerobot_env_embodied.obstacle import (
    OBSTACLE_TASK_DESCRIPTIONS,
    ObstacleTaskEnv,
    obstacle_expert_action,
    straight_line_action,
)
from lerobot_env_embodied.perturbation import PerturbationConfig

__version__ = "0.1.0"

TASK_DESCRIPTIONS: dict[str, str] = {**FETCH_TASK_DESCRIPTIONS, **OBSTACLE_TASK_DESCRIPTIONS}


def _register_gym_ids() -> None:
    from lerobot_env_embodied import fetch, obstacle

    entry_points = {
        "fetch": ("lerobot_env_embodied.fetch:FetchTaskEnv", fetch.DEFAULT_EPISODE_LENGTH),
        "obstacle": ("lerobot_env_embodied.obstacle:ObstacleTaskEnv", obstacle.DEFAULT_EPISODE_LENGTH),
    }
    for env_type, (entry_point, max_steps) in entry_points.items():
        for task in TASKS[env_type]:
            gym_id = f"{PACKAGE_NAME}/{task}"
            if gym_id not in gym.registry:
                gym.register(
                    id=gym_id, entry_point=entry_point, max_episode_steps=max_steps, kwargs={"task": task}
                )


_register_gym_ids()
_metaworld.register_gym_ids()


def expert_action(env: gym.Env):
    """The env's expert's action (A,) float32 for ``env``'s current state (any wrapper stack of a suite env)."""
    return env.unwrapped.expert_action()


__all__ = [
    "FETCH_EXPERTS",
    "TASKS",
    "TASK_DESCRIPTIONS",
    "TASK_DIMS",
    "EmbodiedMetaworldEnv",
    "FetchEnv",
    "FetchTaskEnv",
    "ObstacleEnv",
    "ObstacleTaskEnv",
    "PerturbationConfig",
    "RandomizationConfig",
    "do_nothing_floor",
    "expert_action",
    "fetch_expert_action",
    "obstacle_expert_action",
    "split_fetch_obs",
    "straight_line_action",
]
