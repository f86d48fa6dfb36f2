"""Receding-horizon diffusion policy: obs (B, To, D) -> action chunk (B, H, A), executed Ta at a time.

Axis letters: B batch, To observation steps, H prediction horizon, Ta executed steps, A action dim,
d inference delay (committed actions), N cameras, C/Hi/Wi image channels/height/width.

Pieces, top to bottom:
  - pure helpers with known answers: `ema_decay`, `ensemble_weights`, `inpaint_weights`, `seam_jump`;
  - `TemporalEnsembler` (exp(-m * age) weighted mean of overlapping chunks);
  - networks: `ObservationEncoder` (state / env-state MLPs, optional image encoder), `ConditionalUnet1d`
    (1D temporal conv U-Net with FiLM on [step embedding, obs embedding]), `TransformerDenoiser`;
  - `RhDiffusionModel` (the network, encoder + denoiser: what LeRobot's `DiffusionModel` is to its policy);
  - `RhDiffusionPolicy` (LeRobot policy: loss, sampler with RePaint-style inpainting, EMA, history, RTC interface).
"""

import copy
import math
from collections import deque

import einops
import torch
import torch.nn.functional as F
from diffusers.schedulers.scheduling_ddim import DDIMScheduler
from diffusers.schedulers.scheduling_ddpm import DDPMScheduler
from diffusers.schedulers.scheduling_dpmsolver_multistep import DPMSolverMultistepScheduler
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE
from torch import Tensor, nn

from .configuration_rh_diffusion import RhDiffusionConfig

# ----------------------------------------------------------------------------------------------------------
# Pure helpers
# ----------------------------------------------------------------------------------------------------------


def ema_decay(
    step: int, power: float, inv_gamma: float = 1.0, min_decay: float = 0.0, max_decay: float = 0.9999
):
    """EMA decay of the power schedule: clamp(1 - (1 + step / inv_gamma) ** -power, min_decay, max_decay).

    `step` counts EMA updates already made (0 for the first), so the first update copies the weights.
    """
    value = 1.0 - (1.0 + step / inv_gamma) ** -power
    return max(min_decay, min(max_decay, value))


def ensemble_weights(num_chunks: int, coeff: float) -> Tensor:
    """Normalized temporal-ensembling weights w_i = exp(-coeff * i) / sum_j exp(-coeff * j), i = age 0..n-1.

    Returns: (num_chunks,) float32, index 0 = the newest chunk.
    """
    w = torch.exp(-coeff * torch.arange(num_chunks, dtype=torch.float32))
    return w / w.sum()


def inpaint_weights(horizon: int, committed: int, overlap: int, weight: float, decay: float) -> Tensor:
    """Per-step weight of the previous plan in a new chunk.

    w_j = 1 for j < committed (actions that run anyway), weight * exp(-(j - committed) / decay) for
    committed <= j < overlap (the previous plan's free tail), 0 for j >= overlap (nothing known).

    Returns: (horizon,) float32.
    """
    j = torch.arange(horizon, dtype=torch.float32)
    w = weight * torch.exp(-(j - committed) / decay)
    w = torch.where(j < committed, torch.ones_like(w), w)
    return torch.where(j < overlap, w, torch.zeros_like(w))


def seam_jump(actions: Tensor, boundaries: list[int]) -> float:
    """Mean L2 action jump at chunk boundaries: mean_b ||a[b] - a[b - 1]||.

    Args:
        actions: (T, A) or (B, T, A) executed actions.
        boundaries: steps b at which a new chunk's first action was executed (1 <= b < T).
    """
    if actions.ndim == 2:
        actions = actions[None]
    if not boundaries:
        raise ValueError("seam_jump needs at least one chunk boundary; run for more than one chunk.")
    b = torch.as_tensor(boundaries)
    return (actions[:, b] - actions[:, b - 1]).norm(dim=-1).mean().item()


class TemporalEnsembler:
    """Combines the overlapping predictions for the current step with weights exp(-m * age).

    `push(chunk)` with chunk (B, H, A) planned at the current step returns the (B, A) action for this step:
    sum_i w_i chunk_i[:, i] / sum_i w_i over the chunks of ages i = 0..min(n, H) - 1 (chunk_i planned i steps
    ago, so its index i is the current step).
    """

    def __init__(self, horizon: int, coeff: float):
        self.coeff = coeff
        self.chunks: deque[Tensor] = deque(maxlen=horizon)

    def reset(self) -> None:
        self.chunks.clear()

    def push(self, chunk: Tensor) -> Tensor:
        self.chunks.appendleft(chunk)
        w = ensemble_weights(len(self.chunks), self.coeff).to(chunk)  # (n,)
        stacked = torch.stack([c[:, age] for age, c in enumerate(self.chunks)], dim=0)  # (n, B, A)
        return torch.einsum("n,nba->ba", w, stacked)  # (B, A)


