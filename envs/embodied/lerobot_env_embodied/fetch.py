"""Fetch v4 tasks (gymnasium-robotics) in LeRobot's observation keys, with a stateless scripted expert.

Observation split of gymnasium-robotics' Dict observation (``Ds`` = 10 for every task):

- ``agent_pos`` (10,): gripper position (3), gripper linear velocity * dt (3), finger joint positions (2), finger
  joint velocities * dt (2); the finger entries are exactly 0 in Reach and Push, whose gripper is blocked (their raw
  readings are 1e-4-level physics noise).
- ``environment_state``, in one of two layouts (``obs_layout``; the env config's ``--env.obs_layout``):

  - ``"relative"`` (default): ``FetchReach-v4`` -> goal (3), goal - gripper (3) = (6,); tasks with a block ->
    block position (3), block - gripper (3), goal - block (3), block linear velocity * dt (3, in the world frame),
    goal (3) = (15,). The differences a policy needs are given directly, and nothing wraps: the block's rotation
    (Euler angles, which wrap at +-pi) and angular velocity are left out.
  - ``"world"`` (the layout before 2026-12-16): Reach -> the goal (3,); with a block -> block position (3), block
    rotation as Euler angles (3), block linear velocity * dt relative to the gripper (3), block angular
    velocity * dt (3), goal (3) = (15,). Same key and, with a block, the same size as ``"relative"``, but other
    meanings: a checkpoint trained on one layout must not be run on the other (the front door checks).

  Both layouts keep the block position at 0:3 and the goal at the last three entries, which is all the scripted
  expert reads. ``FETCH_ENV_STATE_NAMES[layout][task]`` names every entry (recorded datasets carry these names).
  ``env_state_dim=N`` (the env config's ``--env.env_state_dim``) zero-pads ``environment_state`` at its end to N
  entries, so tasks of different widths (Reach 6, Push 15) share one dataset's features and one policy's
  normalizer (a multi-task dataset; pi0's ``max_state_dim`` at the data boundary). The padded entries are named
  ``environment_state_<i>``: one name cannot mean a goal in one task and a block in another, and the layout check
  (``lerobot_embodied.obs_layout``) treats such names as saying nothing.
- ``pixels`` when ``obs_type="pixels_agent_pos"``: with ``cameras=None`` (default) one (H, W, 3) uint8 frame from
  ``CAMERA_CONFIG`` (LeRobot's ``observation.image``, as before 2026-12-22); with ``cameras=("front", "side", ...)``
  a dict ``{name: (H, W, 3) uint8}``, one frame per named camera of :data:`FETCH_CAMERAS` (LeRobot's env
  preprocessing maps it to ``observation.images.<name>``).

``objective="reach"`` (the env config's ``--env.objective``) gives any Fetch task FetchReach's objective: move the
gripper to the red target (success: gripper within gymnasium-robotics' 5 cm of the goal; sparse reward), with
FetchReach's instruction and a reaching expert. Observations are unchanged, so in FetchPush-v4 the demos of both
objectives start from the same states and the instruction is the only cue (issue 31's strict multi-task arm).

Action (4,) float32 in [-1, 1]: gripper displacement (dx, dy, dz) in units of 5 cm, and the finger command
(+1 open, -1 close; ignored by Reach and Push, whose fingers are blocked).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.registration import load_env_creator

from lerobot_env_embodied._lifecycle import track
from lerobot_env_embodied.field_expert import push_field_action
from lerobot_env_embodied.perturbation import normalize_perturbation, shove_offset
from lerobot_env_embodied.planning import SimSnapshot, plan_from_snapshot
from lerobot_env_embodied.randomization import DomainRandomizer, episode_rng, normalize_randomization

# FetchSlide-v4 is left out: its stateless expert reached only ~55-70% on seeds 0..49 (the puck must be released
# at the right speed and the arm's mocap lag limits the push speed to ~0.8 m/s), below the 90% bar.
FETCH_TASKS: tuple[str, ...] = ("FetchReach-v4", "FetchPush-v4", "FetchPickAndPlace-v4")

FETCH_TASK_DESCRIPTIONS: dict[str, str] = {
    "FetchReach-v4": "move the gripper to the red target",
    "FetchPush-v4": "push the block to the red target",
    "FetchPickAndPlace-v4": "pick up the block and place it at the red target",
}

#: ``objective`` values: None (the task's own) or "reach" (move the gripper to the red target, in any task).
FETCH_OBJECTIVES: tuple[str, ...] = ("reach",)


def check_objective(objective: str | None) -> str | None:
    """``objective`` if it is None or one of :data:`FETCH_OBJECTIVES`, else a ValueError naming the choices."""
    if objective is not None and objective not in FETCH_OBJECTIVES:
        raise ValueError(
            f"Unknown Fetch objective {objective!r}: leave it unset (the task's own) or pass one of "
            f"{list(FETCH_OBJECTIVES)}, e.g. --env.objective=reach."
        )
    return objective


_ENTRY_POINTS: dict[str, str] = {
    "FetchReach-v4": "gymnasium_robotics.envs.fetch.reach:MujocoFetchReachEnv",
    "FetchPush-v4": "gymnasium_robotics.envs.fetch.push:MujocoFetchPushEnv",
    "FetchPickAndPlace-v4": "gymnasium_robotics.envs.fetch.pick_and_place:MujocoFetchPickAndPlaceEnv",
}

# A closer view of the table than gymnasium-robotics' default, so small images show the block and the target.
CAMERA_CONFIG: dict[str, Any] = {
    "distance": 1.0,
    "azimuth": 180.0,  # from across the table, facing the robot
    "elevation": -45.0,
    "lookat": np.array([1.3, 0.75, 0.42]),
}

#: The named cameras ``cameras=`` chooses from (LeRobot's ``observation.images.<name>``), MuJoCo free cameras:
#: ``front`` is ``CAMERA_CONFIG`` (the single camera's view: along -x from across the table, 45 degrees down; its
#: rays lie in the x-z plane, so x and z mix along them); ``side`` looks along the y axis from the robot's side
#: (orthogonal to ``front``: it sees x and z where ``front`` cannot tell them apart); ``wrist`` moves with the
#: gripper: it looks at a point 3 cm below and 8 cm ahead (+x) of ``track`` (the grip site between the fingers,
#: ``agent_pos[:3]``) from 45 cm behind and above it, at a fixed orientation (an over-the-shoulder wrist view: the
#: gripper in the lower half, what lies ahead of it above).
FETCH_CAMERAS: dict[str, dict[str, Any]] = {
    "front": {**CAMERA_CONFIG, "lookat": tuple(float(v) for v in CAMERA_CONFIG["lookat"])},
    "side": {"distance": 1.0, "azimuth": 90.0, "elevation": -30.0, "lookat": (1.3, 0.75, 0.5)},
    "wrist": {
        "distance": 0.45, "azimuth": 180.0, "elevation": -40.0, "lookat": (0.08, 0.0, -0.03),
        "track": "robot0:grip",
    },
}  # fmt: skip
#: The camera set the goal-readout probe picked (docs/notes/cameras.md): what the README's pixel recipe records.
DEFAULT_CAMERAS: tuple[str, ...] = ("front", "side")
#: Shadow map size (pixels) when ``shadows=True``, and where the shadow-casting light sits: straight above the
#: table's centre, pointing down, so a floating target's shadow falls on the table directly under it.
SHADOW_SIZE = 1024
SHADOW_LIGHT_POS = (1.3, 0.75, 2.0)


def check_cameras(cameras: Any) -> tuple[str, ...] | None:
    """``cameras`` as a tuple of distinct names of :data:`FETCH_CAMERAS`, or None (the single legacy camera).

    Raises:
        ValueError: on an empty list, an unknown or a repeated name (the message lists the valid names).
    """
    if cameras is None:
        return None
    if isinstance(cameras, str):
        cameras = [c.strip() for c in cameras.strip("[]").split(",") if c.strip()]
    names = tuple(str(c) for c in cameras)
    valid = list(FETCH_CAMERAS)
    if not names:
        raise ValueError(f"cameras=[] names no camera: give one or more of {valid}, or leave cameras unset.")
    unknown = [c for c in names if c not in FETCH_CAMERAS]
    if unknown:
        raise ValueError(
            f"Unknown Fetch camera(s) {unknown}: use --env.cameras=[...] with names from {valid}."
        )
    if len(set(names)) != len(names):
        raise ValueError(f"cameras={list(names)} repeats a camera: name each one once.")
    return names


#: The experts ``expert_action()`` can answer with (``--env.expert``). ``scripted`` (the default): the rule-based
#: experts (FetchPush: approach from above, push, lift to recover). ``recovering``: FetchPush's stateless vector field
#: in the block/goal frame (:mod:`lerobot_env_embodied.field_expert`; it corrects a drift instead of lifting and
#: restarting, and its label changes smoothly with the state). It is not the default because it is slower (median
#: 24.5 vs 15.5 steps to success on seeds 0..49) and rh_diffusion learns less from its demos (31/100 vs 97/100 after
#: 2000 steps on 100 demos; bench/RESULTS.md). FetchReach's and FetchPickAndPlace's controllers are already stateless
#: (PickAndPlace re-grasps a dropped block: it re-plans from the block's position every step), so both names give
#: the same expert there.
FETCH_EXPERTS: tuple[str, ...] = ("recovering", "scripted")
DEFAULT_EXPERT = "scripted"


def check_expert(expert: str) -> str:
    """Return ``expert`` if it names a Fetch expert, else raise ValueError listing them."""
    if expert not in FETCH_EXPERTS:
        raise ValueError(f"Unknown Fetch expert {expert!r}: use --env.expert= one of {list(FETCH_EXPERTS)}.")
    return expert


AGENT_POS_DIM = 10
ACTION_DIM = 4
FPS = 25  # 20 substeps of 2 ms
DEFAULT_EPISODE_LENGTH = 50
_OPEN_WIDTH = 0.09  # finger joint sum above which the gripper counts as open
_GRASP_WIDTH = 0.06  # finger joint sum below which the fingers hold the block


def fetch_has_object(task: str) -> bool:
    """True for the tasks with a block (everything but Reach)."""
    return not task.startswith("FetchReach")


# gymnasium-robotics blocks the gripper (block_gripper=True) in these tasks: the fingers never move, and their
# position / velocity readings are physics noise at the 1e-4 level.
BLOCKED_GRIPPER_TASKS = ("FetchReach", "FetchPush", "FetchSlide")


def fetch_gripper_blocked(task: str) -> bool:
    """True for the Fetch tasks whose gripper is blocked (Reach, Push, Slide)."""
    return task.startswith(BLOCKED_GRIPPER_TASKS)


OBS_LAYOUTS: tuple[str, ...] = ("relative", "world")
DEFAULT_OBS_LAYOUT = "relative"


def _xyz(stem: str) -> list[str]:
    return [f"{stem}_{axis}" for axis in "xyz"]


# layout -> {"reach" | "block": the name of every environment_state entry}
_ENV_STATE_NAMES: dict[str, dict[str, list[str]]] = {
    "relative": {
        "reach": _xyz("goal") + _xyz("goal_minus_gripper"),
        "block": _xyz("block") + _xyz("block_minus_gripper") + _xyz("goal_minus_block") + _xyz("block_vel_dt")
        + _xyz("goal"),
    },
    "world": {
        "reach": _xyz("goal"),
        "block": _xyz("block") + _xyz("block_euler") + _xyz("block_vel_rel_gripper_dt") + _xyz("block_angvel_dt")
        + _xyz("goal"),
    },
}  # fmt: skip

AGENT_POS_NAMES: list[str] = (
    _xyz("gripper") + _xyz("gripper_vel_dt") + ["finger_r", "finger_l", "finger_r_vel_dt", "finger_l_vel_dt"]
)


def check_obs_layout(layout: str) -> str:
    """``layout`` if it is a known Fetch observation layout, else a ValueError naming the choices."""
    if layout not in OBS_LAYOUTS:
        raise ValueError(
            f"Unknown Fetch observation layout {layout!r}. Valid layouts: {list(OBS_LAYOUTS)}; "
            f"pass e.g. --env.obs_layout={DEFAULT_OBS_LAYOUT}."
        )
    return layout


def fetch_env_state_names(task: str, layout: str = DEFAULT_OBS_LAYOUT) -> list[str]:
    """The name of every ``environment_state`` entry of ``task`` in ``layout`` (see the module docstring)."""
    return list(_ENV_STATE_NAMES[check_obs_layout(layout)]["block" if fetch_has_object(task) else "reach"])


def fetch_layout_of(names: list[str] | None) -> str | None:
    """The Fetch observation layout whose ``environment_state`` entry names are ``names``, or None."""
    for layout, by_kind in _ENV_STATE_NAMES.items():
        if names is not None and list(names) in by_kind.values():
            return layout
    return None


def fetch_env_state_dim(task: str, layout: str = DEFAULT_OBS_LAYOUT) -> int:
    """``De`` of ``environment_state`` for a Fetch task: relative 6 (Reach) or 15; world 3 (Reach) or 15."""
    return len(fetch_env_state_names(task, layout))


def check_env_state_dim(task: str, layout: str, env_state_dim: int | None) -> int | None:
    """``env_state_dim`` if it is None or at least ``task``'s native ``De`` in ``layout``, else a ValueError."""
    if env_state_dim is None:
        return None
    native = fetch_env_state_dim(task, layout)
    if not isinstance(env_state_dim, int) or isinstance(env_state_dim, bool) or env_state_dim < native:
        raise ValueError(
            f"`env_state_dim` pads environment_state to a width of at least {task}'s {native} entries "
            f"(obs_layout={layout}); got {env_state_dim!r}. Pass e.g. --env.env_state_dim=15 (the widest Fetch task), "
            "or leave it unset."
        )
    return env_state_dim


