"""``Obstacle-v0``: a two-mode planar MuJoCo task with a bimodal scripted expert.

A point end-effector (a sliding puck, radius 5 cm, velocity-servoed in x and y, resting on the floor under gravity
so floor friction matters) starts near ``(0, -0.8)`` and must reach a goal near ``(0, 0.75)``. A box obstacle
(half-size 0.3 x 0.08 m) sits at the origin between them. Going around it on the left (``x < 0``) or on the right
both succeed; going straight collides, and a collision ends the episode as a failure. Looking from the start
towards the goal (+y), "left" is -x.

The expert draws its side with probability 1/2 per episode from the episode seed, so expert demonstrations are
genuinely bimodal, and the mean of the two modes' actions drives into the obstacle.

Observation: ``agent_pos`` (4,) = puck (x, y, vx, vy); ``environment_state`` (2,) = goal (x, y); ``pixels``
(H, W, 3) uint8 from a top-down camera when ``obs_type="pixels_agent_pos"``.
Action (2,) float32 in [-1, 1]: the commanded puck velocity in units of 1 m/s. Control at 20 Hz (5 x 10 ms).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from lerobot_env_embodied._lifecycle import track
from lerobot_env_embodied.planning import SimSnapshot, plan_from_snapshot
from lerobot_env_embodied.randomization import DomainRandomizer, episode_rng, normalize_randomization

OBSTACLE_TASKS: tuple[str, ...] = ("Obstacle-v0",)
OBSTACLE_TASK_DESCRIPTIONS: dict[str, str] = {
    "Obstacle-v0": "go around the grey block to the red target",
}

FPS = 20
DEFAULT_EPISODE_LENGTH = 100
AGENT_POS_DIM = 4
ENV_STATE_DIM = 2
ACTION_DIM = 2

SIDES: tuple[str, str] = ("left", "right")

# Geometry (metres). The obstacle is centred at the origin.
PUCK_RADIUS = 0.05
OBSTACLE_HALF = (0.3, 0.08)
START_CENTRE = (0.0, -0.8)
START_HALF_RANGE = (0.1, 0.05)
GOAL_CENTRE = (0.0, 0.75)
GOAL_HALF_RANGE = (0.1, 0.05)
SUCCESS_RADIUS = 0.05
MAX_SPEED = 1.0  # m/s at |action| = 1
N_SUBSTEPS = 5

_SIDE_X = OBSTACLE_HALF[0] + PUCK_RADIUS + 0.15  # x of the detour lane: 0.5
_BESIDE_X = OBSTACLE_HALF[0] + PUCK_RADIUS + 0.05  # |x| beyond which the puck is clear of the obstacle: 0.4
_LATERAL_Y = 0.0  # y of the lateral waypoint: level with the obstacle, so the two modes' mean drives into it
_PAST_Y = OBSTACLE_HALF[1] + PUCK_RADIUS + 0.05  # y beyond which the way to the goal is free: 0.18
_CLEARLY_ON_SIDE_X = 0.15  # |x| beyond which the expert keeps the side the puck is already on
_GAIN = 4.0  # 1/s: commanded velocity per metre of error
# Chebyshev distance of the puck centre from the obstacle box beyond which no contact is possible within one
# control step (puck radius + 3x the 5 cm a control step covers at full speed).
_FAR_FROM_OBSTACLE = PUCK_RADIUS + 0.15

OBSTACLE_XML = f"""
<mujoco model="embodied_obstacle">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="implicitfast" gravity="0 0 -9.81"/>
  <visual>
    <global offwidth="96" offheight="96"/>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
    <camera name="top" pos="0 0 2.6" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <geom name="floor" type="plane" size="1.2 1.2 0.1" rgba="0.75 0.75 0.7 1" friction="1 0.005 0.0001"/>
    <geom name="obstacle" type="box" pos="0 0 0.1" size="{OBSTACLE_HALF[0]} {OBSTACLE_HALF[1]} 0.1"
          rgba="0.2 0.2 0.2 1"/>
    <site name="goal" type="cylinder" pos="{GOAL_CENTRE[0]} {GOAL_CENTRE[1]} 0.002" size="{SUCCESS_RADIUS} 0.001"
          rgba="0.9 0.1 0.1 1"/>
    <body name="puck" pos="0 0 {PUCK_RADIUS}">
      <joint name="x" type="slide" axis="1 0 0" damping="0.5"/>
      <joint name="y" type="slide" axis="0 1 0" damping="0.5"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <geom name="puck" type="sphere" size="{PUCK_RADIUS}" mass="0.2" rgba="0.1 0.4 0.9 1"
            friction="1 0.005 0.0001"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vx" joint="x" kv="20" ctrlrange="-{MAX_SPEED} {MAX_SPEED}"/>
    <velocity name="vy" joint="y" kv="20" ctrlrange="-{MAX_SPEED} {MAX_SPEED}"/>
  </actuator>