# ----------------------------------------------------------------------------------------------------------
# Networks
# ----------------------------------------------------------------------------------------------------------


class SinusoidalStepEmbedding(nn.Module):
    """Diffusion step t (B,) -> (B, dim): sinusoidal features followed by a small MLP."""

    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim
        self.mlp = nn.Sequential(nn.Linear(dim, 2 * dim), nn.Mish(), nn.Linear(2 * dim, dim))
        half = dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / max(half - 1, 1))
        self.register_buffer("freqs", freqs, persistent=False)

    def forward(self, t: Tensor) -> Tensor:
        x = t.float()[:, None] * self.freqs[None]  # (B, dim/2)
        x = torch.cat([x.sin(), x.cos()], dim=-1)
        if x.shape[-1] < self.dim:
            x = F.pad(x, (0, self.dim - x.shape[-1]))
        return self.mlp(x)


def _mlp(in_dim: int, dim: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, dim), nn.Mish(), nn.Linear(dim, dim))


class SmallConvImageEncoder(nn.Module):
    """Image (B, C, Hi, Wi) -> (B, out_dim): 3x3 convs with GroupNorm, then a pool and a Linear.

    ``pool="spatial_softmax"`` (default): stride 2 in all but the last conv (64 px -> an 8 x 8 map), then LeRobot's
    :class:`SpatialSoftmax` gives the expected (x, y) of ``num_keypoints`` learned keypoints, so the position of a
    small object (FetchReach's 2-pixel target) reaches the policy. ``pool="avg"``: stride 2 in every conv and a
    global average pool (position is averaged away).
    """

    def __init__(
        self,
        in_channels: int,
        out_dim: int,
        image_hw: tuple[int, int] = (64, 64),
        widths: tuple[int, ...] = (16, 32, 64, 64),
        pool: str = "spatial_softmax",
        num_keypoints: int = 32,
    ):
        super().__init__()
        layers, c = [], in_channels
        for i, w in enumerate(widths):
            stride = 1 if pool == "spatial_softmax" and i == len(widths) - 1 else 2
            layers += [nn.Conv2d(c, w, 3, stride=stride, padding=1), nn.GroupNorm(min(8, w), w), nn.ReLU()]
            c = w
        self.convs = nn.Sequential(*layers)
        if pool == "spatial_softmax":
            from lerobot.policies.diffusion.modeling_diffusion import SpatialSoftmax

            with torch.no_grad():
                fmap = self.convs(torch.zeros(1, in_channels, *image_hw)).shape[1:]  # (C, h, w)
            self.pool = nn.Sequential(SpatialSoftmax(fmap, num_kp=num_keypoints), nn.Flatten())  # (B, K * 2)
            self.proj = nn.Linear(num_keypoints * 2, out_dim)
        else:
            self.pool = nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Flatten())  # (B, C)
            self.proj = nn.Linear(c, out_dim)

    def forward(self, x: Tensor) -> Tensor:
        return self.proj(self.pool(self.convs(x)))


class ResNet18ImageEncoder(nn.Module):
    """Image (B, 3, Hi, Wi) -> (B, out_dim) with torchvision ResNet-18 weights loaded from a local file."""

    def __init__(self, weights_path: str, out_dim: int):
        super().__init__()
        import torchvision  # lazy: only this encoder needs it

        net = torchvision.models.resnet18(weights=None)
        if str(weights_path).endswith(".safetensors"):
            from safetensors.torch import load_file

            state = load_file(weights_path)
        else:  # torchvision ships .pth state dicts: tensors only, never arbitrary objects
            state = torch.load(weights_path, map_location="cpu", weights_only=True)
        net.load_state_dict(state)
        net.fc = nn.Identity()
        self.backbone = net
        self.proj = nn.Linear(512, out_dim)

    def forward(self, x: Tensor) -> Tensor:
        return self.proj(self.backbone(x))


