"""Configuration of the receding-horizon diffusion policy (`--policy.type=rh_diffusion`)."""

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig, DiffuserSchedulerConfig
from lerobot_embodied_cameras import OBSERVATION_MODES, select_observations

DENOISERS = ("unet", "transformer")
IMAGE_POOLS = ("spatial_softmax", "avg", "flatten")
IMAGE_ENCODERS = ("conv", "resnet18")
SAMPLERS = ("ddim", "dpmsolver++", "ddpm")
PREDICTION_TYPES = ("epsilon", "sample")
EXECUTION_MODES = ("receding_horizon", "temporal_ensemble", "inpainting")


@PreTrainedConfig.register_subclass("rh_diffusion")
@dataclass
class RhDiffusionConfig(PreTrainedConfig):
    """Receding-horizon diffusion policy: obs (B, To, D) -> action chunk (B, H, A), Ta of them executed.

    Timeline for To = 2, H = 6, Ta = 4 (t is the current step, the chunk starts at t)::

        step      | t-1 | t | t+1 | t+2 | t+3 | t+4 |
        obs       |  o  | o |     |     |     |     |
        predicted |     | a |  a  |  a  |  a  |  a  |  a   <- H = 6 actions from t
        executed  |     | a |  a  |  a  |  a  |     |      <- Ta = 4, then re-plan

    The first `n_obs_steps` observations after `reset()` are the first observation repeated (the same padding
    LeRobotDataset applies at episode starts). With `inference_delay = d`, the next chunk is planned when d
    actions are left; its first d actions are those d committed ones, and it contributes Ta new actions, so
    `d + Ta <= H`.

    Execution modes (`execution_mode`):
      - "receding_horizon": sample H actions, execute Ta, observe, re-plan; the unexecuted tail is dropped.
      - "temporal_ensemble": sample every step; the action for step t is sum_i w_i a_i(t) / sum_i w_i over the
        chunks still covering t, with w_i = exp(-m i), i = the chunk's age in steps (0 = newest),
        m = `temporal_ensemble_coeff` (m > 0 favours fresh chunks, m < 0 old ones, 0 is a plain mean).
      - "inpainting": like receding horizon, but the unexecuted tail of the previous chunk is blended into the
        new sample at every denoising step (RePaint-style replacement) with weight `inpaint_weight` at the seam
        decaying as exp(-j / inpaint_decay) along the chunk (j = steps after the committed prefix), so
        consecutive chunks join without a jump.

    Inputs: any of `observation.state`, `observation.environment_state` and `observation.images.*` (at least
    one). The language `task` string is ignored. Output: `action`.
    """

    # Inputs / output structure.
    # Observation steps To fed to the policy (the current one and To - 1 before it).
    n_obs_steps: int = 2
    # Prediction horizon H: actions sampled per chunk, starting at the current step.
    horizon: int = 8
    # Executed steps Ta per chunk before re-planning (1: re-plan every step, closed loop; see bench/RESULTS.md).
    n_action_steps: int = 1

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MIN_MAX,
            "ENV": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.MIN_MAX,
        }
    )
    # Normalization floor, in each feature's own unit (Fetch: metres): no state, environment-state or action
    # dimension is divided by less than this, so a near-constant, noisy entry (a blocked finger's 1e-4 m jitter) is
    # not stretched into a full-range feature. MIN_MAX: a (max - min) below it is widened about its centre;
    # MEAN_STD: a std below it is raised to it. Applied to the dataset stats, so checkpoints store the floored
    # stats. 0 turns it off.
    norm_floor: float = 1e-3

    # Observation encoders.
    # Hidden and output width of the state / environment-state MLPs (per observation step).
    state_encoder_dim: int = 64
    # Image encoder: "conv" (small conv net with GroupNorm) or "resnet18" (torchvision, needs weights path).
    image_encoder: str = "conv"
    # Local path of torchvision ResNet-18 weights (a state_dict file); required for image_encoder="resnet18".
    image_encoder_weights_path: str | None = None
    # Width of the per-camera image feature.
    image_feature_dim: int = 64
    # How the conv encoder turns its last feature map into a vector: "spatial_softmax" (LeRobot's SpatialSoftmax:
    # the expected (x, y) of `spatial_softmax_num_keypoints` learned keypoints, so *where* something is survives)
    # or "avg" (global average pooling: what is in view, not where; FetchReach from 64 px after 5000 steps: 14/100
    # against spatial_softmax's 31/100, bench/RESULTS.md) or "flatten" (the last map flattened into the Linear, as
    # the mlp's encoder: every position keeps its own weights; see docs/notes/cameras.md for the measurement).
    image_pool: str = "spatial_softmax"
    spatial_softmax_num_keypoints: int = 32
    # One conv encoder per camera (True) or one shared by the cameras (False, default): either way the per-camera
    # features are concatenated, so which camera saw what is kept.
    image_encoder_per_camera: bool = False
    # Which observations reach the policy: "auto" (default): with camera images, the images and observation.state
    # only (the privileged observation.environment_state, which holds the goal and the block, is left out); without
    # images, every input feature (the state path). "pixels": images + state, an error without images. "all": every
    # input feature, environment_state included.
    observation: str = "auto"
    # Random-shift augmentation while training (DrQ / diffusion policy's random crop): each camera image is padded
    # by this many pixels (edge replicated) and cropped back at a random offset, the same offset for the To steps
    # of a sample; drawn from torch's global RNG (seeded by --seed). 0 turns it off; inference never shifts.
    image_random_shift: int = 4

    # Denoiser.
    # Denoiser network: "unet" (1D temporal conv U-Net with FiLM) or "transformer".
    denoiser: str = "unet"
    # U-Net channel width per level; the horizon must be divisible by 2 ** (len(down_dims) - 1).
    down_dims: tuple[int, ...] = (64, 128)
    # U-Net temporal convolution kernel size (odd).
    kernel_size: int = 5
    # GroupNorm groups in the U-Net blocks (must divide every width in down_dims).
    n_groups: int = 8
    # Width of the sinusoidal + MLP diffusion-step embedding.
    diffusion_step_embed_dim: int = 64
    # FiLM with scale and bias (True) or bias only (False).
    use_film_scale_modulation: bool = True
    # Transformer denoiser width, depth and heads.
    transformer_dim: int = 96
    transformer_layers: int = 3
    transformer_heads: int = 4

    # Noise schedule and sampling.
    # Forward-process steps of the DDPM training schedule.
    num_train_timesteps: int = 100
    # diffusers beta schedule of the training schedule.
    beta_schedule: str = "squaredcos_cap_v2"
    # What the denoiser predicts: "sample" (the clean chunk) or "epsilon" (the noise).
    prediction_type: str = "sample"
    # Clip the predicted clean chunk to [-clip_sample_range, clip_sample_range] (normalized actions).
    clip_sample: bool = True
    clip_sample_range: float = 1.0
    # Inference sampler: "ddim", "dpmsolver++" (diffusers DPM-Solver++ multistep) or "ddpm".
    sampler: str = "ddim"
    # Denoising steps at inference (<= num_train_timesteps). 4: one FetchPush checkpoint succeeds 100/100 with DDIM-4
    # against 99/100 with DDIM-10 on the same 100 seeds (bench/RESULTS.md § rh_diffusion_steps), 2.5x fewer passes.
    num_inference_steps: int = 4
    # Seed of the sampling generator created at `reset()` when no seed is passed; None: drawn from torch's global
    # RNG at `reset()`, so LeRobot's `--seed` / `set_seed(seed)` makes rollouts reproducible.
    inference_seed: int | None = None

    # Execution at inference.
    # "receding_horizon", "temporal_ensemble" or "inpainting" (see the class docstring).
    execution_mode: str = "receding_horizon"
    # m in the ensembling weights exp(-m * age).
    temporal_ensemble_coeff: float = 0.01
    # Blend weight of the previous plan at the first free step of a new chunk, in [0, 1].
    inpaint_weight: float = 0.9
    # Decay length (steps) of the inpainting weight along the chunk; must be > 0.
    inpaint_decay: float = 4.0
    # d: actions that run while the next chunk is computed (committed prefix of the next chunk).
    inference_delay: int = 0

    # EMA of the weights (used at inference): decay = 1 - (1 + step / inv_gamma) ** -power, clamped.
    use_ema: bool = True
    ema_power: float = 0.75
    ema_inv_gamma: float = 1.0
    ema_min_decay: float = 0.0
    ema_max_decay: float = 0.9999

    # Training.
    # Mask the loss on actions padded past the episode end.
    do_mask_loss_for_padding: bool = False
    # Weight of an auxiliary regression loss: a Linear head from the observation embedding to the normalized action
    # chunk, its MSE added to the denoising loss, so the observation encoder also learns from the direct error an
    # mlp learns from (the head is used in training only). 0 (default): off, no head.
    aux_regression_weight: float = 0.0
    optimizer_lr: float = 1e-3
    optimizer_betas: tuple[float, float] = (0.95, 0.999)
    optimizer_eps: float = 1e-8
    optimizer_weight_decay: float = 1e-6
    scheduler_name: str = "cosine"
    scheduler_warmup_steps: int = 100

    def __post_init__(self):
        super().__post_init__()
        self.down_dims = tuple(self.down_dims)
        self.optimizer_betas = tuple(self.optimizer_betas)
        if self.n_obs_steps < 1:
            raise ValueError(
                f"`n_obs_steps` (To) must be >= 1. Got {self.n_obs_steps}. Use 1 for the current observation only."
            )
        if not self.norm_floor >= 0:
            raise ValueError(f"`norm_floor` must be >= 0 (0 turns it off). Got {self.norm_floor}.")
        if self.horizon < 1:
            raise ValueError(f"`horizon` (H) must be >= 1. Got {self.horizon}.")
        if not 1 <= self.n_action_steps <= self.horizon:
            raise ValueError(
                f"`n_action_steps` (Ta) must be in [1, horizon={self.horizon}]. Got {self.n_action_steps}. "
                f"Lower --policy.n_action_steps or raise --policy.horizon."
            )
        if self.inference_delay < 0 or self.inference_delay + self.n_action_steps > self.horizon:
            raise ValueError(
                f"`inference_delay` (d) must satisfy 0 <= d and d + n_action_steps <= horizon; got d="
                f"{self.inference_delay}, n_action_steps={self.n_action_steps}, horizon={self.horizon}. "
                "Lower --policy.inference_delay or --policy.n_action_steps, or raise --policy.horizon."
            )
        if self.execution_mode == "temporal_ensemble" and self.inference_delay > 0:
            raise ValueError(
                f"`inference_delay`={self.inference_delay} applies to receding_horizon / inpainting only; "
                "temporal_ensemble plans every step. Set --policy.inference_delay=0 or change execution_mode."
            )
        for name, value, allowed in (
            ("denoiser", self.denoiser, DENOISERS),
            ("image_encoder", self.image_encoder, IMAGE_ENCODERS),
            ("image_pool", self.image_pool, IMAGE_POOLS),
            ("sampler", self.sampler, SAMPLERS),
            ("prediction_type", self.prediction_type, PREDICTION_TYPES),
            ("execution_mode", self.execution_mode, EXECUTION_MODES),
            ("observation", self.observation, OBSERVATION_MODES),
        ):
            if value not in allowed:
                raise ValueError(f"`{name}` must be one of {list(allowed)}. Got {value!r}.")
        if not 1 <= self.num_inference_steps <= self.num_train_timesteps:
            raise ValueError(
                f"`num_inference_steps` must be in [1, num_train_timesteps={self.num_train_timesteps}]. "
                f"Got {self.num_inference_steps}."
            )
        if len(self.down_dims) < 1:
            raise ValueError(f"`down_dims` needs at least one width. Got {self.down_dims}.")
        factor = 2 ** (len(self.down_dims) - 1)
        if self.denoiser == "unet" and self.horizon % factor != 0:
            raise ValueError(
                f"`horizon` must be a multiple of 2 ** (len(down_dims) - 1) = {factor} for the U-Net. Got "
                f"horizon={self.horizon}, down_dims={self.down_dims}. Use horizon={factor * -(-self.horizon // factor)} "
                "or fewer down_dims."
            )
        if any(d % self.n_groups for d in self.down_dims):
            raise ValueError(
                f"`n_groups`={self.n_groups} must divide every width in down_dims={self.down_dims}."
            )
        if self.kernel_size < 1 or self.kernel_size % 2 == 0:
            raise ValueError(f"`kernel_size` must be odd and positive. Got {self.kernel_size}.")
        if self.transformer_dim % self.transformer_heads:
            raise ValueError(
                f"`transformer_heads`={self.transformer_heads} must divide transformer_dim={self.transformer_dim}."
            )
        if not 0.0 <= self.inpaint_weight <= 1.0:
            raise ValueError(f"`inpaint_weight` must be in [0, 1]. Got {self.inpaint_weight}.")
        if self.inpaint_decay <= 0:
            raise ValueError(f"`inpaint_decay` must be > 0 (steps). Got {self.inpaint_decay}.")
        if not 0.0 <= self.ema_min_decay <= self.ema_max_decay <= 1.0:
            raise ValueError(
                "EMA decays must satisfy 0 <= ema_min_decay <= ema_max_decay <= 1. Got "
                f"ema_min_decay={self.ema_min_decay}, ema_max_decay={self.ema_max_decay}."
            )
        if not isinstance(self.image_random_shift, int) or self.image_random_shift < 0:
            raise ValueError(
                f"`image_random_shift` must be an integer >= 0 (pixels; 0 = off). Got {self.image_random_shift!r}."
            )
        if not self.aux_regression_weight >= 0:
            raise ValueError(
                f"`aux_regression_weight` must be >= 0 (0 = off). Got {self.aux_regression_weight}."
            )
        if self.clip_sample_range <= 0:
            raise ValueError(f"`clip_sample_range` must be > 0. Got {self.clip_sample_range}.")
        if self.image_encoder == "resnet18" and self.image_encoder_weights_path is None:
            raise ValueError(
                "`image_encoder='resnet18'` loads torchvision ResNet-18 weights from a local file only: set "
                "--policy.image_encoder_weights_path=/path/to/resnet18.pth, or use --policy.image_encoder=conv."
            )

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(
            lr=self.optimizer_lr,
            betas=self.optimizer_betas,
            eps=self.optimizer_eps,
            weight_decay=self.optimizer_weight_decay,
        )

    def get_scheduler_preset(self) -> DiffuserSchedulerConfig:
        return DiffuserSchedulerConfig(name=self.scheduler_name, num_warmup_steps=self.scheduler_warmup_steps)

    def validate_features(self) -> None:
        """Check the input/output features; called by `RhDiffusionPolicy.__init__`.

        First narrows `input_features` to what `observation` lets through (:func:`select_observations`), so the
        saved config and the processors list only what the policy reads.
        """
        self.input_features = select_observations(self.input_features, self.observation)
        if self.robot_state_feature is None and self.env_state_feature is None and not self.image_features:
            raise ValueError(
                "rh_diffusion needs at least one of `observation.state`, `observation.environment_state` or "
                f"`observation.images.*` among the input features. Got {list(self.input_features)}."
            )
        if self.action_feature is None:
            raise ValueError(
                f"rh_diffusion needs an `action` output feature. Got {list(self.output_features)}."
            )
        shapes = {k: tuple(f.shape) for k, f in self.image_features.items()}
        if len(set(shapes.values())) > 1:
            raise ValueError(f"All camera images must have the same (C, H, W) shape. Got {shapes}.")

    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.horizon))

    @property
    def reward_delta_indices(self) -> None:
        return None
