"""Meta-World v3 through LeRobot's own ``MetaworldEnv``, with its scripted experts (``--env.type=embodied_metaworld``).

LeRobot 0.6.1 ships ``--env.type=metaworld`` (``lerobot.envs.metaworld.MetaworldEnv``: a 480x480 ``corner2``
image and the 4-dim hand state, no state-only mode, no expert). :class:`MetaworldExpertEnv` subclasses that env, so
objects, goals, seeding (``reset(seed=s)`` fixes both), the camera and success (``info["is_success"]``, which ends
the episode) are LeRobot's (:mod:`lerobot_env_embodied.metaworld_env`, imported only when an env is built),
and adds what the suite's commands need:

- ``expert_action()``: Meta-World's own scripted policy (``metaworld.policies.Sawyer<Task>V3Policy``, stateless)
  on the env's last 39-dim observation (kept as returned by the raw env, so reading it has no side effect);
- ``environment_state`` (39,): that observation (hand xyz, gripper opening, object poses, the previous frame of
  both, the goal), for state policies; ``agent_pos`` (4,) is LeRobot's ``observation.state`` (hand xyz + gripper);
- ``obs_type="state"`` (nothing rendered) beside ``"pixels_agent_pos"``;
- images at ``observation_height`` x ``observation_width`` (LeRobot's env ignores both and renders 480x480);
- ``render_quality``: ``"fast"`` (shadows and multisample anti-aliasing off, the default: on this machine's software
  EGL a 96 px frame costs about 1/8 of LeRobot's setting, ``bench/env_throughput.py``) or ``"lerobot"`` (LeRobot's
  own renderer settings, for images comparable to ``--env.type=metaworld``).

| raw key             | policy key                       | shape     |
|---------------------|----------------------------------|-----------|
| ``agent_pos``       | ``observation.state``            | (4,)      |
| ``environment_state`` | ``observation.environment_state`` | (39,)   |
| ``pixels``          | ``observation.image``            | (H, W, 3) |
| ``action``          | ``action``                       | (4,)      |

Action (4,) in [-1, 1]: hand displacement (x, y, z) and the gripper effort. Episodes end at success or after
``episode_length`` steps (Meta-World's own limit, 500).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from importlib import resources

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

from lerobot_env_embodied.configs import check_sizes

PACKAGE_NAME = "lerobot_env_embodied"
ENV_TYPE = "embodied_metaworld"
AGENT_POS_DIM = 4
ENV_STATE_DIM = 39
ACTION_DIM = 4
FPS = 80  # LeRobot's MetaworldEnv config
MAX_EPISODE_STEPS = 500  # Meta-World's max_path_length
OBS_TYPES: tuple[str, ...] = ("state", "pixels_agent_pos")
RENDER_QUALITIES: tuple[str, ...] = ("fast", "lerobot")
DEFAULT_RENDER_QUALITY = "fast"

#: The five single tasks of the suite's Meta-World benchmark (experts >= 0.9 on seeds 0-49).
BENCHMARK_TASKS: tuple[str, ...] = (
    "drawer-open-v3",
    "dial-turn-v3",
    "coffee-push-v3",
    "push-v3",
    "stick-push-v3",
)

#: Meta-World's MT10 multi-task set (``metaworld.env_dict.MT10_V3``, in its order; a test checks the two agree).
MT10_TASKS: tuple[str, ...] = (
    "reach-v3",
    "push-v3",
    "pick-place-v3",
    "door-open-v3",
    "drawer-open-v3",
    "drawer-close-v3",
    "button-press-topdown-v3",
    "peg-insert-side-v3",
    "window-open-v3",
    "window-close-v3",
)


def _frame_names(prefix: str) -> list[str]:
    names = ["hand_x", "hand_y", "hand_z", "gripper_open"]
    for k in (1, 2):
        names += [f"obj{k}_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    return [prefix + n for n in names]


ENV_STATE_NAMES = _frame_names("") + _frame_names("prev_") + ["goal_x", "goal_y", "goal_z"]
AGENT_POS_NAMES: list[str] = ["hand_x", "hand_y", "hand_z", "gripper_open"]


@functools.cache
def _lerobot_metaworld_config() -> dict:
    """LeRobot's ``envs/metaworld_config.json`` (task descriptions, policy classes), read without importing Meta-World."""
    return json.loads((resources.files("lerobot.envs") / "metaworld_config.json").read_text())


def metaworld_tasks() -> tuple[str, ...]:
    """Every Meta-World v3 task LeRobot's env knows (``push-v3``, ...), sorted."""
    return tuple(sorted(_lerobot_metaworld_config()["TASK_DESCRIPTIONS"]))


