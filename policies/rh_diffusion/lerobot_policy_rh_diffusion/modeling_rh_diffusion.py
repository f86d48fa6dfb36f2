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
from lerobot_embodied_cameras import check_cameras, random_shift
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
    small object (FetchReach's 2-pixel target) reaches the policy. ``pool="flatten"``: the same 8 x 8 map flattened
    into the Linear (as the mlp's encoder: each position has its own weights). ``pool="avg"``: stride 2 in every
    conv and a global average pool (position is averaged away).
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
            stride = 1 if pool in ("spatial_softmax", "flatten") and i == len(widths) - 1 else 2
            layers += [nn.Conv2d(c, w, 3, stride=stride, padding=1), nn.GroupNorm(min(8, w), w), nn.ReLU()]
            c = w
        self.convs = nn.Sequential(*layers)
        if pool == "spatial_softmax":
            from lerobot.policies.diffusion.modeling_diffusion import SpatialSoftmax

            with torch.no_grad():
                fmap = self.convs(torch.zeros(1, in_channels, *image_hw)).shape[1:]  # (C, h, w)
            self.pool = nn.Sequential(SpatialSoftmax(fmap, num_kp=num_keypoints), nn.Flatten())  # (B, K * 2)
            self.proj = nn.Linear(num_keypoints * 2, out_dim)
        elif pool == "flatten":
            with torch.no_grad():
                flat = self.convs(torch.zeros(1, in_channels, *image_hw)).numel()  # C * h * w
            self.pool = nn.Flatten()  # (B, C * h * w)
            self.proj = nn.Linear(flat, out_dim)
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


def _image_encoder(config: RhDiffusionConfig) -> nn.Module:
    """One camera's image encoder (B, C, Hi, Wi) -> (B, image_feature_dim), as the config describes it."""
    if config.image_encoder == "resnet18":
        return ResNet18ImageEncoder(config.image_encoder_weights_path, config.image_feature_dim)
    shape = next(iter(config.image_features.values())).shape  # (C, Hi, Wi)
    return SmallConvImageEncoder(shape[0], config.image_feature_dim, image_hw=tuple(shape[1:]),
                                 pool=config.image_pool, num_keypoints=config.spatial_softmax_num_keypoints)  # fmt: skip


class ObservationEncoder(nn.Module):
    """Observation history -> global conditioning vector.

    Input dict: `observation.state` (B, To, Ds), `observation.environment_state` (B, To, De),
    `observation.images` (B, To, N, C, Hi, Wi), each optional per the config.
    Output: (B, To * F) with F the concatenated per-step feature width (`self.out_dim`).
    One conv encoder is shared by the N cameras (`image_encoder`), or one per camera with
    `image_encoder_per_camera` (`image_encoders`, in `config.image_features` order); either way the per-camera
    features are concatenated, so which camera saw what is kept. In training mode the images are randomly shifted
    first (`image_random_shift`).
    """

    def __init__(self, config: RhDiffusionConfig):
        super().__init__()
        self.config = config
        per_step = 0
        self.state_mlp = self.env_mlp = self.image_encoder = self.image_encoders = None
        if config.robot_state_feature is not None:
            self.state_mlp = _mlp(config.robot_state_feature.shape[0], config.state_encoder_dim)
            per_step += config.state_encoder_dim
        if config.env_state_feature is not None:
            self.env_mlp = _mlp(config.env_state_feature.shape[0], config.state_encoder_dim)
            per_step += config.state_encoder_dim
        if config.image_features:
            if config.image_encoder_per_camera:
                self.image_encoders = nn.ModuleList(_image_encoder(config) for _ in config.image_features)
            else:
                self.image_encoder = _image_encoder(config)
            per_step += len(config.image_features) * config.image_feature_dim
        self.out_dim = config.n_obs_steps * per_step

    def forward(self, obs: dict[str, Tensor]) -> Tensor:
        feats = []
        if self.state_mlp is not None:
            feats.append(self.state_mlp(obs[OBS_STATE]))  # (B, To, Fs)
        if self.env_mlp is not None:
            feats.append(self.env_mlp(obs[OBS_ENV_STATE]))  # (B, To, Fs)
        if self.image_encoder is not None or self.image_encoders is not None:
            img = obs[OBS_IMAGES]  # (B, To, N, C, Hi, Wi)
            if self.training:
                img = random_shift(img, self.config.image_random_shift)
            b, to, n = img.shape[:3]
            if self.image_encoders is not None:  # one encoder per camera
                f = torch.cat(
                    [
                        enc(einops.rearrange(img[:, :, i], "b t c h w -> (b t) c h w"))
                        for i, enc in enumerate(self.image_encoders)
                    ],
                    dim=-1,
                )  # (B * To, N * F)
                feats.append(einops.rearrange(f, "(b t) f -> b t f", b=b, t=to))
            else:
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


#: Fewest rows of every matrix product of the fast sampler (smaller ones are zero-padded). On a CPU BLAS a product
#: with 1-3 rows takes other kernels (gemv-like) than one with more, so row i of a batch would round differently
#: from the same row at batch 1; from 4 rows on each row's result is the same whatever the batch
#: (tests/policies/rh_diffusion/test_rh_fast_sampling.py), which makes batched rollouts exactly the serial ones.
GEMM_MIN_ROWS = 4


def _pad_rows(x: Tensor, rows: int) -> Tensor:
    """x (M, ...) with zero rows appended up to ``rows`` (x itself when it has that many)."""
    return x if x.shape[0] >= rows else torch.cat([x, x.new_zeros(rows - x.shape[0], *x.shape[1:])])


def _randn(shape: tuple[int, ...], generator) -> Tensor:
    """Standard normal noise `shape` (B, ...) from `generator`, or row b from `generator[b]` (a list: one per row)."""
    if isinstance(generator, (list, tuple)):
        if len(generator) != shape[0]:
            raise ValueError(
                f"one sampling generator per batch row: got {len(generator)} for a batch of {shape[0]}; call "
                "reset(seed=[...]) with one seed per row (or reset() for one generator)."
            )
        return torch.cat([torch.randn((1, *shape[1:]), generator=g) for g in generator])
    return torch.randn(shape, generator=generator)


def _interior4(buf: Tensor, pad: int) -> Tensor:
    """The interior rows of a zero-bordered buffer (B, H + 2 pad, C) as a channels_last (B, C, H, 1) view."""
    B, hp, C = buf.shape  # noqa: N806
    return buf.as_strided((B, C, hp - 2 * pad, 1), (hp * C, 1, C, C), buf.storage_offset() + pad * C)


class _ConvRun:
    """One Conv1d of a fixed pass: im2col copy from a zero-bordered buffer, then one `addmm` into its own output.

    src: the input with its border, (B, H + 2 pad, Cin); conv: (weight (k * Cin, Cout) laid out [tap, in-channel],
    bias (Cout,), k, pad, stride). `out` (B * Ho, Cout) and `out4` (its channels_last (B, Cout, Ho, 1) view) hold
    the result; `dst` (B * Ho, Cout), when given, is written instead (the interior of the next buffer).
    """

    def __init__(self, conv: tuple, src: Tensor, dst: Tensor | None = None):
        w, b, k, pad, stride = conv
        B, hp, C = src.shape  # noqa: N806
        ho = (hp - k) // stride + 1
        self.w, self.b, self.pad = w, b, pad
        rows = B * ho
        padded = rows < GEMM_MIN_ROWS  # zero rows below the real ones (see GEMM_MIN_ROWS)
        if k == 1 and stride == 1 and not padded:  # pad is 0: the input is already the (B * H, Cin) matrix
            self.cols, self.im2col = src.view(B * hp, C), None
        else:
            self.cols = src.new_zeros(max(rows, GEMM_MIN_ROWS), k * C)
            windows = src.as_strided(
                (B, ho, k * C), (hp * C, stride * C, 1)
            )  # row i: input rows i*s .. i*s + k - 1
            self.im2col = (self.cols[:rows].view(B, ho, k * C), windows)
        cout = w.shape[1]
        self.out = dst if dst is not None and not padded else src.new_empty(max(rows, GEMM_MIN_ROWS), cout)
        self.out4 = self.out.as_strided((B, cout, ho, 1), (ho * cout, 1, cout, cout))
        #: (destination, source) copied after the product: `dst` when the padded product could not write into it
        self.copy_to: tuple[Tensor, Tensor] | None = (
            (dst, self.out[:rows]) if dst is not None and padded else None
        )

    def center(self, c_in: int) -> Tensor:
        """The centre tap of the im2col matrix: the unpadded input (B * H, Cin) (stride-1 convs; with the zero rows of
        a padded product below it)."""
        return self.cols[:, self.pad * c_in : (self.pad + 1) * c_in] if self.im2col is not None else self.cols

    def __call__(self) -> Tensor:
        if self.im2col is not None:
            self.im2col[0].copy_(self.im2col[1])
        torch.addmm(self.b, self.cols, self.w, out=self.out)
        return self.out4


class _ResRun:
    """A `FiLMResBlock1d` of a fixed pass: reads its zero-bordered input buffer, writes its own output buffer.

    The output (B, H + 2 out_pad, C) is bordered for the conv that reads it next (0: nothing pads it).
    """

    def __init__(self, res: tuple, src: Tensor, src_pad: int, out_pad: int):
        (c1, self.gn1), (c2, self.gn2), skip = res
        B, hp, c_in = src.shape  # noqa: N806
        H, C = hp - 2 * src_pad, c1[0].shape[1]  # noqa: N806
        self.conv1 = _ConvRun(c1, src)
        self.mid = src.new_zeros(B, H + 2 * c2[3], C)
        self.mid4 = _interior4(self.mid, c2[3])
        self.conv2 = _ConvRun(c2, self.mid)
        if skip is not None:  # a 1x1 conv of the block input: the centre tap of conv1's im2col matrix
            center = self.conv1.center(c_in)  # (max(B * H, GEMM_MIN_ROWS), Cin)
            self.skip = (skip[1], center, skip[0], src.new_empty(center.shape[0], C))
            self.skip4 = self.skip[3].as_strided((B, C, H, 1), (H * C, 1, C, C))
        else:
            self.skip, self.skip4 = None, _interior4(src, src_pad)
        self.out = src.new_zeros(B, H + 2 * out_pad, C)
        self.out3 = self.out[:, out_pad : out_pad + H]  # (B, H, C)
        self.out4 = _interior4(self.out, out_pad)

    def __call__(self, film: tuple[Tensor | None, Tensor]) -> None:
        groups, weight, bias, eps = self.gn1
        h = F.mish(
            torch.group_norm(self.conv1(), groups, weight, bias, eps, False), inplace=True
        )  # (B, C, H, 1)
        s1p, shift = film
        if s1p is not None:
            torch.addcmul(shift, h, s1p, out=self.mid4)
        else:
            torch.add(h, shift, out=self.mid4)
        groups, weight, bias, eps = self.gn2
        h = F.mish(torch.group_norm(self.conv2(), groups, weight, bias, eps, False), inplace=True)
        if self.skip is not None:
            b, x, w, out = self.skip
            torch.addmm(b, x, w, out=out)
        torch.add(h, self.skip4, out=self.out4)


class _UnetPass:
    """The U-Net pass for one (B, H, dtype, device): every buffer and view built once, then a fixed op sequence.

    Activations are channels-last: (B, H, C) buffers with a zero border where a conv reads them, viewed as
    channels_last (B, C, H, 1) for GroupNorm / FiLM / residual ops that write straight into the next buffer.
    """

    def __init__(self, plan: "UnetInferencePlan", like: Tensor):
        B, H, A = like.shape  # noqa: N806
        p0 = plan.downs[0][0][0][3]
        self.x_buf = like.new_zeros(B, H + 2 * p0, A)
        self.x3 = self.x_buf[:, p0 : p0 + H]
        final_pad = plan.final_block[0][3]
        src, src_pad, self.downs, levels = self.x_buf, p0, [], []
        for i, (res, down) in enumerate(zip(plan.downs, plan.down_samples, strict=True)):
            last = i == len(plan.downs) - 1
            out_pad = down[3] if down is not None else (final_pad if last and not plan.ups else 0)
            block = _ResRun(res, src, src_pad, out_pad)
            levels.append(block)
            down_run = None
            if down is not None:
                src_pad = plan.downs[i + 1][0][0][3]
                h_low, c = block.out3.shape[1] // 2, block.out3.shape[2]
                src = like.new_zeros(B, h_low + 2 * src_pad, c)
                # batch 1: the downsampling conv writes straight into the next block's bordered input
                dst = src[0, src_pad : src_pad + h_low] if B == 1 else None
                down_run = _ConvRun(down, block.out, dst)
                if B > 1:  # (B * Ho, C) rows are not one matrix inside the bordered buffer: copy them in
                    down_run.copy_to = (src[:, src_pad : src_pad + h_low], down_run.out.view(B, h_low, c))
            self.downs.append((block, down_run))
        levels.pop()  # the deepest level's output feeds the first up block directly
        deep, self.ups = self.downs[-1][0], []
        for j, res in enumerate(plan.ups):
            skip = levels.pop()
            hd, cd = deep.out3.shape[1:]
            pad = res[0][0][3]
            cat = like.new_zeros(B, 2 * hd + 2 * pad, cd + skip.out3.shape[2])
            inner = cat[:, pad : pad + 2 * hd]
            fills = (
                (inner[..., :cd].view(B, hd, 2, cd), deep.out3[:, :, None]),
                (inner[..., cd:], skip.out3),
            )
            out_pad = final_pad if j == len(plan.ups) - 1 else 0
            deep = _ResRun(res, cat, pad, out_pad)
            self.ups.append((fills, deep))
        self.final = _ConvRun(plan.final_block[0], deep.out)
        self.final_gn, (self.out_w, self.out_b) = plan.final_block[1], plan.final_conv[:2]
        self.shape = (B, H, A)

    def __call__(self, x: Tensor, films: list[tuple[Tensor | None, Tensor]]) -> Tensor:
        """x (B, H, A), one step's FiLM parameters -> (B, H, A) (a new tensor)."""
        self.x3.copy_(x)
        it = iter(films)
        for block, down in self.downs:
            block(next(it))
            if down is not None:
                down()
                if down.copy_to is not None:
                    down.copy_to[0].copy_(down.copy_to[1])
        for fills, block in self.ups:
            for dst, src in fills:  # [nearest-neighbour upsampled deeper output, skip] along channels
                dst.copy_(src)
            block(next(it))
        groups, weight, bias, eps = self.final_gn
        h = F.mish(
            torch.group_norm(self.final(), groups, weight, bias, eps, False), inplace=True
        )  # (B, C, H, 1)
        B, H, A = self.shape  # noqa: N806
        rows = _pad_rows(h.permute(0, 2, 3, 1).reshape(B * H, -1), GEMM_MIN_ROWS)
        return torch.addmm(self.out_b, rows, self.out_w)[: B * H].view(B, H, A)


class UnetInferencePlan:
    """`ConditionalUnet1d` at inference with its weights laid out once: the same function, far fewer ops.

    At batch 1 on a CPU one U-Net pass is ~2 M multiply-adds wrapped in a few hundred microseconds of dispatch:
    `conv1d` on length-8 sequences goes through unsqueeze and `slow_conv2d` (allocations, bias copies); at batch > 1
    through oneDNN, slower per sample than batch 1. Here activations stay channels-last (B, H, C): every conv is an
    im2col copy plus one `addmm` ((B * Ho, k * Cin) @ (k * Cin, Cout)) into a preallocated buffer, GroupNorm and
    Mish run on channels_last views of it, and FiLM / residual ops write straight into the zero-bordered buffer the
    next conv reads (`_UnetPass`: every buffer and view built once per batch shape, no padding copies, no per-pass
    allocation but GroupNorm's output). The FiLM parameters of all denoising steps come from one product (the
    step-embedding half of FiLM's linear layer is cached per timestep tuple: the DDIM timesteps are fixed).
    `ConditionalUnet1d.denoise` stays the reference (training; tests check the two agree).

    A plan is a snapshot of the weights: `fresh()` is False once any weight changed in place or moved (an
    optimizer step, an EMA update, a state-dict load, `.to()`), and `RhDiffusionPolicy` then builds a new one
    (and drops it at `reset()`). Not thread-safe (the buffers are shared), like the policy's observation history.
    """

    def __init__(self, unet: "ConditionalUnet1d"):
        self.tensors = [*unet.parameters(), *unet.buffers()]
        self.key = self._key()
        self.downs = [self._res(b) for b in unet.downs]
        self.down_samples = [self._conv(d) if isinstance(d, nn.Conv1d) else None for d in unet.down_samples]
        self.ups = [self._res(b) for b in unet.ups]
        self.final_block = self._block(unet.final[0])
        self.final_conv = self._conv(unet.final[1])
        # FiLM = Linear(Mish([emb(t), cond])) = Mish(emb(t)) @ We^T + Mish(cond) @ Wc^T + b
        linear, de = unet.film[1], unet.step_emb.dim
        self.step_emb = unet.step_emb
        self.film_w_emb = linear.weight.detach()[:, :de].t().contiguous()  # (De, F)
        self.film_w_cond = linear.weight.detach()[:, de:].t().contiguous()  # (Dc, F)
        self.film_b = linear.bias.detach()
        self.film_sizes = unet.film_sizes
        self.film_scale = [b.film_scale for b in (*unet.downs, *unet.ups)]
        one = torch.zeros(sum(self.film_sizes), dtype=linear.weight.dtype, device=linear.weight.device)
        offset = 0
        for size, scale in zip(self.film_sizes, self.film_scale, strict=True):
            if scale:
                one[offset : offset + size // 2] = 1.0  # FiLM multiplies by 1 + scale
            offset += size
        self.scale_one = one  # (F,)
        self._emb: dict[tuple[int, ...], Tensor] = {}
        #: (timesteps, B, dtype, device) -> ((S, B, F) buffer, its per-step per-block views), see `films`
        self._film_views: dict[tuple, tuple[Tensor, list]] = {}
        self._passes: dict[tuple, _UnetPass] = {}  # (x shape, dtype, device) -> its buffers and views

    def _key(self) -> list[tuple[int, int]]:
        return [(t.data_ptr(), t._version) for t in self.tensors]

    def fresh(self) -> bool:
        """True while every weight is the one the plan was built from (same storage, no in-place change since)."""
        return self._key() == self.key

    @staticmethod
    def _conv(conv: nn.Conv1d) -> tuple[Tensor, Tensor, int, int, int]:
        w = conv.weight.detach()  # (Cout, Cin, k)
        w_cols = w.permute(2, 1, 0).reshape(-1, w.shape[0]).contiguous()  # (k * Cin, Cout)
        return w_cols, conv.bias.detach(), w.shape[2], conv.padding[0], conv.stride[0]

    @classmethod
    def _block(cls, block: "Conv1dBlock"):
        conv, gn = block[0], block[1]
        return cls._conv(conv), (gn.num_groups, gn.weight.detach(), gn.bias.detach(), gn.eps)

    @classmethod
    def _res(cls, res: "FiLMResBlock1d"):
        skip = cls._conv(res.skip) if isinstance(res.skip, nn.Conv1d) else None
        return cls._block(res.block1), cls._block(res.block2), skip

    def films(self, timesteps: tuple[int, ...], cond: Tensor) -> list[list[tuple[Tensor | None, Tensor]]]:
        """FiLM (1 + scale, bias) per denoising step and block, each (B, C, 1, 1), from cond (B, Dc)."""
        emb = self._emb.get(timesteps)
        if emb is None:
            t = torch.tensor(timesteps, device=cond.device)
            emb = self._emb[timesteps] = F.mish(self.step_emb(t)) @ self.film_w_emb  # (S, F)
        B = cond.shape[0]  # noqa: N806
        f = torch.addmm(self.film_b, _pad_rows(F.mish(cond), GEMM_MIN_ROWS), self.film_w_cond)[:B]  # (B, F)
        key = (timesteps, B, cond.dtype, cond.device)
        if key not in self._film_views:  # the split into steps and blocks: views of one buffer, made once
            buf = cond.new_empty(len(timesteps), B, emb.shape[1])  # (S, B, F)
            per_block = []
            for part, scale in zip(
                buf[..., None, None].split(self.film_sizes, dim=2), self.film_scale, strict=True
            ):
                if scale:
                    s1p, bias = part.chunk(2, dim=2)
                    per_block.append(list(zip(s1p.unbind(0), bias.unbind(0), strict=True)))
                else:
                    per_block.append([(None, b) for b in part.unbind(0)])
            self._film_views[key] = (buf, [list(step) for step in zip(*per_block, strict=True)])
        buf, views = self._film_views[key]
        torch.add(emb[:, None], f[None], out=buf).add_(self.scale_one)  # (S, B, F), read through `views`
        return views  # [S][blocks], valid until the next call

    def denoise(self, x: Tensor, films: list[tuple[Tensor | None, Tensor]]) -> Tensor:
        """x (B, H, A), one step's `films` -> (B, H, A), equal to `ConditionalUnet1d.denoise` up to rounding."""
        key = (x.shape, x.dtype, x.device)
        run = self._passes.get(key)
        if run is None:
            run = self._passes[key] = _UnetPass(self, x)
        return run(x, films)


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
    """Observation encoder + denoiser (+ the training-only regression head `aux_head`, (B, Dc) -> (B, H * A), when
    `aux_regression_weight` > 0). The EMA copy in `RhDiffusionPolicy` is another instance of this."""

    def __init__(self, config: RhDiffusionConfig):
        super().__init__()
        self.encoder = ObservationEncoder(config)
        action_dim = config.action_feature.shape[0]
        net = ConditionalUnet1d if config.denoiser == "unet" else TransformerDenoiser
        self.denoiser = net(config, action_dim, self.encoder.out_dim)
        self.aux_head = None
        if config.aux_regression_weight > 0:
            self.aux_head = nn.Linear(self.encoder.out_dim, config.horizon * action_dim)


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
    #: Sample with `UnetInferencePlan` and the precomputed DDIM step (True), or with the reference modules
    #: (`ConditionalUnet1d.denoise`, `_ddim_step`); both compute the same chunk up to float rounding (tested).
    fast_sampling: bool = True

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
        self._unet_plans: dict[int, UnetInferencePlan] = {}  # id(denoiser) -> plan (see `_unet_plan`)
        self._ddim_cache = None  # (num_inference_steps, timesteps, coefficients), see `_ddim_table`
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

    #: Batched rollouts can reproduce batch-1 episodes exactly: `reset(seed=[...])` gives every batch row its own
    #: generator, and with the fast sampler on state observations row b's chunk is bitwise the one a batch-1
    #: episode reset with `seed[b]` samples (`GEMM_MIN_ROWS`; `lerobot compare batch_size=N` relies on it).
    supports_row_seeds: bool = True

    def episode_seed(self) -> int:
        """The sampling seed `reset()` uses when given none: `config.inference_seed`, else one draw from torch's
        global RNG (the only use of global state: it reads LeRobot's `set_seed`)."""
        if self.config.inference_seed is not None:
            return self.config.inference_seed
        return int(torch.randint(2**62, ()))

    def reset(self, seed: int | list[int] | None = None) -> None:
        """Start an episode: clear the observation history and plans, reseed the sampling generator.

        The same seed gives the same rollout. LeRobot's `set_seed(seed)` before the episode (lerobot-eval,
        `lerobot compare`, DAgger's evaluation) fixes it when no seed is configured.

        Args:
            seed: seed of the sampling generator; defaults to `episode_seed()`. A list: one generator per batch
                row (B seeds for a batch of B episodes), row b drawing what a batch-1 episode with `seed[b]` draws.
        """
        seed = self.episode_seed() if seed is None else seed
        if isinstance(seed, (list, tuple)):
            self._generator = [torch.Generator().manual_seed(int(s)) for s in seed]
        else:
            self._generator = torch.Generator().manual_seed(seed)
        self._history: dict[str, deque[Tensor]] = {}
        self._chunk: Tensor | None = None  # (B, H, A) current plan
        self._pos = 0  # index in _chunk of the next action to run
        self._end = 0  # index in _chunk where this plan's executed actions end
        self._ensembler = TemporalEnsembler(self.config.horizon, self.config.temporal_ensemble_coeff)
        self._unet_plans.clear()  # rebuilt from the current weights at the first sample (cheap, once an episode)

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
        info = {}
        if self.model.aux_head is not None:  # the regression head's error on the clean chunk, same mask
            aux = F.mse_loss(
                self.model.aux_head(cond).view_as(actions), actions, reduction="none"
            )  # (B, H, A)
            info["aux_loss"] = aux.mean().item()
            loss = loss + self.config.aux_regression_weight * aux
        if self.config.do_mask_loss_for_padding and "action_is_pad" in batch:
            loss = loss * (~batch["action_is_pad"])[..., None]
        per_sample = loss.mean(dim=(1, 2))  # (B,)
        if reduction == "none":
            return per_sample, {"loss": per_sample.mean().item(), **info}
        out = per_sample.mean()
        return out, {"loss": out.item(), **info}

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
            generator: CPU torch.Generator for the initial and inpainting noise (and DDPM noise), or a list of
                one per batch row (`reset(seed=[...])`).
            noise: optional initial noise (B, H, A) instead of drawing it.
            known: (B, H, A) previous plan aligned with the new chunk (RePaint-style inpainting), or None.
            weights: (H,) blend weight of `known` per step (1 = replaced exactly); required with `known`.
        Returns: (B, H, A).
        """
        net = self.inference_model
        cond = self._encode(net, obs)  # (B, Dc): once per chunk, not per denoising step
        B = cond.shape[0]  # noqa: N806
        H, A = self.config.horizon, self.config.action_feature.shape[0]  # noqa: N806
        device, dtype = cond.device, cond.dtype
        if noise is None:
            noise = _randn((B, H, A), generator)
        x = noise.to(device=device, dtype=dtype)  # (B, H, A)
        sched = self.sample_scheduler
        ddim = self.config.sampler == "ddim"
        if ddim and self.fast_sampling:  # timesteps and per-step coefficients computed once per step count
            timesteps, coeffs = self._ddim_table()
        else:  # diffusers' multistep / stochastic samplers keep state: reset it every chunk (and the reference)
            sched.set_timesteps(self.config.num_inference_steps)
            timesteps = tuple(int(t) for t in sched.timesteps)
            acp = sched.alphas_cumprod
            coeffs = [(float(acp[t]) ** 0.5, (1 - float(acp[t])) ** 0.5) for t in timesteps]
        den = net.denoiser
        fast = self.fast_sampling and isinstance(den, ConditionalUnet1d)
        films = None
        if fast:
            plan = self._unet_plan(den)
            films = plan.films(timesteps, cond)  # [S][blocks] FiLM parameters, all steps in one product
        elif isinstance(den, ConditionalUnet1d):  # reference; FiLM is independent of x: one call, all steps
            t_all = torch.tensor(timesteps, device=device).repeat_interleave(B)  # (S * B,)
            films = den.film_params(t_all, cond.repeat(len(timesteps), 1)).view(len(timesteps), B, -1)
        if known is not None:
            known = known.to(device=device, dtype=dtype)
            w = weights.to(device=device, dtype=dtype)[None, :, None]  # (1, H, 1)
        for k, t in enumerate(timesteps):
            if known is not None:  # RePaint-style replacement at the current noise level
                sa_t, sb_t = coeffs[k][:2]  # sqrt(alpha_bar_t), sqrt(1 - alpha_bar_t)
                eps = _randn((B, H, A), generator).to(x)
                x = torch.lerp(x, sa_t * known + sb_t * eps, w)
            if fast:
                out = plan.denoise(x, films[k])  # (B, H, A)
            elif films is not None:
                out = den.denoise(x, films[k])  # (B, H, A)
            else:
                out = den(x, torch.full((B,), t, dtype=torch.long, device=device), cond)  # (B, H, A)
            if ddim:
                x = self._ddim_fast(out, x, *coeffs[k]) if self.fast_sampling else self._ddim_step(out, t, x)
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

    def _encode(self, net: RhDiffusionModel, obs: dict[str, Tensor]) -> Tensor:
        """`net.encoder(obs)` (B, Dc); state-only batches whose MLP products have fewer than `GEMM_MIN_ROWS` rows
        (B * To) run zero-padded, so each row's embedding does not depend on the batch size."""
        B, to = next(iter(obs.values())).shape[:2]  # noqa: N806
        if self.config.image_features or B * to >= GEMM_MIN_ROWS:
            return net.encoder(obs)
        rows = -(-GEMM_MIN_ROWS // to)
        return net.encoder({k: _pad_rows(v, rows) for k, v in obs.items()})[:B]

    def _unet_plan(self, unet: ConditionalUnet1d) -> UnetInferencePlan:
        """The cached `UnetInferencePlan` of `unet`, rebuilt when any of its weights changed since it was made."""
        plan = self._unet_plans.get(id(unet))
        if plan is None or not plan.fresh():
            plan = self._unet_plans[id(unet)] = UnetInferencePlan(unet)
        return plan

    def _ddim_table(self) -> tuple[tuple[int, ...], list[tuple[float, float, float, float]]]:
        """DDIM timesteps and (sqrt a_t, sqrt(1 - a_t), sqrt a_prev, sqrt(1 - a_prev)) per step, cached per step count.

        a = the sample scheduler's alphas_cumprod; a_prev of the last step is its final_alpha_cumprod. The same
        floats `_ddim_step` computes per call.
        """
        n = self.config.num_inference_steps
        if self._ddim_cache is None or self._ddim_cache[0] != n:
            sched = self.sample_scheduler
            sched.set_timesteps(n)
            timesteps = tuple(int(t) for t in sched.timesteps)
            step = sched.config.num_train_timesteps // sched.num_inference_steps
            acp = sched.alphas_cumprod
            coeffs = []
            for t in timesteps:
                a_t = acp[t].item()
                a_prev = acp[t - step].item() if t - step >= 0 else float(sched.final_alpha_cumprod)
                coeffs.append((a_t**0.5, (1 - a_t) ** 0.5, a_prev**0.5, (1 - a_prev) ** 0.5))
            self._ddim_cache = (n, timesteps, coeffs)
        return self._ddim_cache[1], self._ddim_cache[2]

    def _ddim_fast(
        self, out: Tensor, x: Tensor, sa_t: float, sb_t: float, sa_prev: float, sb_prev: float
    ) -> Tensor:
        """`_ddim_step` with its coefficients precomputed (`_ddim_table`) and in-place arithmetic on fresh tensors."""
        if self.config.prediction_type == "epsilon":
            eps, x0 = out, torch.add(x, out, alpha=-sb_t).div_(sa_t)
        else:
            x0, eps = out, torch.add(x, out, alpha=-sa_t).div_(sb_t)
        if self.config.clip_sample:
            x0 = x0.clamp(-self.config.clip_sample_range, self.config.clip_sample_range)
        return eps.mul(sb_prev).add_(x0, alpha=sa_prev)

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
            check_cameras(list(self.config.image_features), batch)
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
            known = w = None  # receding horizon with d = 0 (the default, Ta = 1 included): nothing to keep
            if overlap > 0:
                known = F.pad(left, (0, 0, 0, c.horizon - left.shape[1]))  # (B, H, A)
                w = inpaint_weights(c.horizon, d, overlap, c.inpaint_weight, c.inpaint_decay)
            self._chunk = self.sample(obs, g, known=known, weights=w)
            self._pos, self._end = 0, d + ta
        action = self._chunk[:, self._pos]  # (B, A)
        self._pos += 1
        return action