class ObservationEncoder(nn.Module):
    """Observation history -> global conditioning vector.

    Input dict: `observation.state` (B, To, Ds), `observation.environment_state` (B, To, De),
    `observation.images` (B, To, N, C, Hi, Wi), each optional per the config.
    Output: (B, To * F) with F the concatenated per-step feature width (`self.out_dim`).
    """

    def __init__(self, config: RhDiffusionConfig):
        super().__init__()
        self.config = config
        per_step = 0
        self.state_mlp = self.env_mlp = self.image_encoder = None
        if config.robot_state_feature is not None:
            self.state_mlp = _mlp(config.robot_state_feature.shape[0], config.state_encoder_dim)
            per_step += config.state_encoder_dim
        if config.env_state_feature is not None:
            self.env_mlp = _mlp(config.env_state_feature.shape[0], config.state_encoder_dim)
            per_step += config.state_encoder_dim
        if config.image_features:
            channels = next(iter(config.image_features.values())).shape[0]
            if config.image_encoder == "resnet18":
                self.image_encoder = ResNet18ImageEncoder(
                    config.image_encoder_weights_path, config.image_feature_dim
                )
            else:
                shape = next(iter(config.image_features.values())).shape  # (C, Hi, Wi)
                self.image_encoder = SmallConvImageEncoder(
                    channels, config.image_feature_dim, image_hw=tuple(shape[1:]), pool=config.image_pool,
                    num_keypoints=config.spatial_softmax_num_keypoints,
                )  # fmt: skip
            per_step += len(config.image_features) * config.image_feature_dim
        self.out_dim = config.n_obs_steps * per_step

    def forward(self, obs: dict[str, Tensor]) -> Tensor:
        feats = []
        if self.state_mlp is not None:
            feats.append(self.state_mlp(obs[OBS_STATE]))  # (B, To, Fs)
        if self.env_mlp is not None:
            feats.append(self.env_mlp(obs[OBS_ENV_STATE]))  # (B, To, Fs)
        if self.image_encoder is not None:
            img = obs[OBS_IMAGES]  # (B, To, N, C, Hi, Wi)
            b, to, n = img.shape[:3]
            f = self.image_encoder(einops.rearrange(img, "b t n c h w -> (b t n) c h w"))
            feats.append(einops.rearrange(f, "(b t n) f -> b t (n f)", b=b, t=to, n=n))
        return einops.rearrange(torch.cat(feats, dim=-1), "b t f -> b (t f)")  # (B, To * F)


class Conv1dBlock(nn.Sequential):
    """(B, Cin, H) -> (B, Cout, H): conv, GroupNorm, Mish."""

    def __init__(self, c_in: int, c_out: int, kernel_size: int, n_groups: int):
        super().__init__(
            nn.Conv1d(c_in, c_out, kernel_size, padding=kernel_size // 2),
            nn.GroupNorm(n_groups, c_out),
            nn.Mish(),
        )


class FiLMResBlock1d(nn.Module):
    """(B, Cin, H), FiLM params (B, 2 Cout | Cout) -> (B, Cout, H): conv block, FiLM, conv block, residual."""

    def __init__(self, c_in: int, c_out: int, kernel_size: int, n_groups: int, film_scale: bool):
        super().__init__()
        self.block1 = Conv1dBlock(c_in, c_out, kernel_size, n_groups)
        self.block2 = Conv1dBlock(c_out, c_out, kernel_size, n_groups)
        self.film_scale = film_scale
        self.film_dim = 2 * c_out if film_scale else c_out
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: Tensor, film: Tensor) -> Tensor:
        h = self.block1(x)
        film = film[:, :, None]  # (B, 2 Cout | Cout, 1)
        if self.film_scale:
            scale, bias = film.chunk(2, dim=1)
            h = torch.addcmul(bias, h, 1 + scale)
        else:
            h = h + film
        return self.block2(h) + self.skip(x)