def padded_env_state_names(width: int) -> list[str]:
    """The entry names of a zero-padded ``environment_state`` (``env_state_dim=width``): generic, task-free."""
    return [f"environment_state_{i}" for i in range(width)]


def pad_env_state(env_state: np.ndarray, width: int | None) -> np.ndarray:
    """``env_state`` (De,) zero-padded at its end to ``width`` entries (unchanged when ``width`` is None)."""
    if width is None or width == env_state.shape[-1]:
        return env_state
    out = np.zeros(width, dtype=env_state.dtype)
    out[: env_state.shape[-1]] = env_state
    return out


def split_fetch_obs(
    task: str, obs: dict[str, np.ndarray], layout: str = DEFAULT_OBS_LAYOUT
) -> tuple[np.ndarray, np.ndarray]:
    """Split gymnasium-robotics' Dict observation into ``agent_pos`` and ``environment_state``.

    Args:
        task: a Fetch task id.
        obs: ``{"observation": (10,) or (25,), "achieved_goal": (3,), "desired_goal": (3,)}``.
        layout: ``"relative"`` (default) or ``"world"`` (see the module docstring).

    Returns:
        ``agent_pos`` float32 (10,), ``environment_state`` float32 (De,): relative (6,) for Reach or (15,) with a
        block; world (3,) or (15,).
    """
    check_obs_layout(layout)
    o = obs["observation"]
    goal = np.asarray(obs["desired_goal"])
    if fetch_has_object(task):
        # grip_pos 0:3, object_pos 3:6, object_rel_pos 6:9, gripper_state 9:11, object_rot 11:14,
        # object_velp 14:17 (relative to the gripper), object_velr 17:20, grip_velp 20:23, gripper_vel 23:25
        agent = np.concatenate([o[0:3], o[20:23], o[9:11], o[23:25]])
        if layout == "relative":
            block_vel = o[14:17] + o[20:23]  # back to the world frame: block velocity * dt
            env_state = np.concatenate([o[3:6], o[6:9], goal - o[3:6], block_vel, goal])
        else:
            env_state = np.concatenate([o[3:6], o[11:14], o[14:17], o[17:20], goal])
    else:
        # grip_pos 0:3, gripper_state 3:5, grip_velp 5:8, gripper_vel 8:10
        agent = np.concatenate([o[0:3], o[5:8], o[3:5], o[8:10]])
        env_state = np.concatenate([goal, goal - o[0:3]]) if layout == "relative" else goal
    agent = agent.astype(np.float32)
    if fetch_gripper_blocked(task):
        # Report a blocked gripper's finger state (agent_pos 6..9) as exactly 0: its readings are noise, and
        # MIN_MAX normalization would stretch that 1e-4 jitter into full-range features a policy can latch onto.
        agent[6:10] = 0.0
    return agent, env_state.astype(np.float32)


