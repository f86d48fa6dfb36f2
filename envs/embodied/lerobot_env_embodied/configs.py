"""LeRobot env configs: ``--env.type=fetch`` and ``--env.type=obstacle``.

Both follow LeRobot's ``PushtEnv``: raw env keys ``agent_pos`` / ``environment_state`` / ``pixels`` / ``action`` map
to ``observation.state`` / ``observation.environment_state`` / ``observation.image`` / ``action``. Every observation
carries ``agent_pos`` (Ds,) and ``environment_state`` (De,); ``obs_type="pixels_agent_pos"`` adds ``pixels``
(H, W, 3) uint8.

| type     | task                 | Ds | De | A | fps | episode_length |
|----------|----------------------|----|----|---|-----|----------------|
| fetch    | FetchReach-v4        | 10 |  6 | 4 | 25  | 50             |
| fetch    | FetchPush-v4         | 10 | 15 | 4 | 25  | 50             |
| fetch    | FetchPickAndPlace-v4 | 10 | 15 | 4 | 25  | 50             |
| obstacle | Obstacle-v0          |  4 |  2 | 2 | 20  | 100            |

Fetch's cameras: ``--env.cameras=[front,side]`` (names from ``lerobot_env_embodied.fetch.FETCH_CAMERAS``) makes
``pixels`` a dict, raw keys ``pixels/<name>`` -> ``observation.images.<name>`` (LeRobot's ``OBS_IMAGES`` layout, as
its ``aloha`` / ``libero`` configs); unset (default) keeps the single ``observation.image``.

Fetch's ``De`` is for the default ``--env.obs_layout=relative``; ``world`` (the older layout) has De 3 for Reach.
``feature_names`` names every entry of each vector feature (recorded datasets carry these names).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_IMAGES, OBS_STATE

from lerobot_env_embodied import fetch as _fetch
from lerobot_env_embodied import obstacle as _obstacle
from lerobot_env_embodied.perturbation import PerturbationConfig, normalize_perturbation
from lerobot_env_embodied.randomization import RANDOMIZATION_KEYS, validate_range

PACKAGE_NAME = "lerobot_env_embodied"
OBS_TYPES: tuple[str, ...] = ("state", "pixels_agent_pos")

# env type -> valid tasks
TASKS: dict[str, tuple[str, ...]] = {
    "fetch": _fetch.FETCH_TASKS,
    "obstacle": _obstacle.OBSTACLE_TASKS,
}

# task -> (Ds, De, A), Fetch's De in the default observation layout
TASK_DIMS: dict[str, tuple[int, int, int]] = {
    **{
        t: (_fetch.AGENT_POS_DIM, _fetch.fetch_env_state_dim(t), _fetch.ACTION_DIM)
        for t in _fetch.FETCH_TASKS
    },
    **{
        t: (_obstacle.AGENT_POS_DIM, _obstacle.ENV_STATE_DIM, _obstacle.ACTION_DIM)
        for t in _obstacle.OBSTACLE_TASKS
    },
}


@dataclass
class RandomizationConfig:
    """Per-episode domain randomization, sampled from the reset seed; every field None (off) by default.

    Each field is ``[low, high]``; one value per episode is drawn uniformly from it.
    """

    # Absolute sliding friction coefficient set on both touching surfaces (Fetch: table, block and fingers,
    # nominal 1.0; obstacle: floor and puck, nominal 1.0). E.g. [0.5,1.5].
    friction: list[float] | None = None
    # Factor on the mass and inertia of the task bodies (Fetch: the block, or the robot for Reach; obstacle: puck).
    mass_scale: list[float] | None = None
    # Factor on joint damping (Fetch: every joint but the immobilised base; obstacle: the puck's x/y joints).
    damping_scale: list[float] | None = None

    def __post_init__(self):
        for key in RANDOMIZATION_KEYS:
            value = getattr(self, key)
            validate_range(key, value)
            if value is not None:
                setattr(self, key, [float(v) for v in value])

    @property
    def enabled(self) -> bool:
        """True when any field is set."""
        return any(getattr(self, k) is not None for k in RANDOMIZATION_KEYS)


SIZE_FIELDS: tuple[str, ...] = ("observation_height", "observation_width", "episode_length", "fps")


def check_sizes(cfg) -> None:
    """Raise ValueError naming the field unless every one of :data:`SIZE_FIELDS` of ``cfg`` is a positive int."""
    for name in SIZE_FIELDS:
        value = getattr(cfg, name)
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"`{name}` must be a positive integer. Got {value!r}.")


class _EmbodiedEnvMixin:
    """Validation, features and gym plumbing shared by the suite's env configs."""

    def _validate_and_build_features(self) -> None:
        valid = TASKS[self.type]
        if self.task not in valid:
            raise ValueError(
                f"Unknown task {self.task!r} for --env.type={self.type}. Valid tasks: {', '.join(valid)}. "
                f"Pass e.g. --env.task={valid[0]}."
            )
        if self.obs_type not in OBS_TYPES:
            raise ValueError(
                f"`obs_type` must be one of {list(OBS_TYPES)}. Got {self.obs_type!r}; "
                "use --env.obs_type=state or --env.obs_type=pixels_agent_pos."
            )
        check_sizes(self)
        if self.render_mode != "rgb_array":
            raise ValueError(f"`render_mode` must be 'rgb_array'. Got {self.render_mode!r}.")
        if isinstance(self.randomize, dict):
            self.randomize = RandomizationConfig(**self.randomize)
        ds, de, a = self._task_dims()
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(a,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(ds,)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(de,)),
        }
        if self.obs_type == "pixels_agent_pos":
            self.features["pixels"] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(self.observation_height, self.observation_width, 3)
            )

    def _task_dims(self) -> tuple[int, int, int]:
        return TASK_DIMS[self.task]

    @property
    def feature_names(self) -> dict[str, list[str]]:
        """Raw env key -> the name of every entry of that vector feature (``{}`` where none are defined)."""
        return {}

    @property
    def package_name(self) -> str:
        return PACKAGE_NAME

    @property
    def gym_id(self) -> str:
        return f"{PACKAGE_NAME}/{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        return {
            "obs_type": self.obs_type,
            "render_mode": self.render_mode,
            "observation_height": self.observation_height,
            "observation_width": self.observation_width,
            "randomize": asdict(self.randomize),
            "max_episode_steps": self.episode_length,
        }


