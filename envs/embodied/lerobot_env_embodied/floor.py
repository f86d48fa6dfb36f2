"""The do-nothing floor: which seeds a policy that never moves already solves.

About 9% of FetchPush-v4 seeds start with the object in the goal, so a success count means little without it:
every success figure of the suite is printed beside this floor and the successes beyond it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence


def do_nothing_floor(env_cfg, seeds: Sequence[int]) -> list[bool]:
    """Success of the zero action on each seed, as ``lerobot-eval`` counts it (success at any step of the episode).

    Args:
        env_cfg: a suite env config (:class:`~lerobot_env_embodied.FetchEnv` or
            :class:`~lerobot_env_embodied.ObstacleEnv`); a pixel config is stepped from state (the floor depends on
            the dynamics only, nothing is rendered).
        seeds: (N,) reset seeds; ``lerobot-eval --seed=s`` runs episode ``j`` with seed ``s + j``.

    Returns:
        (N,) booleans: True where the episode of that seed succeeds with zero actions throughout.
    """
    import gymnasium as gym
    import numpy as np

    if getattr(env_cfg, "obs_type", "state") != "state":
        env_cfg = dataclasses.replace(env_cfg, obs_type="state")
    env = gym.make(env_cfg.gym_id, disable_env_checker=True, **env_cfg.gym_kwargs)
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)  # (A,)
    out = []
    try:
        for seed in seeds:
            env.reset(seed=int(seed))
            solved = False
            for _ in range(env_cfg.episode_length):
                _, _, terminated, truncated, info = env.step(zero)
                solved = solved or bool(info.get("is_success", False))
                if terminated or truncated:
                    break
            out.append(solved)
    finally:
        env.close()
    return out