def _to_target(pos: np.ndarray, target: np.ndarray, gain: float = 1.0) -> np.ndarray:
    """Displacement action (3,) in [-1, 1] moving ``pos`` towards ``target`` (actions are in units of 5 cm)."""
    delta = gain * (target - pos) / 0.05
    m = np.max(np.abs(delta))
    return delta / m if m > 1.0 else delta  # keep the direction when saturating


def fetch_expert_action(
    task: str, agent_pos: np.ndarray, environment_state: np.ndarray, expert: str = DEFAULT_EXPERT
) -> np.ndarray:
    """The privileged expert: a stateless function of the (fully observed) Fetch state.

    Args:
        task: a Fetch task id (see ``FETCH_TASKS``).
        agent_pos: (10,) as built by :func:`split_fetch_obs`.
        environment_state: (De,) in either layout; only the block (0:3) and the goal (last 3) are read.
        expert: one of ``FETCH_EXPERTS`` ("scripted" by default; "recovering" for FetchPush's vector field).

    Returns:
        action float32 (4,) in [-1, 1].
    """
    agent_pos = np.asarray(agent_pos, dtype=np.float64)
    env_state = np.asarray(environment_state, dtype=np.float64)
    grip = agent_pos[0:3]
    action = np.zeros(4)
    if task == "FetchReach-v4":
        action[:3] = _to_target(grip, env_state[0:3])
    elif task == "FetchPush-v4" and check_expert(expert) == "recovering":
        return push_field_action(grip, env_state[0:3], env_state[-3:])
    elif task == "FetchPush-v4":
        action[:3] = _push_expert(grip, env_state[0:3], env_state[-3:])
    elif task == "FetchPickAndPlace-v4":
        action[:] = _pick_place_expert(grip, agent_pos[6:8], env_state[0:3], env_state[-3:])
    else:
        raise ValueError(f"No expert for task {task!r}. Tasks with an expert: {list(FETCH_TASKS)}.")
    return np.clip(action, -1.0, 1.0).astype(np.float32)