class ConditionalUnet1d(nn.Module):
    """1D temporal conv U-Net denoiser: x (B, H, A), t (B,), cond (B, Dc) -> (B, H, A).

    One FiLM residual block per level (stride-2 conv down, nearest-neighbour up, skip connections), a
    final conv block and a 1x1 projection. FiLM scales/biases of all blocks come from one linear layer on
    [step embedding, observation embedding]; `film_params` computes them, so a sampler can compute them for
    all denoising steps at once (they do not depend on x).
    """

    def __init__(self, config: RhDiffusionConfig, action_dim: int, obs_dim: int):
        super().__init__()
        dims, k, g, scale = (
            config.down_dims,
            config.kernel_size,
            config.n_groups,
            config.use_film_scale_modulation,
        )
        self.step_emb = SinusoidalStepEmbedding(config.diffusion_step_embed_dim)
        self.downs = nn.ModuleList()
        self.down_samples = nn.ModuleList()
        c_in = action_dim
        for i, d in enumerate(dims):
            self.downs.append(FiLMResBlock1d(c_in, d, k, g, scale))
            last = i == len(dims) - 1
            self.down_samples.append(nn.Identity() if last else nn.Conv1d(d, d, 3, stride=2, padding=1))
            c_in = d
        self.ups = nn.ModuleList(
            FiLMResBlock1d(dims[i + 1] + dims[i], dims[i], k, g, scale)
            for i in reversed(range(len(dims) - 1))
        )
        self.final = nn.Sequential(Conv1dBlock(dims[0], dims[0], k, g), nn.Conv1d(dims[0], action_dim, 1))
        self.film_sizes = [b.film_dim for b in (*self.downs, *self.ups)]
        self.film = nn.Sequential(
            nn.Mish(), nn.Linear(config.diffusion_step_embed_dim + obs_dim, sum(self.film_sizes))
        )

    def film_params(self, t: Tensor, obs_cond: Tensor) -> Tensor:
        """t (B,), obs_cond (B, Dc) -> (B, F) concatenated FiLM parameters of every block."""
        return self.film(torch.cat([self.step_emb(t), obs_cond], dim=-1))

    def denoise(self, x: Tensor, film: Tensor) -> Tensor:
        """x (B, H, A), film (B, F) from `film_params` -> (B, H, A)."""
        films = iter(film.split(self.film_sizes, dim=-1))
        h = einops.rearrange(x, "b h a -> b a h")
        skips = []
        for res, down in zip(self.downs, self.down_samples, strict=True):
            h = res(h, next(films))
            skips.append(h)
            h = down(h)
        skips.pop()  # the deepest level's output is already h
        for res in self.ups:
            h = res(torch.cat([h.repeat_interleave(2, dim=-1), skips.pop()], dim=1), next(films))
        return einops.rearrange(self.final(h), "b a h -> b h a")  # (B, H, A)

    def forward(self, x: Tensor, t: Tensor, obs_cond: Tensor) -> Tensor:
        return self.denoise(x, self.film_params(t, obs_cond))


class TransformerDenoiser(nn.Module):
    """Small pre-norm transformer denoiser: x (B, H, A), t (B,), cond (B, Dc) -> (B, H, A).

    Tokens: [obs token, step token, H action tokens] with learned positions; full self-attention.
    """

    def __init__(self, config: RhDiffusionConfig, action_dim: int, obs_dim: int):
        super().__init__()
        d = config.transformer_dim
        self.step_emb = SinusoidalStepEmbedding(config.diffusion_step_embed_dim)
        self.step_proj = nn.Linear(config.diffusion_step_embed_dim, d)
        self.obs_proj = nn.Linear(obs_dim, d)
        self.action_in = nn.Linear(action_dim, d)
        self.pos = nn.Parameter(torch.zeros(1, config.horizon + 2, d))
        nn.init.normal_(self.pos, std=0.02)
        layer = nn.TransformerEncoderLayer(
            d,
            config.transformer_heads,
            4 * d,
            dropout=0.0,
            activation="gelu",
            batch_first=True,
            norm_first=True,
        )
        self.encoder = nn.TransformerEncoder(layer, config.transformer_layers, enable_nested_tensor=False)
        self.out = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, action_dim))

    def forward(self, x: Tensor, t: Tensor, obs_cond: Tensor) -> Tensor:
        tokens = torch.cat(
            [self.obs_proj(obs_cond)[:, None], self.step_proj(self.step_emb(t))[:, None], self.action_in(x)],
            dim=1,
        )  # (B, H + 2, D)
        h = self.encoder(tokens + self.pos)
        return self.out(h[:, 2:])  # (B, H, A)


class RhDiffusionModel(nn.Module):
    """Observation encoder + denoiser. The EMA copy in `RhDiffusionPolicy` is another instance of this."""

    def __init__(self, config: RhDiffusionConfig):
        super().__init__()
        self.encoder = ObservationEncoder(config)
        action_dim = config.action_feature.shape[0]
        net = ConditionalUnet1d if config.denoiser == "unet" else TransformerDenoiser
        self.denoiser = net(config, action_dim, self.encoder.out_dim)


