"""Configuration of the MLP behaviour-cloning baseline (`--policy.type=mlp`)."""

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamWConfig
from lerobot.optim.schedulers import CosineAnnealingWithWarmupSchedulerConfig
from lerobot_embodied_cameras import OBSERVATION_MODES, select_observations

ACTIVATIONS = ("relu", "gelu", "mish", "silu")
LOSSES = ("mse", "l1")


@PreTrainedConfig.register_subclass("mlp")
@dataclass
class MlpConfig(PreTrainedConfig):
    """Deterministic MLP behaviour cloning: obs (B, To, D) -> action chunk (B, H, A), Ta of them executed.

    The default is per-step control (To = H = Ta = 1): one observation in, one action out, every step. A short
    chunk (H > 1) is predicted in one forward pass; Ta of its actions run before the next prediction::

        step      | t-1 | t | t+1 | t+2 | t+3 |      To = 2, H = 4, Ta = 2
        obs       |  o  | o |     |     |     |
        predicted |     | a |  a  |  a  |  a  |
        executed  |     | a |  a  |     |     |      then predict again

    The first `n_obs_steps` observations after `reset()` are the first observation repeated (the same padding
    LeRobotDataset applies at episode starts). There is no sampling: the same observation gives the same action.

    Inputs: `observation.state` and/or `observation.environment_state` (concatenated), and optionally
    `observation.image` / `observation.images.*` through a small conv encoder per camera. The language `task`
    string is ignored. Output: `action`.
    """

    # Inputs / output structure.
    # Observation steps To fed to the policy (the current one and To - 1 before it), concatenated.
    n_obs_steps: int = 1
    # Prediction horizon H: actions predicted per forward pass, starting at the current step (1 = per-step).
    horizon: int = 1
    # Executed steps Ta per prediction before predicting again (1 <= Ta <= H).
    n_action_steps: int = 1

    # Normalization mode per feature type (VISUAL, STATE, ENV, ACTION): MEAN_STD, MIN_MAX or IDENTITY.
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MEAN_STD,
            "ENV": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MIN_MAX,
        }
    )

    # Network.
    # Widths of the hidden layers of the MLP head (one Linear + activation each).
    hidden_dims: tuple[int, ...] = (256, 256, 256)
    # Hidden activation: "relu", "gelu", "mish" or "silu".
    activation: str = "relu"
    # LayerNorm after each hidden Linear (before the activation).
    layer_norm: bool = False
    # Dropout probability after each hidden activation (0 = none).
    dropout: float = 0.0

    # Image encoder (used only when the input features include images).
    # Channels of the small conv encoder's stride-2 3x3 convolutions, one per layer.
    image_encoder_channels: tuple[int, ...] = (16, 32, 64)
    # Width of the per-camera, per-step image feature.
    image_feature_dim: int = 64
    # Which observations reach the policy: "auto" (default): with camera images, the images and observation.state
    # only (the privileged observation.environment_state, which holds the goal and the block, is left out); without
    # images, every input feature (the state path). "pixels": images + state, an error without images. "all": every
    # input feature, environment_state included.
    observation: str = "auto"
    # Random-shift augmentation while training (DrQ / diffusion policy's random crop): each camera image is padded
    # by this many pixels (edge replicated) and cropped back at a random offset, the same offset for the To steps
    # of a sample; drawn from torch's global RNG (seeded by --seed). 0 turns it off; inference never shifts.
    image_random_shift: int = 4

    # Training.
    # Regression loss on normalized actions: "mse" or "l1".
    loss: str = "mse"
    # Leave actions padded past the episode end (`action_is_pad`) out of the loss (only matters for H > 1).
    do_mask_loss_for_padding: bool = True
    # AdamW peak learning rate, betas, weight decay, gradient-norm clip.
    optimizer_lr: float = 1e-3
    optimizer_betas: tuple[float, float] = (0.9, 0.999)
    optimizer_weight_decay: float = 1e-4
    optimizer_grad_clip_norm: float = 10.0
    # Linear warm-up steps; then cosine annealing to 0 over the rest of training (adapts to --steps).
    scheduler_warmup_steps: int = 100

    def __post_init__(self):
        super().__post_init__()
        self.hidden_dims = tuple(self.hidden_dims)
        self.image_encoder_channels = tuple(self.image_encoder_channels)
        self.optimizer_betas = tuple(self.optimizer_betas)
        if self.n_obs_steps < 1:
            raise ValueError(
                f"`n_obs_steps` (To) must be >= 1. Got {self.n_obs_steps}. Use 1 for the current observation only."
            )
        if self.horizon < 1:
            raise ValueError(f"`horizon` (H) must be >= 1. Got {self.horizon}. Use 1 for per-step control.")
        if not 1 <= self.n_action_steps <= self.horizon:
            raise ValueError(
                f"`n_action_steps` (Ta) must be in [1, horizon={self.horizon}]. Got {self.n_action_steps}. "
                "Lower --policy.n_action_steps or raise --policy.horizon."
            )
        if not self.hidden_dims or any(d < 1 for d in self.hidden_dims):
            raise ValueError(
                f"`hidden_dims` must be one or more positive widths. Got {self.hidden_dims}. "
                "E.g. --policy.hidden_dims=[256,256]."
            )
        if not self.image_encoder_channels or any(c < 1 for c in self.image_encoder_channels):
            raise ValueError(
                f"`image_encoder_channels` must be one or more positive channel counts. Got "
                f"{self.image_encoder_channels}. E.g. --policy.image_encoder_channels=[16,32,64]."
            )
        if self.image_feature_dim < 1:
            raise ValueError(f"`image_feature_dim` must be >= 1. Got {self.image_feature_dim}.")
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"`activation` must be one of {list(ACTIVATIONS)}. Got {self.activation!r}. "
                "Set --policy.activation=relu (or gelu, mish, silu)."
            )
        if self.loss not in LOSSES:
            raise ValueError(
                f"`loss` must be one of {list(LOSSES)}. Got {self.loss!r}. Set --policy.loss=mse or --policy.loss=l1."
            )
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"`dropout` must be in [0, 1). Got {self.dropout}. Use 0 for no dropout.")
        if self.optimizer_lr <= 0:
            raise ValueError(f"`optimizer_lr` must be > 0. Got {self.optimizer_lr}.")
        if self.observation not in OBSERVATION_MODES:
            raise ValueError(
                f"`observation` must be one of {list(OBSERVATION_MODES)}. Got {self.observation!r}."
            )
        if not isinstance(self.image_random_shift, int) or self.image_random_shift < 0:
            raise ValueError(
                f"`image_random_shift` must be an integer >= 0 (pixels; 0 = off). Got {self.image_random_shift!r}."
            )
        if self.scheduler_warmup_steps < 0:
            raise ValueError(
                f"`scheduler_warmup_steps` must be >= 0. Got {self.scheduler_warmup_steps}. Use 0 for no warm-up."
            )

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            betas=self.optimizer_betas,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> CosineAnnealingWithWarmupSchedulerConfig:
        return CosineAnnealingWithWarmupSchedulerConfig(num_warmup_steps=self.scheduler_warmup_steps)

    def validate_features(self) -> None:
        """Check the input/output features; called by `MlpPolicy.__init__`.

        First narrows `input_features` to what `observation` lets through (:func:`select_observations`), so the
        saved config and the processors list only what the policy reads.
        """
        self.input_features = select_observations(self.input_features, self.observation)
        if self.robot_state_feature is None and self.env_state_feature is None and not self.image_features:
            raise ValueError(
                "mlp needs at least one of `observation.state`, `observation.environment_state` or "
                f"`observation.image(s)` among the input features. Got {list(self.input_features)}."
            )
        if self.action_feature is None:
            raise ValueError(f"mlp needs an `action` output feature. Got {list(self.output_features)}.")
        if len(self.action_feature.shape) != 1:
            raise ValueError(
                f"mlp predicts flat action vectors; `action` has shape {tuple(self.action_feature.shape)}. "
                "Flatten the action in the dataset."
            )
        for key, ft in self.image_features.items():
            if len(ft.shape) != 3:
                raise ValueError(f"Image feature {key!r} must be (C, H, W). Got {tuple(ft.shape)}.")

    @property
    def observation_delta_indices(self) -> list[int] | None:
        # None for To = 1: LeRobot then gives observations as (B, D), not (B, 1, D).
        return None if self.n_obs_steps == 1 else list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int] | None:
        # None for H = 1: LeRobot then gives `action` as (B, A); (B, H, A) with `action_is_pad` otherwise.
        return None if self.horizon == 1 else list(range(self.horizon))

    @property
    def reward_delta_indices(self) -> None:
        return None