def _push_expert(grip: np.ndarray, obj: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(3,) displacement: get behind the block (seen from the goal), descend, push it along the block->goal line."""
    to_goal = goal[:2] - obj[:2]
    dist = float(np.linalg.norm(to_goal))
    if dist < 0.02:  # block well inside the 5 cm success radius: hold still
        return np.zeros(3)
    d = to_goal / dist
    perp = np.array([-d[1], d[0]])
    rel = grip[:2] - obj[:2]
    along, lateral = float(rel @ d), float(rel @ perp)
    behind = obj[:2] - d * 0.055  # gripper centre when touching the block's far side
    aligned = abs(lateral) < 0.015 and -0.09 < along < -0.03
    if aligned and grip[2] < obj[2] + 0.02:
        # push: aim the gripper at where it will be when the block sits on the goal, correcting drift
        tgt_xy = goal[:2] - d * 0.05 - perp * lateral * 0.5
        step = tgt_xy - grip[:2]
        n = np.linalg.norm(step)
        if n > 0.04:
            step = step / n * 0.04  # at most 0.8 of the 5 cm step: keep contact gentle
        return _to_target(grip, np.array([grip[0] + step[0], grip[1] + step[1], obj[2]]))
    if aligned or float(np.linalg.norm(grip[:2] - behind)) < 0.012:
        return _to_target(grip, np.array([behind[0], behind[1], obj[2]]))
    # travel above the block's height to the pre-push point
    hover_z = obj[2] + 0.06
    if grip[2] < obj[2] + 0.035:
        return _to_target(
            grip, np.array([grip[0], grip[1], hover_z])
        )  # low: lift first, never sweep the block
    return _to_target(grip, np.array([behind[0], behind[1], hover_z]))


def _pick_place_expert(
    grip: np.ndarray, fingers: np.ndarray, obj: np.ndarray, goal: np.ndarray
) -> np.ndarray:
    """(4,) action: hover over the block, descend open, close on it, carry it to the goal."""
    rel = obj - grip
    width = float(fingers[0] + fingers[1])  # ~0.1 open, ~0.05 closed on the block
    xy_err = float(np.linalg.norm(rel[:2]))
    between = xy_err < 0.02 and abs(rel[2]) < 0.02  # the block sits between the fingers
    centred = xy_err < 0.008 and abs(rel[2]) < 0.008
    out = np.zeros(4)
    if between and (centred or width < _OPEN_WIDTH - 0.01):
        out[3] = -1.0  # close (or keep closed)
        if width < _GRASP_WIDTH:  # closed on the block: carry it so that the block lands on the goal
            out[:3] = _to_target(grip, goal - rel)
        return out
    out[3] = 1.0
    if xy_err > 0.01:  # travel above the block, then descend
        z = max(obj[2] + 0.05, grip[2]) if xy_err > 0.03 else grip[2]
        out[:3] = _to_target(grip, np.array([obj[0], obj[1], z]))
    else:
        out[:3] = _to_target(grip, obj)
    return out


class FetchTaskEnv(gym.Env):
    """One Fetch v4 task with LeRobot observation keys, rendering, randomization and ``expert_action()``.

    Args:
        task: one of ``FETCH_TASKS``.
        obs_type: "state" or "pixels_agent_pos".
        observation_height / observation_width: rendered image size.
        render_mode: "rgb_array".
        randomize: ``RandomizationConfig``, a dict or None (off).
        obs_layout: ``environment_state`` layout, "relative" (default) or "world" (see the module docstring).
        expert: which expert ``expert_action()`` answers with, one of ``FETCH_EXPERTS`` (default "scripted").
        perturb: test-time perturbations (``PerturbationConfig``, a dict or None: off); see
            :mod:`lerobot_env_embodied.perturbation`. ``expert_action()`` stays the clean expert's answer.
        cameras: None (default): ``pixels`` is one (H, W, 3) frame from ``CAMERA_CONFIG``; a list of names of
            :data:`FETCH_CAMERAS`: ``pixels`` is ``{name: (H, W, 3) uint8}`` in that order.
        shadows: render shadows from a light above the table (``SHADOW_LIGHT_POS``, ``SHADOW_SIZE``); off by
            default: on Mesa's software EGL they cost 4-5x the frame time, and at 64 px the goal's shadow on the
            table is a pixel or two (docs/notes/cameras.md).
        env_state_dim: None (default): ``environment_state`` has the task's own width; N: zero-padded at its end to
            N entries (a multi-task dataset's shared width, see the module docstring).
        objective: None (default): the task's own; "reach": move the gripper to the goal (FetchReach's success
            test, instruction and expert) with this task's scene and observations.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        task: str = "FetchPush-v4",
        obs_type: str = "state",
        observation_height: int = 96,
        observation_width: int = 96,
        render_mode: str | None = "rgb_array",
        randomize: Any = None,
        obs_layout: str = DEFAULT_OBS_LAYOUT,
        expert: str = DEFAULT_EXPERT,
        perturb: Any = None,
        cameras: Any = None,
        shadows: bool = False,
        env_state_dim: int | None = None,
        objective: str | None = None,
    ):
        if task not in _ENTRY_POINTS:
            raise ValueError(f"Unknown Fetch task {task!r}. Valid tasks: {list(FETCH_TASKS)}.")
        if obs_type not in ("state", "pixels_agent_pos"):
            raise ValueError(f"obs_type must be 'state' or 'pixels_agent_pos'. Got {obs_type!r}.")
        self.task = task
        self.obs_layout = check_obs_layout(obs_layout)
        self.env_state_dim = check_env_state_dim(task, self.obs_layout, env_state_dim)
        self.expert = check_expert(expert)
        self.perturb = normalize_perturbation(perturb)
        if self.perturb.shove > 0 and not fetch_has_object(task):
            raise ValueError(
                f"perturb.shove moves the block, and {task} has none; set it to 0 for this task."
            )
        self._perturb_rng = np.random.default_rng(0)
        self._side = 1.0
        self._t = 0
        self.objective = check_objective(objective)
        self.task_description = FETCH_TASK_DESCRIPTIONS.get(
            "FetchReach-v4" if self.objective == "reach" else task, task
        )
        self.obs_type = obs_type
        self.render_mode = render_mode
        self.observation_height = observation_height
        self.observation_width = observation_width
        self.cameras = check_cameras(cameras)
        self.shadows = bool(shadows)
        creator = load_env_creator(_ENTRY_POINTS[task])
        self._raw = creator(
            render_mode="rgb_array",
            width=observation_width,
            height=observation_height,
            default_camera_config=CAMERA_CONFIG,
        )
        m = self._raw.model
        # Offscreen rendering with shadows/multisampling crawls on Mesa's software EGL.
        m.vis.quality.shadowsize = 0
        m.vis.quality.offsamples = 0
        m.vis.global_.offwidth = observation_width
        m.vis.global_.offheight = observation_height
        if self.shadows:
            m.vis.quality.shadowsize = SHADOW_SIZE
            m.light_pos[0] = SHADOW_LIGHT_POS
            m.light_dir[0] = (0.0, 0.0, -1.0)
            m.light_castshadow[0] = 1
        self._renderer: mujoco.Renderer | None = None  # the named cameras' renderer, made at the first frame
        self._mjv_cameras: dict[str, mujoco.MjvCamera] = {}
        self._has_object = fetch_has_object(task)

        de = self.env_state_dim or fetch_env_state_dim(task, self.obs_layout)
        spaces: dict[str, gym.Space] = {
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, (AGENT_POS_DIM,), np.float32),
            "environment_state": gym.spaces.Box(-np.inf, np.inf, (de,), np.float32),
        }
        if obs_type == "pixels_agent_pos":
            frame = gym.spaces.Box(0, 255, (observation_height, observation_width, 3), np.uint8)
            spaces["pixels"] = (
                frame if self.cameras is None else gym.spaces.Dict({c: frame for c in self.cameras})
            )
        self.observation_space = gym.spaces.Dict(spaces)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)

        self._randomizer = DomainRandomizer(m, normalize_randomization(randomize), **self._randomized_ids(m))
        self._closed = False
        self._tracked = False
        self._snapshot: SimSnapshot | None = None  # expert_plan's state copy, allocated at the first plan

    def _randomized_ids(self, m: mujoco.MjModel) -> dict[str, list[int]]:
        def geom_of(body: str) -> list[int]:
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
            return [g for g in range(m.ngeom) if m.geom_bodyid[g] == bid] if bid >= 0 else []

        # table0's geom has no name: find it through its body
        friction = geom_of("table0") + geom_of("object0")
        friction += geom_of("robot0:r_gripper_finger_link") + geom_of("robot0:l_gripper_finger_link")
        if self._has_object:
            bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object0")]
        else:
            bodies = [
                b
                for b in range(m.nbody)
                if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "").startswith("robot0:")
            ]
        dofs = [d for d in range(m.nv) if m.dof_damping[d] < 1e6]  # not the immobilised base slides
        return {"friction_geoms": friction, "mass_bodies": bodies, "damping_dofs": dofs}

    # -- gym API ---------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset; returns ``(obs, info)`` with ``info["is_success"]`` and, when on, ``info["randomization"]``."""
        super().reset(seed=seed)
        sampled = self._randomizer.sample_and_apply(episode_rng(seed, 1, self.np_random))
        raw_obs, _ = self._raw.reset(seed=seed)
        if (
            self.perturb.action_noise > 0 or self.perturb.shove > 0
        ):  # off: no draw, nominal episodes unchanged
            self._perturb_rng = episode_rng(
                seed, 2, self.np_random
            )  # the same noise for a seed, whatever acts
            self._side = 1.0 if self._perturb_rng.random() < 0.5 else -1.0
        self._t = 0
        obs = self._convert(raw_obs)
        info: dict[str, Any] = {"is_success": self._success(raw_obs)}
        if self._randomizer.enabled:
            info["randomization"] = sampled
        return obs, info

    def step(self, action):
        """Step with a (4,) action in [-1, 1]; ``info["is_success"]`` is a Python bool."""
        action = np.asarray(action, dtype=np.float64)
        if self.perturb.action_noise > 0:
            action = action + self._perturb_rng.normal(0.0, self.perturb.action_noise, size=action.shape)
        if self.perturb.shove > 0 and self._t == self.perturb.shove_step:
            self._shove_block()
        self._t += 1
        action = np.clip(action, -1.0, 1.0)
        raw_obs, reward, terminated, truncated, raw_info = self._raw.step(action)
        obs = self._convert(raw_obs)
        info = {"is_success": bool(raw_info["is_success"])}
        if self.objective == "reach":  # the gripper, not the block, must reach the goal
            info["is_success"] = self._success(raw_obs)
            reward = 0.0 if info["is_success"] else -1.0  # gymnasium-robotics' sparse reward of that test
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self) -> np.ndarray:
        """RGB frame (H, W, 3) uint8 from MuJoCo's offscreen renderer."""
        frame = self._raw.render()
        if not self._tracked:  # the renderer now exists: close it before EGL shuts down
            self._tracked = True
            track(self)
        return frame

    def render_cameras(self) -> dict[str, np.ndarray]:
        """``{name: (H, W, 3) uint8}``: one frame per camera of ``self.cameras`` (the env's current state)."""
        if self.cameras is None:
            raise ValueError("render_cameras() needs named cameras: make the env with cameras=[...].")
        raw = self._raw.unwrapped
        if self._renderer is None:
            self._renderer = mujoco.Renderer(raw.model, self.observation_height, self.observation_width)
            self._mjv_cameras = {name: _free_camera(FETCH_CAMERAS[name]) for name in self.cameras}
            if not self._tracked:  # the renderer now exists: close it before EGL shuts down
                self._tracked = True
                track(self)
        raw._render_callback()  # gymnasium-robotics moves the target site to the goal here
        frames = {}
        for name, cam in self._mjv_cameras.items():
            spec = FETCH_CAMERAS[name]
            if "track" in spec:  # follows the site: lookat = site position + the spec's offset (world frame)
                sid = mujoco.mj_name2id(raw.model, mujoco.mjtObj.mjOBJ_SITE, spec["track"])
                cam.lookat[:] = raw.data.site_xpos[sid] + np.asarray(spec["lookat"])
            self._renderer.update_scene(raw.data, camera=cam)
            frames[name] = self._renderer.render()  # (H, W, 3) uint8, a fresh array
        return frames

    def close(self):
        """Free the offscreen renderers (idempotent)."""
        if not self._closed:
            self._closed = True
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None
            self._raw.close()

    def _shove_block(self) -> None:
        """Move the block ``perturb.shove`` metres sideways of its line to the goal, at rest (before this step)."""
        u = self._raw.unwrapped
        qpos = u._utils.get_joint_qpos(u.model, u.data, "object0:joint").copy()  # (7,) xyz + quaternion
        qpos[:2] += shove_offset(qpos[:2], u.goal[:2], self.perturb.shove, self._side)
        u._utils.set_joint_qpos(u.model, u.data, "object0:joint", qpos)
        u._utils.set_joint_qvel(u.model, u.data, "object0:joint", np.zeros(6))
        mujoco.mj_forward(u.model, u.data)

    # -- expert ----------------------------------------------------------------------------------------------
    def expert_action(self) -> np.ndarray:
        """The clean expert's action (4,) float32 for the current simulator state (``self.expert`` chooses which)."""
        raw = self._raw._get_obs()
        if self.objective == "reach":  # FetchReach's expert on this scene's gripper and goal
            action = np.zeros(ACTION_DIM)
            action[:3] = _to_target(
                np.asarray(raw["observation"][0:3], np.float64), np.asarray(raw["desired_goal"])
            )
            return np.clip(action, -1.0, 1.0).astype(np.float32)
        agent, env_state = split_fetch_obs(self.task, raw, self.obs_layout)
        return fetch_expert_action(self.task, agent, env_state, self.expert)

    def expert_plan(self, horizon: int) -> np.ndarray:
        """(H, A) float32: the clean expert's next ``horizon`` actions from the current simulator state.

        Rolled out on the raw gymnasium-robotics env (no perturbation, no step counter, no rendering) and undone
        exactly: every byte of ``MjData`` is restored, so the episode continues as if no plan was made
        (:mod:`lerobot_env_embodied.planning`). Row 0 is :meth:`expert_action`; the rollout may run past the
        episode's time limit (Fetch never terminates), so every row is a real expert step.
        """
        raw = self._raw.unwrapped
        if self._snapshot is None:
            self._snapshot = SimSnapshot(raw.model, raw.data)
        return plan_from_snapshot(self._snapshot, horizon, ACTION_DIM, self.expert_action, self._plan_step)

    def _plan_step(self, action: np.ndarray) -> None:
        """One step of the raw env as :meth:`step` takes it (float64, clipped), without perturbation or counter."""
        self._raw.step(np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0))

    # -- helpers ---------------------------------------------------------------------------------------------
    def _success(self, raw_obs: dict) -> bool:
        achieved = raw_obs["observation"][0:3] if self.objective == "reach" else raw_obs["achieved_goal"]
        return bool(self._raw._is_success(achieved, raw_obs["desired_goal"]))

    def _convert(self, raw_obs: dict) -> dict[str, np.ndarray]:
        agent, env_state = split_fetch_obs(self.task, raw_obs, self.obs_layout)
        obs = {"agent_pos": agent, "environment_state": pad_env_state(env_state, self.env_state_dim)}
        if self.obs_type == "pixels_agent_pos":
            obs["pixels"] = self.render() if self.cameras is None else self.render_cameras()
        return obs


def _free_camera(spec: dict[str, Any]) -> mujoco.MjvCamera:
    """A MuJoCo free camera from a :data:`FETCH_CAMERAS` entry (a tracking entry's lookat is set per frame)."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance = float(spec["distance"])
    cam.azimuth = float(spec["azimuth"])
    cam.elevation = float(spec["elevation"])
    cam.lookat[:] = np.asarray(spec["lookat"], dtype=np.float64)
    return cam
