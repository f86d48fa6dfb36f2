"""Configuration of the tokenized vision-language-action policy (`--policy.type=tok_vla`)."""

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamWConfig
from lerobot.optim.schedulers import CosineAnnealingWithWarmupSchedulerConfig

TOKENIZER_KINDS = ("uniform", "quantile", "rvq", "fast")
DECODING_MODES = ("autoregressive", "parallel")
STATE_MODES = ("none", "text", "vector", "dim")
READOUTS = ("token", "expected")
DTYPES = ("float32", "bfloat16")
PROMPT_PLACEHOLDER = "{task}"


@PreTrainedConfig.register_subclass("tok_vla")
@dataclass
class TokVLAConfig(PreTrainedConfig):
    """Tokenized VLA: camera image(s) + instruction (+ state) -> K action tokens -> action chunk (B, H, A).

    The backbone is a Hugging Face vision-language model (`AutoModelForImageTextToText` + `AutoProcessor`)
    loaded from `vlm_path`, or, with `vlm_config="tiny"`, a small PaliGemma (SigLIP vision tower + Gemma
    decoder) built from scratch with a word-level vocabulary of the dataset's task strings. An action tokenizer
    (`lerobot_policy_tok_vla.tokenizers`) maps a chunk (H, A) to K codes; code c is the vocabulary id
    `action_token_offset + c` (the tail of the base vocabulary, as in OpenVLA). One more reserved id
    (`offset + V`) is the placeholder of parallel decoding.

    Sequence (autoregressive)::

        [<image> x n_img] <bos> What action should the robot take to {task}? [State: s_1 ... s_D] | a_1 ... a_K
        '--------------------------------- prompt (loss-free) -------------------------------'   '- CE -'

    Decoding is constrained to each position's action-id range (so a malformed chunk cannot be emitted) and to
    exactly K tokens; `decoding="parallel"` predicts all K in one forward pass from K placeholder tokens
    (OpenVLA-OFT), attending bidirectionally when the backbone has a prefix-LM mask (PaliGemma).
    Receding horizon: H actions predicted, `n_action_steps` (Ta) executed, then re-plan.

    Inputs: `observation.image` / `observation.images.*` (optional), `observation.state` and
    `observation.environment_state` (optional; as text bins, or as continuous tokens: one projected token per
    vector, as pi0 / SmolVLA, or one per dimension), the `task` string. At least one camera or state feature.
    Output: `action` in the dataset's own units (the tokenizer is fitted on raw actions).
    """

    # Inputs / output structure.
    # Prediction horizon H: actions per predicted chunk (the tokenizer's chunk length).
    chunk_size: int = 8
    # Executed steps Ta per chunk before re-planning (1: re-plan every step, the FetchPush recipe).
    n_action_steps: int = 1

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,  # the VLM's image processor normalizes
            "STATE": NormalizationMode.MIN_MAX,  # [-1, 1], then binned into text
            "ENV": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.IDENTITY,  # the action tokenizer works in the action's own units
        }
    )

    # Backbone.
    # Local folder or Hub id of a Hugging Face image-text-to-text model (weights are never downloaded here).
    vlm_path: str | None = None
    # "tiny": build a small PaliGemma with random initialisation (used when vlm_path is None).
    vlm_config: str = "tiny"
    # Prompt template; {task} is replaced by the instruction.
    prompt_template: str = "What action should the robot take to {task}?"
    # Instruction used when a batch carries no `task` strings.
    default_task: str = "complete the task"
    # When set, replaces every batch's `task` string (the swapped-instruction evaluation of a multi-task policy:
    # `lerobot eval policy.path=CKPT policy.instruction="move the gripper to the red target" ...`); None: the batch's.
    instruction: str | None = None
    # How `observation.state` / `observation.environment_state` (normalized to [-1, 1]) enter the model:
    # "text": binned into `state_bins` integers written after the prompt (pi0-FAST, suits a pretrained LM);
    # "vector": one continuous token per state feature, a linear projection of the vector zero-padded to
    # `max_state_dim` (pi0 / SmolVLA); "dim": one continuous token per dimension (x_i * w_i + b_i);
    # "none": the state is not read.
    state_mode: str = "vector"
    state_bins: int = 256
    # Width every state feature is zero-padded to in "vector" mode (pi0's max_state_dim), so datasets of
    # different tasks (different state widths) share the weights; also the widest feature "dim" accepts.
    max_state_dim: int = 32
    # Weights dtype: "float32" or "bfloat16".
    dtype: str = "float32"

    # Tiny backbone (vlm_config="tiny"): widths, depths, image size and context length.
    tiny_image_size: int = 32
    tiny_patch_size: int = 8
    tiny_vision_hidden_size: int = 32
    tiny_vision_layers: int = 1
    tiny_hidden_size: int = 64
    tiny_intermediate_size: int = 128
    tiny_layers: int = 2
    tiny_heads: int = 2
    tiny_max_length: int = 256
    # Extra words for the tiny vocabulary (the dataset's task strings are always included).
    tiny_extra_words: list[str] = field(default_factory=list)
    # Seed of the tiny backbone's random initialisation.
    tiny_seed: int = 0

    # Action tokenizer.
    # Folder of a fitted tokenizer (`lerobot tokenizer fit ... out=DIR`); else one of `action_tokenizer` is
    # fitted when the policy is created: uniform from the dataset's action min/max, the others on its chunks.
    action_tokenizer_path: str | None = None
    # "quantile" (default: 256 equal-mass bins per dimension fitted on the dataset's action chunks), "uniform"
    # (256 equal-width bins over min/max), "rvq" or "fast". Quantile is the default because it won the paired
    # tokenizer table on FetchPush from state: 92/100 vs uniform's 74/100 on training seed 1 (McNemar p = 0.0005),
    # 94/100 vs 85/100 on seed 0 (bench/tok_vla_tokenizers*.json, docs/notes/tok_vla-state-ablation.md).
    action_tokenizer: str = "quantile"
    # Bins per dimension (uniform / quantile).
    n_bins: int = 256
    # Action bounds of the binning tokenizers when no dataset is given (Fetch actions lie in [-1, 1]): uniform
    # without statistics, and quantile built without a dataset (its bins are then evenly spaced over the bounds).
    default_action_bounds: tuple[float, float] = (-1.0, 1.0)
    # RVQ options (fitted at policy creation when no path is given).
    rvq_levels: int = 4
    rvq_codebook_size: int = 256
    rvq_latents: int = 2
    rvq_steps: int = 1000
    # FAST options: BPE vocabulary size and DCT scale.
    fast_vocab_size: int = 512
    fast_scale: float = 10.0
    # Fixed token length K of a chunk for FAST (shorter chunks padded with its pad id); None: set at fit time.
    max_action_tokens: int | None = None
    # First vocabulary id of the action tokens; None: the tail of the base vocabulary (offset = base - V - 1).
    action_token_offset: int | None = None

    # Decoding.
    # "autoregressive" (K forward steps with a KV cache) or "parallel" (one pass from K learned query
    # embeddings, OpenVLA-OFT; trained that way too).
    decoding: str = "parallel"
    # 0 = greedy; > 0 samples from softmax(logits / temperature) with the policy's seeded generator.
    temperature: float = 0.0
    # Seed of the sampling generator created at `reset()` when no seed is passed; None: drawn from torch's global
    # RNG at `reset()`, so LeRobot's `--seed` / `set_seed(seed)` makes rollouts reproducible.
    inference_seed: int | None = None
    # What a chunk's actions are read from (ordered codes with parallel decoding only): "token" = the decoded
    # token's bin centre; "expected" = the expected bin value under each position's softmax (the quantity the L1
    # term trains, OpenVLA-OFT's continuous readout); the tokens themselves are decoded either way.
    action_readout: str = "token"

    # Fine-tuning.
    # Freeze the vision tower (full fine-tuning of the rest).
    freeze_vision_tower: bool = False
    # LoRA rank through peft (0 = full fine-tuning); targets every linear layer of the backbone.
    lora_rank: int = 0
    lora_alpha: int = 16
    gradient_checkpointing: bool = False

    # Objective (ordered codes only: uniform / quantile bins; rvq / fast codes are unordered and take plain CE).
    # Gaussian soft labels: the target of a value in bin c is softmax-normalized exp(-(j - c)^2 / (2 sigma^2))
    # over the bins j of its dimension (sigma in bins; 0 = one-hot cross-entropy).
    label_sigma: float = 2.0
    # Weight of an L1 term between the expected bin value (softmax over the bins . bin centres) and the target
    # action (OpenVLA-OFT's continuous signal, on the token logits); 0 = off.
    l1_weight: float = 1.0
    # Gaussian noise (std, in the normalized [-1, 1] units) added to every state value read in training (not at
    # inference): a regularizer against memorizing the demos' states; 0 = off.
    state_noise_std: float = 0.0
    # Log the offline gate (first-action MAE of the greedy chunk against the batch's first action) every N
    # training batches (0 = never); in eval mode (LeRobot's held-out split) every batch is logged as held-out.
    gate_log_every: int = 500

    # Training.
    optimizer_lr: float = 1e-3
    optimizer_betas: tuple[float, float] = (0.9, 0.95)
    optimizer_eps: float = 1e-8
    optimizer_weight_decay: float = 1e-4
    optimizer_grad_clip_norm: float = 1.0
    scheduler_warmup_steps: int = 100

    def __post_init__(self):
        super().__post_init__()
        self.optimizer_betas = tuple(self.optimizer_betas)
        self.default_action_bounds = tuple(self.default_action_bounds)
        if self.chunk_size < 1:
            raise ValueError(f"`chunk_size` (H) must be >= 1. Got {self.chunk_size}.")
        if not 1 <= self.n_action_steps <= self.chunk_size:
            raise ValueError(
                f"`n_action_steps` (Ta) must be in [1, chunk_size={self.chunk_size}]. Got {self.n_action_steps}. "
                "Lower --policy.n_action_steps or raise --policy.chunk_size."
            )
        for name, value, allowed in (
            ("action_tokenizer", self.action_tokenizer, TOKENIZER_KINDS),
            ("decoding", self.decoding, DECODING_MODES),
            ("state_mode", self.state_mode, STATE_MODES),
            ("dtype", self.dtype, DTYPES),
            ("action_readout", self.action_readout, READOUTS),
        ):
            if value not in allowed:
                raise ValueError(f"`{name}` must be one of {list(allowed)}. Got {value!r}.")
        if self.action_readout == "expected" and (
            self.decoding != "parallel" or self.action_tokenizer not in ("uniform", "quantile")
        ):
            raise ValueError(
                "`action_readout=expected` reads the expected bin value of ordered codes decoded in parallel: it "
                f"needs decoding=parallel and action_tokenizer uniform / quantile (got {self.decoding!r}, "
                f"{self.action_tokenizer!r}); use action_readout=token."
            )
        if self.vlm_path is None and self.vlm_config != "tiny":
            raise ValueError(
                f"`vlm_config`={self.vlm_config!r} is not a known configuration: use --policy.vlm_config=tiny, or "
                "give a local model folder / Hub id with --policy.vlm_path=..."
            )
        if PROMPT_PLACEHOLDER not in self.prompt_template:
            raise ValueError(
                f"`prompt_template` must contain {PROMPT_PLACEHOLDER!r}. Got {self.prompt_template!r}."
            )
        if self.temperature < 0:
            raise ValueError(f"`temperature` must be >= 0 (0 = greedy). Got {self.temperature}.")
        if self.lora_rank < 0:
            raise ValueError(f"`lora_rank` must be >= 0 (0 = full fine-tuning). Got {self.lora_rank}.")
        if self.max_state_dim < 1:
            raise ValueError(f"`max_state_dim` must be >= 1. Got {self.max_state_dim}.")
        if self.label_sigma < 0 or self.l1_weight < 0:
            raise ValueError(
                f"`label_sigma` and `l1_weight` must be >= 0 (0 = off). Got {self.label_sigma}, {self.l1_weight}."
            )
        if self.state_noise_std < 0:
            raise ValueError(f"`state_noise_std` must be >= 0 (0 = off). Got {self.state_noise_std}.")
        if self.state_bins < 2:
            raise ValueError(f"`state_bins` must be >= 2. Got {self.state_bins}.")
        if self.max_action_tokens is not None and self.max_action_tokens < 1:
            raise ValueError(f"`max_action_tokens` must be >= 1 or None. Got {self.max_action_tokens}.")
        if self.tiny_image_size % self.tiny_patch_size:
            raise ValueError(
                f"`tiny_image_size`={self.tiny_image_size} must be a multiple of "
                f"`tiny_patch_size`={self.tiny_patch_size}."
            )
        if self.tiny_hidden_size % self.tiny_heads:
            raise ValueError(
                f"`tiny_heads`={self.tiny_heads} must divide tiny_hidden_size={self.tiny_hidden_size}."
            )
        lo, hi = self.default_action_bounds
        if not lo < hi:
            raise ValueError(f"`default_action_bounds` must be (low, high) with low < high. Got {(lo, hi)}.")

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            betas=self.optimizer_betas,
            eps=self.optimizer_eps,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> CosineAnnealingWithWarmupSchedulerConfig:
        return CosineAnnealingWithWarmupSchedulerConfig(num_warmup_steps=self.scheduler_warmup_steps)

    def validate_features(self) -> None:
        """Check the input/output features; called by `TokVLAPolicy.__init__`."""
        states = self.state_keys()
        if not self.image_features and not (states and self.state_mode != "none"):
            raise ValueError(
                "tok_vla needs a camera image (`observation.image(s)`) or a state feature (`observation.state`, "
                f"`observation.environment_state`) read with state_mode != none; got {list(self.input_features)} "
                f"and state_mode={self.state_mode!r}."
            )
        if self.freeze_vision_tower and not self.image_features:
            raise ValueError(
                "`freeze_vision_tower=True` but the config reads no camera, so no vision tower is built: drop "
                "--policy.freeze_vision_tower (or add an `observation.image(s)` input)."
            )
        if self.state_mode in ("vector", "dim"):
            for key in states:
                width = self.input_features[key].shape[0]
                if width > self.max_state_dim:
                    raise ValueError(
                        f"`{key}` has {width} dims but max_state_dim={self.max_state_dim}: set "
                        f"--policy.max_state_dim={width} (or more)."
                    )
        if self.action_feature is None:
            raise ValueError(f"tok_vla needs an `action` output feature. Got {list(self.output_features)}.")

    def state_keys(self) -> list[str]:
        """The state features the model reads, in order: `observation.state`, then `observation.environment_state`."""
        from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE

        return [k for k in (OBS_STATE, OBS_ENV_STATE) if k in (self.input_features or {})]

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None