# ----------------------------------------------------------------------------------------------------------
# Policy
# ----------------------------------------------------------------------------------------------------------


class RhDiffusionPolicy(PreTrainedPolicy):
    """Receding-horizon diffusion policy.

    Data contract: training batch `observation.*` (B, To, ...) and `action` (B, H, A) (+ `action_is_pad` (B, H));
    `predict_action_chunk` -> (B, H, A) starting at the current step; `select_action` -> (B, A).
    All tensors are normalized (LeRobot's processors do it, see `processor_rh_diffusion.py`).
    """

    config_class = RhDiffusionConfig
    name = "rh_diffusion"

    def __init__(self, config: RhDiffusionConfig, **kwargs):
        """`kwargs` (`dataset_stats`, `dataset_meta` from `make_policy`) are unused: normalization is in the processors."""
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.model = RhDiffusionModel(config)
        self.ema_model = None
        if config.use_ema:
            self.ema_model = copy.deepcopy(self.model)
            self.ema_model.requires_grad_(False)
        # Number of EMA updates made so far; saved with the weights.
        self.register_buffer("ema_step", torch.zeros((), dtype=torch.long))
        common = {
            "num_train_timesteps": config.num_train_timesteps,
            "beta_schedule": config.beta_schedule,
            "prediction_type": config.prediction_type,
        }
        clip = {"clip_sample": config.clip_sample, "clip_sample_range": config.clip_sample_range}
        self.train_scheduler = DDPMScheduler(**common, **clip)
        if config.sampler == "ddim":
            self.sample_scheduler = DDIMScheduler(
                **common, **clip, timestep_spacing="trailing", set_alpha_to_one=True
            )
        elif config.sampler == "dpmsolver++":
            self.sample_scheduler = DPMSolverMultistepScheduler(
                **common, algorithm_type="dpmsolver++", solver_order=2, timestep_spacing="trailing"
            )
        else:
            self.sample_scheduler = DDPMScheduler(**common, **clip, timestep_spacing="trailing")
        self.reset()

    # -- LeRobot hooks ---------------------------------------------------------------------------------------

    def get_optim_params(self):
        return self.model.parameters()

    @torch.no_grad()
    def update(self) -> None:
        """EMA step; `lerobot-train` calls this after every optimizer step."""
        if self.ema_model is None:
            return
        c = self.config
        decay = ema_decay(int(self.ema_step), c.ema_power, c.ema_inv_gamma, c.ema_min_decay, c.ema_max_decay)
        for p_ema, p in zip(self.ema_model.parameters(), self.model.parameters(), strict=True):
            p_ema.lerp_(p.detach(), 1.0 - decay)
        for b_ema, b in zip(self.ema_model.buffers(), self.model.buffers(), strict=True):
            b_ema.copy_(b)
        self.ema_step += 1

    @property
    def inference_model(self) -> RhDiffusionModel:
        """The EMA weights once `update()` has run at least once, else the online weights.

        Custom training loops must call `policy.update()` after each optimizer step (lerobot-train does) for
        the EMA to follow training; before the first update the online weights are used.
        """
        if self.ema_model is not None and int(self.ema_step) > 0:
            return self.ema_model
        return self.model

    def supports_rtc(self) -> bool:
        return True

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: clear the observation history and plans, reseed the sampling generator.

        The same seed gives the same rollout. LeRobot's `set_seed(seed)` before the episode (lerobot-eval,
        `lerobot compare`, DAgger's evaluation) fixes it when no seed is configured.

        Args:
            seed: seed of the sampling generator; defaults to `config.inference_seed`; when both are None, one
                draw from torch's global RNG (the only use of global state: it reads LeRobot's seed).
        """
        seed = self.config.inference_seed if seed is None else seed
        if seed is None:
            seed = int(torch.randint(2**62, ()))  # from torch's global RNG, i.e. LeRobot's set_seed
        self._generator = torch.Generator().manual_seed(seed)
        self._history: dict[str, deque[Tensor]] = {}
        self._chunk: Tensor | None = None  # (B, H, A) current plan
        self._pos = 0  # index in _chunk of the next action to run
        self._end = 0  # index in _chunk where this plan's executed actions end
        self._ensembler = TemporalEnsembler(self.config.horizon, self.config.temporal_ensemble_coeff)

    def planned_actions(self) -> Tensor | None:
        """The current plan's actions from the next step on, (B, H - executed, A), or None (no plan yet).

        The unexecuted remainder of the chunk `select_action` is following, in the space of its outputs
        (normalized): with receding horizon / inpainting the last sampled chunk after the actions already returned
        (those past the Ta window included: the next re-plan replaces them), with temporal ensembling the tail of
        this step's chunk. Read by the Rerun rollout overlay (`lerobot_embodied.viz.planned_chunk`).
        """
        if self._chunk is None or self._pos >= self._chunk.shape[1]:
            return None
        return self._chunk[:, self._pos :]  # (B, H - pos, A)

    # -- Training --------------------------------------------------------------------------------------------

    def forward(
        self, batch: dict[str, Tensor], reduction: str = "mean", generator: torch.Generator | None = None
    ) -> tuple[Tensor, dict]:
        """Denoising loss. batch: `observation.*` (B, To, ...), `action` (B, H, A) -> loss () or (B,)."""
        obs = self._stack_observations(batch, with_time=True)
        actions = batch[ACTION]  # (B, H, A)
        B, H, _ = actions.shape  # noqa: N806 (axis letters)
        if self.config.horizon != H:
            raise ValueError(
                f"`action` must be (B, horizon={self.config.horizon}, A); got {tuple(actions.shape)}. Build the "
                "dataset with delta_timestamps from this config (lerobot-train does this)."
            )
        cond = self.model.encoder(obs)  # (B, Dc)
        noise = torch.randn(actions.shape, generator=generator, device="cpu" if generator else actions.device)
        noise = noise.to(actions)
        t = torch.randint(0, self.config.num_train_timesteps, (B,), generator=generator, device=noise.device)
        t = t.to(actions.device)
        noisy = self.train_scheduler.add_noise(actions, noise, t)  # (B, H, A)
        pred = self.model.denoiser(noisy, t, cond)  # (B, H, A)
        target = noise if self.config.prediction_type == "epsilon" else actions
        loss = F.mse_loss(pred, target, reduction="none")  # (B, H, A)
        if self.config.do_mask_loss_for_padding and "action_is_pad" in batch:
            loss = loss * (~batch["action_is_pad"])[..., None]
        per_sample = loss.mean(dim=(1, 2))  # (B,)
        if reduction == "none":
            return per_sample, {"loss": per_sample.mean().item()}
        out = per_sample.mean()
        return out, {"loss": out.item()}

    # -- Sampling --------------------------------------------------------------------------------------------

    @torch.inference_mode()
    def sample(
        self,
        obs: dict[str, Tensor],
        generator: torch.Generator | None = None,
        noise: Tensor | None = None,
        known: Tensor | None = None,
        weights: Tensor | None = None,
    ) -> Tensor:
        """Sample one chunk per batch element with the inference sampler and `inference_model`.

        Args:
            obs: stacked observations (B, To, ...) as for `forward`.
            generator: CPU torch.Generator for the initial and inpainting noise (and DDPM noise).
            noise: optional initial noise (B, H, A) instead of drawing it.
            known: (B, H, A) previous plan aligned with the new chunk (RePaint-style inpainting), or None.
            weights: (H,) blend weight of `known` per step (1 = replaced exactly); required with `known`.
        Returns: (B, H, A).
        """
        net = self.inference_model
        cond = net.encoder(obs)  # (B, Dc)
        B = cond.shape[0]  # noqa: N806
        H, A = self.config.horizon, self.config.action_feature.shape[0]  # noqa: N806
        device, dtype = cond.device, cond.dtype
        if noise is None:
            noise = torch.randn((B, H, A), generator=generator)
        x = noise.to(device=device, dtype=dtype)  # (B, H, A)
        sched = self.sample_scheduler
        sched.set_timesteps(self.config.num_inference_steps)
        timesteps = [int(t) for t in sched.timesteps]
        acp = sched.alphas_cumprod
        den = net.denoiser
        films = None
        if isinstance(den, ConditionalUnet1d):  # FiLM does not depend on x: one call for all steps
            t_all = torch.tensor(timesteps, device=device).repeat_interleave(B)  # (S * B,)
            films = den.film_params(t_all, cond.repeat(len(timesteps), 1)).view(len(timesteps), B, -1)
        if known is not None:
            known = known.to(device=device, dtype=dtype)
            w = weights.to(device=device, dtype=dtype)[None, :, None]  # (1, H, 1)
        for k, t in enumerate(timesteps):
            if known is not None:  # RePaint-style replacement at the current noise level
                a_t = float(acp[t])
                eps = torch.randn((B, H, A), generator=generator).to(x)
                x = torch.lerp(x, a_t**0.5 * known + (1 - a_t) ** 0.5 * eps, w)
            if films is not None:
                out = den.denoise(x, films[k])  # (B, H, A)
            else:
                out = den(x, torch.full((B,), t, dtype=torch.long, device=device), cond)  # (B, H, A)
            if self.config.sampler == "ddim":
                x = self._ddim_step(out, t, x)
            else:
                x = sched.step(out, t, x, generator=generator).prev_sample
        if self.config.clip_sample:
            r = self.config.clip_sample_range
            x = x.clamp(-r, r)
        if known is not None:
            x = torch.where(
                w == 1, known, torch.lerp(x, known, w)
            )  # w == 1 keeps the committed prefix exactly
        return x

    def _ddim_step(self, out: Tensor, t: int, x: Tensor) -> Tensor:
        """Deterministic DDIM update (eta = 0), the same arithmetic as `DDIMScheduler.step` without its overhead.

        Uses the sample scheduler's alphas and step spacing; tests check it against `DDIMScheduler.step`.
        """
        sched = self.sample_scheduler
        prev_t = t - sched.config.num_train_timesteps // sched.num_inference_steps
        a_t = sched.alphas_cumprod[t].item()
        a_prev = sched.alphas_cumprod[prev_t].item() if prev_t >= 0 else float(sched.final_alpha_cumprod)
        if self.config.prediction_type == "epsilon":
            eps = out
            x0 = (x - (1 - a_t) ** 0.5 * eps) / a_t**0.5
        else:
            x0 = out
            eps = (x - a_t**0.5 * x0) / (1 - a_t) ** 0.5
        if self.config.clip_sample:
            x0 = x0.clamp(-self.config.clip_sample_range, self.config.clip_sample_range)
        return a_prev**0.5 * x0 + (1 - a_prev) ** 0.5 * eps

    def _stack_observations(self, batch: dict[str, Tensor], with_time: bool) -> dict[str, Tensor]:
        """Model inputs from a batch: state/env (B, To, D), images stacked over cameras (B, To, N, C, Hi, Wi).

        With `with_time=False` the batch holds one step (B, D) / (B, C, Hi, Wi) and no time axis is expected.
        """
        out = {}
        for key in (OBS_STATE, OBS_ENV_STATE):
            feat = self.config.robot_state_feature if key == OBS_STATE else self.config.env_state_feature
            if feat is not None:
                out[key] = batch[key]
        if self.config.image_features:
            out[OBS_IMAGES] = torch.stack([batch[k] for k in self.config.image_features], dim=-4)
        if with_time:
            for key, v in out.items():
                if v.shape[1] != self.config.n_obs_steps:
                    raise ValueError(
                        f"`{key}` must have n_obs_steps={self.config.n_obs_steps} steps on axis 1; got shape "
                        f"{tuple(v.shape)}. Pass (B, To, ...) histories or a single (B, ...) observation."
                    )
        return out

    def _has_time_axis(self, batch: dict[str, Tensor]) -> bool:
        if self.config.robot_state_feature is not None:
            return batch[OBS_STATE].ndim == 3
        if self.config.env_state_feature is not None:
            return batch[OBS_ENV_STATE].ndim == 3
        return batch[next(iter(self.config.image_features))].ndim == 5

    def _push_observation(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """Append one observation (B, ...) to the history and return it stacked (B, To, ...).

        At reset the history is empty and the first observation fills all To slots (episode-start padding
        as in LeRobotDataset).
        """
        single = self._stack_observations(batch, with_time=False)
        for key, v in single.items():
            q = self._history.setdefault(key, deque(maxlen=self.config.n_obs_steps))
            if not q:
                q.extend([v] * self.config.n_obs_steps)
            else:
                q.append(v)
        return {k: torch.stack(list(q), dim=1) for k, q in self._history.items()}

    def _observations_for_inference(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        if self._has_time_axis(batch):
            return self._stack_observations(batch, with_time=True)
        return self._push_observation(batch)

    @torch.inference_mode()  # sampling never needs autograd; cheaper per op than no_grad
    def predict_action_chunk(
        self,
        batch: dict[str, Tensor],
        generator: torch.Generator | None = None,
        noise: Tensor | None = None,
        inference_delay: int | None = None,
        prev_chunk_left_over: Tensor | None = None,
        prev_chunk_length: int | None = None,
        **kwargs,
    ) -> Tensor:
        """Sample a chunk (B, H, A) starting at the current step.

        Args:
            batch: observations, either histories (B, To, ...) (used as is) or one step (B, ...) (appended to the
                policy's observation history, warmed up at reset by repetition).
            generator: sampling generator; defaults to the one seeded at `reset()`.
            noise: optional initial noise (B, H, A).
            inference_delay: d, RTC interface: the first d actions of `prev_chunk_left_over` run while this
                chunk is computed and are kept exactly.
            prev_chunk_left_over: (T, A) or (B, T, A) unexecuted actions of the previous chunk, aligned with
                the new chunk's start (normalized). The rest of it beyond d is inpainted with the config's soft
                decaying weight.
            prev_chunk_length: how many leading rows of `prev_chunk_left_over` are real actions (the rest is
                padding). Pass it whenever it is known: every row up to it is guided, an all-zero "hold still"
                tail included. Without it (LeRobot 0.6.1's RTC rollout passes only the tensor, zero-padded to its
                execution horizon) trailing all-zero rows are taken as that padding and ignored, as before.
        """
        obs = self._observations_for_inference(batch)
        known = weights = None
        if prev_chunk_left_over is not None and prev_chunk_left_over.numel() > 0:
            known, weights = self._rtc_known(
                prev_chunk_left_over, int(inference_delay or 0), length=prev_chunk_length
            )
        return self.sample(obs, generator or self._generator, noise, known, weights)  # (B, H, A)

    def _rtc_known(self, prev: Tensor, delay: int, length: int | None = None) -> tuple[Tensor, Tensor]:
        """Known prefix (B, H, A) and inpainting weights (H,) from an RTC leftover (T, A) or (B, T, A).

        ``length``: real rows of ``prev`` (explicit); ``None``: up to its last row that is not all zero.
        """
        H = self.config.horizon  # noqa: N806
        if prev.ndim == 2:
            prev = prev[None]  # (1, T, A)
        if length is None:  # LeRobot's call: zero padding to the execution horizon, no length given
            nonzero = prev.abs().sum(dim=(0, 2)) > 0  # (T,)
            length = int(nonzero.nonzero().max()) + 1 if nonzero.any() else 0
        elif not 0 <= int(length) <= prev.shape[1]:
            raise ValueError(
                f"`prev_chunk_length` must be in [0, {prev.shape[1]}] (the rows of prev_chunk_left_over). "
                f"Got {length}."
            )
        length = min(int(length), H)
        known = torch.zeros(prev.shape[0], H, prev.shape[2], dtype=prev.dtype, device=prev.device)
        known[:, :length] = prev[:, :length]
        c = self.config
        return known, inpaint_weights(H, min(delay, length), length, c.inpaint_weight, c.inpaint_decay)

    @torch.inference_mode()  # sampling never needs autograd; cheaper per op than no_grad
    def select_action(
        self, batch: dict[str, Tensor], generator: torch.Generator | None = None, **kwargs
    ) -> Tensor:
        """One action (B, A) for the current step, following `config.execution_mode`.

        batch: one observation step (B, ...) (normalized). Plans every Ta steps (receding horizon / inpainting;
        with inference_delay d the plan starts d steps early and keeps those d actions) or every step
        (temporal ensemble).
        """
        batch = {k: v for k, v in batch.items() if k != ACTION}
        obs = self._push_observation(batch)
        g = generator or self._generator
        c = self.config
        if c.execution_mode == "temporal_ensemble":
            self._chunk, self._pos = self.sample(obs, g), 1  # (B, H, A), kept for planned_actions()
            return self._ensembler.push(self._chunk)  # (B, A)
        d, ta = c.inference_delay, c.n_action_steps
        if self._chunk is None:
            self._chunk, self._pos, self._end = self.sample(obs, g), 0, ta
        elif self._end - self._pos == d:
            left = self._chunk[:, self._pos :]  # (B, H - pos, A): unexecuted tail, first d committed
            overlap = left.shape[1] if c.execution_mode == "inpainting" else d
            known = F.pad(left, (0, 0, 0, c.horizon - left.shape[1]))  # (B, H, A)
            w = inpaint_weights(c.horizon, d, overlap, c.inpaint_weight, c.inpaint_decay)
            use_known = overlap > 0
            self._chunk = self.sample(
                obs, g, known=known if use_known else None, weights=w if use_known else None
            )
            self._pos, self._end = 0, d + ta
        action = self._chunk[:, self._pos]  # (B, A)
        self._pos += 1
        return action