def task_description(task: str) -> str:
    """LeRobot's instruction for a Meta-World task (``push-v3`` -> "Push the puck to a goal")."""
    return _lerobot_metaworld_config()["TASK_DESCRIPTIONS"][check_task(task)]


def check_task(task: str) -> str:
    """``task`` without LeRobot's ``metaworld-`` prefix if Meta-World knows it, else a ValueError naming examples."""
    name = task.removeprefix("metaworld-") if isinstance(task, str) else task
    tasks = metaworld_tasks()
    if name not in tasks:
        raise ValueError(
            f"Unknown Meta-World task {task!r}; pass e.g. --env.task=push-v3 (one of {len(tasks)} tasks: "
            f"{', '.join(BENCHMARK_TASKS)}, ...)."
        )
    return name


@EnvConfig.register_subclass("embodied_metaworld")  # a literal: `lerobot info` reads it from source
@dataclass
class EmbodiedMetaworldEnv(EnvConfig):
    """Meta-World v3 on LeRobot's ``MetaworldEnv`` with experts and a state mode (``--env.type=embodied_metaworld``)."""

    # A Meta-World v3 task, e.g. push-v3, drawer-open-v3, dial-turn-v3, coffee-push-v3, stick-push-v3.
    task: str | None = "push-v3"
    # Control frequency (LeRobot's Meta-World config).
    fps: int = FPS
    # Steps per episode (Meta-World's own limit is 500; success ends an episode early).
    episode_length: int = MAX_EPISODE_STEPS
    # "state" (agent_pos + the 39-dim environment_state) or "pixels_agent_pos" (adds the corner2 camera image).
    obs_type: str = "state"
    # Rendered image size (pixels observation and render()).
    observation_height: int = 96
    observation_width: int = 96
    # "fast" (shadows and anti-aliasing off) or "lerobot" (LeRobot's renderer settings; ~8x slower on a CPU).
    render_quality: str = DEFAULT_RENDER_QUALITY
    render_mode: str = "rgb_array"
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(
        default_factory=lambda: {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "environment_state": OBS_ENV_STATE,
            "pixels": OBS_IMAGE,
        }
    )

    def __post_init__(self):
        self.task = check_task(self.task)
        if self.obs_type not in OBS_TYPES:
            raise ValueError(
                f"`obs_type` must be one of {list(OBS_TYPES)}. Got {self.obs_type!r}; "
                "use --env.obs_type=state or --env.obs_type=pixels_agent_pos."
            )
        if self.render_quality not in RENDER_QUALITIES:
            raise ValueError(
                f"`render_quality` must be one of {list(RENDER_QUALITIES)}. Got {self.render_quality!r}; "
                "use --env.render_quality=fast."
            )
        check_sizes(self)
        if self.episode_length > MAX_EPISODE_STEPS:
            raise ValueError(
                f"`episode_length` must be <= {MAX_EPISODE_STEPS} (Meta-World's own limit). "
                f"Got {self.episode_length}."
            )
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(AGENT_POS_DIM,)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(ENV_STATE_DIM,)),
        }
        if self.obs_type == "pixels_agent_pos":
            self.features["pixels"] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(self.observation_height, self.observation_width, 3)
            )

    @property
    def feature_names(self) -> dict[str, list[str]]:
        """``agent_pos`` and ``environment_state`` entry names (recorded datasets carry these)."""
        return {"agent_pos": list(AGENT_POS_NAMES), "environment_state": list(ENV_STATE_NAMES)}

    @property
    def package_name(self) -> str:
        return PACKAGE_NAME

    @property
    def gym_id(self) -> str:
        return f"{PACKAGE_NAME}/metaworld-{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        return {
            "obs_type": self.obs_type,
            "render_mode": self.render_mode,
            "observation_height": self.observation_height,
            "observation_width": self.observation_width,
            "render_quality": self.render_quality,
            "max_episode_steps": self.episode_length,
        }


def register_gym_ids() -> None:
    """Register ``lerobot_env_embodied/metaworld-<task>`` for every Meta-World task (idempotent)."""
    import gymnasium as gym

    for task in metaworld_tasks():
        gym_id = f"{PACKAGE_NAME}/metaworld-{task}"
        if gym_id not in gym.registry:
            gym.register(
                id=gym_id,
                entry_point="lerobot_env_embodied.metaworld_env:MetaworldExpertEnv",
                max_episode_steps=MAX_EPISODE_STEPS,
                kwargs={"task": task},
            )