</mujoco>
"""


def obstacle_expert_action(agent_pos: np.ndarray, environment_state: np.ndarray, side: str) -> np.ndarray:
    """The scripted privileged expert of ``Obstacle-v0``: a stateless function of the state and the episode's side.

    Phases, decided from the current state only: before the obstacle, head for the lateral waypoint
    ``(+-0.5, max(y, 0))`` on the chosen side; once clear of the obstacle sideways, go up the detour lane; once
    past the obstacle, go to the goal. If the puck is already clearly on one side (``|x| > 0.15``), that side is
    kept whatever ``side`` says, so off-distribution states get a sensible label.

    Args:
        agent_pos: (4,) puck (x, y, vx, vy).
        environment_state: (2,) goal (x, y).
        side: "left" (-x) or "right" (+x), the episode's mode.

    Returns:
        action float32 (2,) in [-1, 1] (commanded velocity / 1 m/s).
    """
    if side not in SIDES:
        raise ValueError(f"side must be 'left' or 'right'. Got {side!r}.")
    x, y = float(agent_pos[0]), float(agent_pos[1])
    goal = np.asarray(environment_state[:2], dtype=np.float64)
    s = -1.0 if side == "left" else 1.0
    if abs(x) > _CLEARLY_ON_SIDE_X:
        s = float(np.sign(x))
    if y > _PAST_Y:
        target = goal
    elif s * x > _BESIDE_X:
        target = np.array([s * _SIDE_X, _PAST_Y + 0.07])
    else:
        target = np.array([s * _SIDE_X, max(y, _LATERAL_Y)])
    v = _GAIN * (target - np.array([x, y]))
    n = float(np.linalg.norm(v))
    if n > 1.0:
        v = v / n
    return v.astype(np.float32)


def straight_line_action(agent_pos: np.ndarray, environment_state: np.ndarray) -> np.ndarray:
    """The naive controller heading straight for the goal (it collides): (4,), (2,) -> (2,) float32."""
    v = _GAIN * (np.asarray(environment_state[:2], np.float64) - np.asarray(agent_pos[:2], np.float64))
    n = float(np.linalg.norm(v))
    return (v / n if n > 1.0 else v).astype(np.float32)


class ObstacleTaskEnv(gym.Env):
    """``Obstacle-v0`` as a gymnasium env, with rendering, randomization and ``expert_action()``.

    ``info`` on reset and every step: ``is_success`` (bool), ``collision`` (bool), ``mode`` (the expert's side for
    this episode, "left"/"right"), ``detour_side`` (the side the puck actually passed the obstacle on, latched when
    it first crosses the obstacle's centre line ``y = 0``; None before that), and on reset ``randomization`` when on.
    The episode terminates on success or collision.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        task: str = "Obstacle-v0",
        obs_type: str = "state",
        observation_height: int = 96,
        observation_width: int = 96,
        render_mode: str | None = "rgb_array",
        randomize: Any = None,
    ):
        if task not in OBSTACLE_TASKS:
            raise ValueError(f"Unknown obstacle task {task!r}. Valid tasks: {list(OBSTACLE_TASKS)}.")
        if obs_type not in ("state", "pixels_agent_pos"):
            raise ValueError(f"obs_type must be 'state' or 'pixels_agent_pos'. Got {obs_type!r}.")
        self.task = task
        self.task_description = OBSTACLE_TASK_DESCRIPTIONS[task]
        self.obs_type = obs_type
        self.render_mode = render_mode
        self.observation_height = observation_height
        self.observation_width = observation_width

        self.model = mujoco.MjModel.from_xml_string(OBSTACLE_XML)
        self.data = mujoco.MjData(self.model)
        m = self.model
        m.vis.global_.offwidth = max(observation_width, 96)
        m.vis.global_.offheight = max(observation_height, 96)
        self._renderer: mujoco.Renderer | None = None
        self._obstacle_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "obstacle")
        self._floor_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self._puck_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "puck")
        self._goal_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "goal")
        puck_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "puck")
        self._randomizer = DomainRandomizer(
            m,
            normalize_randomization(randomize),
            friction_geoms=[self._floor_geom, self._puck_geom],
            mass_bodies=[puck_body],
            damping_dofs=[0, 1],
        )

        spaces: dict[str, gym.Space] = {
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, (AGENT_POS_DIM,), np.float32),
            "environment_state": gym.spaces.Box(-np.inf, np.inf, (ENV_STATE_DIM,), np.float32),
        }
        if obs_type == "pixels_agent_pos":
            spaces["pixels"] = gym.spaces.Box(0, 255, (observation_height, observation_width, 3), np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)

        self.goal = np.array(GOAL_CENTRE, dtype=np.float64)
        self._goal_xy = self.goal.tolist()
        self._goal_f32 = self.goal.astype(np.float32)
        self.mode: str = "left"
        self.detour_side: str | None = None
        self._collided = False
        # expert_plan's state copy: the physics and the two flags step() latches
        self._snapshot = SimSnapshot(self.model, self.data, self, ("detour_side", "_collided"))

    # -- gym API ---------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset; the start, goal and expert side come from ``seed`` (randomization from its own stream)."""
        super().reset(seed=seed)
        init_rng = episode_rng(seed, 0, self.np_random)
        sampled = self._randomizer.sample_and_apply(episode_rng(seed, 1, self.np_random))
        self.mode = SIDES[int(init_rng.random() >= 0.5)]
        start = np.array(START_CENTRE) + init_rng.uniform(-1, 1, 2) * np.array(START_HALF_RANGE)
        self.goal = np.array(GOAL_CENTRE) + init_rng.uniform(-1, 1, 2) * np.array(GOAL_HALF_RANGE)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:2] = start
        m.site_pos[self._goal_site, :2] = self.goal
        self._goal_xy = self.goal.tolist()
        self._goal_f32 = self.goal.astype(np.float32)
        mujoco.mj_forward(m, d)
        self.detour_side = None
        self._collided = False
        info = self._info()
        if self._randomizer.enabled:
            info["randomization"] = sampled
        return self._obs(), info

    def step(self, action):
        """Step with a (2,) velocity command in [-1, 1]; terminates on success or collision."""
        ax, ay = np.asarray(action, dtype=np.float64).reshape(ACTION_DIM).tolist()  # python floats: cheap
        m, d = self.model, self.data
        d.ctrl[0] = min(max(ax, -1.0), 1.0) * MAX_SPEED
        d.ctrl[1] = min(max(ay, -1.0), 1.0) * MAX_SPEED
        x, y = d.qpos[:2].tolist()
        if max(abs(x) - OBSTACLE_HALF[0], abs(y) - OBSTACLE_HALF[1]) > _FAR_FROM_OBSTACLE:
            # cannot reach the obstacle within one control step (at most ~5 cm): one call, no checks
            mujoco.mj_step(m, d, nstep=N_SUBSTEPS)
        else:
            for _ in range(N_SUBSTEPS):  # near it: check for contact after every substep
                mujoco.mj_step(m, d)
                if d.ncon > 1 and self._touches_obstacle():  # contact 0 is the floor
                    self._collided = True
                    break
        if self.detour_side is None and not self._collided and d.qpos[1] >= 0.0:
            self.detour_side = "left" if d.qpos[0] < 0 else "right"
        info = self._info()
        success = info["is_success"]
        return self._obs(), float(success), success or self._collided, False, info

    def render(self) -> np.ndarray:
        """RGB frame (H, W, 3) uint8 from the top-down camera."""
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.observation_height, self.observation_width)
            track(self)  # close it before EGL shuts down
        self._renderer.update_scene(self.data, camera="top")
        return self._renderer.render()

    def close(self):
        """Free the offscreen renderer (idempotent)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- expert ----------------------------------------------------------------------------------------------
    def expert_action(self) -> np.ndarray:
        """The clean scripted expert's action (2,) float32 for the current state and this episode's side."""
        d = self.data
        agent = np.array([d.qpos[0], d.qpos[1], d.qvel[0], d.qvel[1]])
        return obstacle_expert_action(agent, self.goal, self.mode)

    def expert_plan(self, horizon: int) -> np.ndarray:
        """(H, A) float32: the clean expert's next ``horizon`` actions from the current state, rolled out with
        :meth:`step` and undone exactly (``MjData`` and the latched ``detour_side`` / collision flag;
        :mod:`lerobot_env_embodied.planning`). Row 0 is :meth:`expert_action`; the rollout continues past success
        or a collision (the physics is defined there), so every row is a real expert step.
        """
        return plan_from_snapshot(self._snapshot, horizon, ACTION_DIM, self.expert_action, self.step)

    # -- helpers ---------------------------------------------------------------------------------------------
    def _touches_obstacle(self) -> bool:
        con = self.data.contact
        return bool(np.any((con.geom1 == self._obstacle_geom) | (con.geom2 == self._obstacle_geom)))

    def _info(self) -> dict[str, Any]:
        x, y = self.data.qpos[:2].tolist()
        dist = math.hypot(x - self._goal_xy[0], y - self._goal_xy[1])
        return {
            "is_success": dist < SUCCESS_RADIUS and not self._collided,
            "collision": self._collided,
            "mode": self.mode,
            "detour_side": self.detour_side,
        }

    def _obs(self) -> dict[str, np.ndarray]:
        d = self.data
        agent = np.empty(AGENT_POS_DIM, dtype=np.float32)
        agent[:2] = d.qpos[:2]
        agent[2:] = d.qvel[:2]
        obs = {"agent_pos": agent, "environment_state": self._goal_f32.copy()}
        if self.obs_type == "pixels_agent_pos":
            obs["pixels"] = self.render()
        return obs