def _features_map() -> dict[str, str]:
    return {
        ACTION: ACTION,
        "agent_pos": OBS_STATE,
        "environment_state": OBS_ENV_STATE,
        "pixels": OBS_IMAGE,
    }


@dataclass
class _EmbodiedEnvConfig(_EmbodiedEnvMixin, EnvConfig):
    """The fields every env config of the suite shares (not a registered type itself)."""

    # "state" (agent_pos + environment_state) or "pixels_agent_pos" (adds a rendered camera image).
    obs_type: str = "state"
    # Rendered image size (pixels observation and render()).
    observation_height: int = 96
    observation_width: int = 96
    render_mode: str = "rgb_array"
    # Domain randomization, off by default: e.g. --env.randomize.friction=[0.5,1.5].
    randomize: RandomizationConfig = field(default_factory=RandomizationConfig)
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=_features_map)

    def __post_init__(self):
        self._validate_and_build_features()


@EnvConfig.register_subclass("fetch")
@dataclass
class FetchEnv(_EmbodiedEnvConfig):
    """gymnasium-robotics Fetch v4 tasks with scripted experts (``--env.type=fetch``)."""

    # One of FetchReach-v4, FetchPush-v4, FetchPickAndPlace-v4.
    task: str | None = "FetchPush-v4"
    # Control frequency (20 substeps of 2 ms).
    fps: int = _fetch.FPS
    # Steps per episode (gymnasium-robotics' own limit is 50).
    episode_length: int = _fetch.DEFAULT_EPISODE_LENGTH
    # environment_state layout: "relative" (block - gripper, goal - block, ...; default) or "world" (the older
    # absolute layout with block Euler angles). A checkpoint runs only on the layout it was trained on.
    obs_layout: str = _fetch.DEFAULT_OBS_LAYOUT
    # The expert that labels demos and DAgger rounds (``expert_action()``): "scripted" (default) or "recovering"
    # (FetchPush's stateless vector field that corrects a drift instead of lifting and restarting).
    expert: str = _fetch.DEFAULT_EXPERT
    # Test-time perturbations, off by default: --env.perturb.action_noise=0.3 (Gaussian std on executed actions),
    # --env.perturb.shove=0.05 (metres, the block pushed sideways at step --env.perturb.shove_step=20).
    perturb: PerturbationConfig = field(default_factory=PerturbationConfig)
    # Named cameras, e.g. --env.cameras=[front,side,wrist] (FETCH_CAMERAS: front = the single camera's view, side =
    # orthogonal to it, wrist = moves with the gripper): each becomes observation.images.<name>. Unset (default):
    # the single observation.image. Used with obs_type=pixels_agent_pos. (A string "[a,b]" is accepted and read
    # as the list: draccus passes a choice type's CLI value through unparsed.)
    cameras: list[str] | str | None = None
    # Render shadows from a light straight above the table (off by default: 4-5x slower frames on software EGL, and
    # at 64 px the goal's shadow is a pixel or two; a second camera reads depth better: docs/notes/cameras.md).
    shadows: bool = False
    # Zero-pad environment_state at its end to this many entries (unset: the task's own width, Reach 6, Push 15), so
    # the demos of several tasks share one dataset's features and one policy: e.g. --env.env_state_dim=15 for
    # FetchReach-v4 + FetchPush-v4 (pi0's max_state_dim, at the data boundary). The entries are then named
    # environment_state_<i>; record, train and evaluate with the same value.
    env_state_dim: int | None = None
    # Unset (default): the task's own objective; "reach": move the gripper to the red target (FetchReach's success
    # test, instruction and expert) in this task's scene, e.g. env.task=FetchPush-v4 env.objective=reach: the
    # demos of both objectives then share their states and only the instruction tells them apart.
    objective: str | None = None

    def __post_init__(self):
        cams = _fetch.check_cameras(self.cameras)
        self.cameras = None if cams is None else list(cams)
        _fetch.check_obs_layout(self.obs_layout)
        _fetch.check_objective(self.objective)
        if self.task in _fetch.FETCH_TASKS:  # an unknown task is refused below, naming the valid ones
            _fetch.check_env_state_dim(self.task, self.obs_layout, self.env_state_dim)
        _fetch.check_expert(self.expert)
        self.perturb = normalize_perturbation(self.perturb)
        if self.perturb.shove > 0 and not _fetch.fetch_has_object(self.task):
            raise ValueError(
                f"`perturb.shove` moves the block, and {self.task} has none; use it with FetchPush-v4 or "
                "FetchPickAndPlace-v4, or set --env.perturb.shove=0."
            )
        super().__post_init__()
        if self.cameras is not None and "pixels" in self.features:
            frame = self.features.pop("pixels")  # (H, W, 3), the same for every camera
            for cam in self.cameras:
                self.features[f"pixels/{cam}"] = frame
                self.features_map[f"pixels/{cam}"] = f"{OBS_IMAGES}.{cam}"

    def _task_dims(self) -> tuple[int, int, int]:
        ds, _, a = TASK_DIMS[self.task]
        return ds, self.env_state_dim or _fetch.fetch_env_state_dim(self.task, self.obs_layout), a

    @property
    def feature_names(self) -> dict[str, list[str]]:
        """``agent_pos`` and ``environment_state`` entry names in this config's layout (generic when padded)."""
        env_names = (
            _fetch.fetch_env_state_names(self.task, self.obs_layout)
            if self.env_state_dim is None
            else _fetch.padded_env_state_names(self.env_state_dim)
        )
        return {"agent_pos": list(_fetch.AGENT_POS_NAMES), "environment_state": env_names}

    @property
    def gym_kwargs(self) -> dict:
        return {
            **super().gym_kwargs,
            "obs_layout": self.obs_layout,
            "expert": self.expert,
            "perturb": asdict(self.perturb),
            "cameras": self.cameras,
            "shadows": self.shadows,
            "env_state_dim": self.env_state_dim,
            "objective": self.objective,
        }


@EnvConfig.register_subclass("obstacle")
@dataclass
class ObstacleEnv(_EmbodiedEnvConfig):
    """The two-mode planar obstacle task with a bimodal scripted expert (``--env.type=obstacle``)."""

    # Only Obstacle-v0.
    task: str | None = "Obstacle-v0"
    # Control frequency (5 substeps of 10 ms).
    fps: int = _obstacle.FPS
    # Steps per episode (the expert needs about 50; success or a collision ends an episode early).
    episode_length: int = _obstacle.DEFAULT_EPISODE_LENGTH
