"""The Meta-World env itself: LeRobot's ``MetaworldEnv`` with a state mode, experts and a chosen image size.

Kept apart from :mod:`lerobot_env_embodied.metaworld` (the config) so that importing the suite does not import
Meta-World; gymnasium imports this module when an env is built.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from lerobot.envs.metaworld import MetaworldEnv

from lerobot_env_embodied._lifecycle import track
from lerobot_env_embodied.metaworld import (
    AGENT_POS_DIM,
    DEFAULT_RENDER_QUALITY,
    ENV_STATE_DIM,
    OBS_TYPES,
    RENDER_QUALITIES,
    check_task,
)


class MetaworldExpertEnv(MetaworldEnv):
    """LeRobot's ``MetaworldEnv`` with a state mode, ``environment_state``, a chosen image size and ``expert_action()``.

    Args:
        task: a Meta-World v3 task (``push-v3``; LeRobot's ``metaworld-push-v3`` is accepted).
        obs_type: ``"state"`` or ``"pixels_agent_pos"``.
        observation_height / observation_width: rendered image size (``pixels`` and ``render()``).
        render_quality: ``"fast"`` or ``"lerobot"`` (see the module docstring).
        render_mode: ``"rgb_array"``.
    """

    def __init__(
        self,
        task: str,
        obs_type: str = "state",
        observation_height: int = 96,
        observation_width: int = 96,
        render_quality: str = DEFAULT_RENDER_QUALITY,
        render_mode: str = "rgb_array",
    ):
        from gymnasium import spaces

        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be one of {list(OBS_TYPES)}, got {obs_type!r}.")
        if render_quality not in RENDER_QUALITIES:
            raise ValueError(
                f"render_quality must be one of {list(RENDER_QUALITIES)}, got {render_quality!r}."
            )
        # LeRobot's env has no state mode: build it as pixels_agent_pos and render only when asked.
        super().__init__(
            task=check_task(task),
            obs_type="pixels_agent_pos",
            render_mode=render_mode,
            observation_width=observation_width,
            observation_height=observation_height,
        )
        self.obs_type = obs_type
        self.render_quality = render_quality
        self._last_raw: np.ndarray | None = None  # (39,) the raw env's last observation
        spaces_: dict[str, Any] = {
            "agent_pos": spaces.Box(-1000.0, 1000.0, shape=(AGENT_POS_DIM,), dtype=np.float32),
            "environment_state": spaces.Box(-1000.0, 1000.0, shape=(ENV_STATE_DIM,), dtype=np.float32),
        }
        if obs_type == "pixels_agent_pos":
            spaces_["pixels"] = spaces.Box(
                0, 255, shape=(observation_height, observation_width, 3), dtype=np.uint8
            )
        self.observation_space = spaces.Dict(spaces_)

    def _ensure_env(self) -> None:
        fresh = self._env is None
        super()._ensure_env()
        if not fresh:
            return
        renderer = self._env.mujoco_renderer
        renderer.width, renderer.height = self.observation_width, self.observation_height
        m = self._env.model
        m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), self.observation_width)
        m.vis.global_.offheight = max(int(m.vis.global_.offheight), self.observation_height)
        if self.render_quality == "fast":
            m.vis.quality.shadowsize = 0
            m.vis.quality.offsamples = 0
        track(self)

    def _format_raw_obs(self, raw_obs: np.ndarray) -> dict[str, np.ndarray]:
        raw = np.asarray(raw_obs, dtype=np.float64)
        self._last_raw = raw.copy()
        obs: dict[str, np.ndarray] = {
            "agent_pos": raw[:AGENT_POS_DIM].astype(np.float32),
            "environment_state": raw.astype(np.float32),
        }
        if self.obs_type == "pixels_agent_pos" and self._env is not None:
            obs["pixels"] = np.ascontiguousarray(self.render())
        return obs

    def last_observation(self) -> np.ndarray:
        """The raw env's last 39-dim observation (float64), as Meta-World's scripted policies read it."""
        if self._last_raw is None:
            raise RuntimeError("Call reset() before reading the observation.")
        return self._last_raw.copy()

    def expert_action(self) -> np.ndarray:
        """Meta-World's scripted policy's action (4,) float32 in [-1, 1] for the current state (no side effect)."""
        action = self.expert_policy.get_action(self.last_observation())
        return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)


class LeRobotMetaworldExpert:
    """``expert_action()`` for LeRobot's own ``MetaworldEnv`` (``--env.type=metaworld``), which has none.

    LeRobot's env returns only the image and the 4-dim hand state; Meta-World's scripted policies read the 39-dim
    observation (current frame, previous frame, goal). This adapter rebuilds it from the raw env without stepping or
    resetting anything: the current frame from ``_get_curr_obs_combined_no_goal()``, the goal from
    ``_get_pos_goal()``, and the previous frame as it remembered it before the last step (at reset Meta-World repeats
    the first frame). Call :meth:`before_step` before every ``env.step`` and :meth:`after_reset` after every reset.
    """

    def __init__(self, env: MetaworldEnv):
        self.env = env
        self._prev: np.ndarray | None = None  # (18,) the frame before the current one

    def _raw(self):
        self.env._ensure_env()
        return self.env._env

    def after_reset(self) -> None:
        """Remember the first frame as its own predecessor (what Meta-World's reset does)."""
        self._prev = self._raw()._get_curr_obs_combined_no_goal().copy()

    def before_step(self) -> None:
        """Remember the current frame: after the step it is the previous one."""
        self._prev = self._raw()._get_curr_obs_combined_no_goal().copy()

    def observation(self) -> np.ndarray:
        """The 39-dim observation (float64) the raw env returned last."""
        if self._prev is None:
            raise RuntimeError("Call after_reset() after the env's reset before asking the expert.")
        raw = self._raw()
        return np.hstack((raw._get_curr_obs_combined_no_goal(), self._prev, raw._get_pos_goal()))

    def expert_action(self) -> np.ndarray:
        """Meta-World's scripted policy's action (4,) float32 in [-1, 1] for the current state."""
        action = self.env.expert_policy.get_action(self.observation())
        return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
