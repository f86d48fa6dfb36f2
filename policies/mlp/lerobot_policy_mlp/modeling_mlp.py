"""Deterministic MLP behaviour cloning: obs (B, To, D) -> action chunk (B, H, A), executed Ta at a time.

Axis letters: B batch, To observation steps, H prediction horizon, Ta executed steps, A action dim,
Ds/De state / environment-state dims, N cameras, C/Hi/Wi image channels/height/width, F image feature width.

Pieces, top to bottom:
  - `conv_output_size` (pure, the spatial size after the encoder's stride-2 convolutions);
  - `SmallConvImageEncoder` (stride-2 3x3 convs, flatten, Linear: keeps where things are in the image);
  - `MlpModel` (concatenate [state, env state, image features] over To steps -> MLP -> (B, H, A));
  - `MlpPolicy` (LeRobot policy: observation history, action queue, MSE / L1 loss).
"""

from collections import deque

import einops
import torch
import torch.nn.functional as F
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_embodied_cameras import check_cameras, random_shift
from torch import Tensor, nn

from .configuration_mlp import MlpConfig

_ACTIVATIONS = {"relu": nn.ReLU, "gelu": nn.GELU, "mish": nn.Mish, "silu": nn.SiLU}


def conv_output_size(size: int, n_layers: int) -> int:
    """Spatial size after `n_layers` 3x3 convolutions with stride 2 and padding 1: ceil(size / 2) each time."""
    for _ in range(n_layers):
        size = (size - 1) // 2 + 1
    return size


class SmallConvImageEncoder(nn.Module):
    """(B, C, Hi, Wi) -> (B, F): stride-2 3x3 conv + ReLU per width, flatten, Linear + ReLU.

    Flattening (rather than global pooling) keeps the spatial layout, which is what a reaching policy needs.
    """

    def __init__(self, shape: tuple[int, int, int], channels: tuple[int, ...], out_dim: int):
        super().__init__()
        c_in, h, w = shape
        layers: list[nn.Module] = []
        for c in channels:
            layers += [nn.Conv2d(c_in, c, kernel_size=3, stride=2, padding=1), nn.ReLU()]
            c_in = c
        self.convs = nn.Sequential(*layers)
        flat = c_in * conv_output_size(h, len(channels)) * conv_output_size(w, len(channels))
        self.out = nn.Sequential(nn.Flatten(), nn.Linear(flat, out_dim), nn.ReLU())

    def forward(self, x: Tensor) -> Tensor:
        return self.out(self.convs(x))  # (B, F)


class MlpModel(nn.Module):
    """Observations {key: (B, To, ...)} -> normalized action chunk (B, H, A).

    Input vector per sample: [state (To*Ds), env state (To*De), image features (To*N*F)], in that order;
    cameras in sorted key order, each with its own encoder; in training mode the images are randomly shifted
    first (`image_random_shift`).
    """

    def __init__(self, config: MlpConfig):
        super().__init__()
        self.config = config
        self.vector_keys = [k for k in (OBS_STATE, OBS_ENV_STATE) if k in config.input_features]
        self.image_keys = sorted(config.image_features)
        self.image_encoders = nn.ModuleList(
            SmallConvImageEncoder(
                tuple(config.image_features[k].shape), config.image_encoder_channels, config.image_feature_dim
            )
            for k in self.image_keys
        )
        per_step = sum(config.input_features[k].shape[0] for k in self.vector_keys)
        per_step += len(self.image_keys) * config.image_feature_dim
        self.action_dim = config.action_feature.shape[0]
        layers: list[nn.Module] = []
        d_in = config.n_obs_steps * per_step
        for d in config.hidden_dims:
            layers.append(nn.Linear(d_in, d))
            if config.layer_norm:
                layers.append(nn.LayerNorm(d))
            layers.append(_ACTIVATIONS[config.activation]())
            if config.dropout > 0:
                layers.append(nn.Dropout(config.dropout))
            d_in = d
        layers.append(nn.Linear(d_in, config.horizon * self.action_dim))
        self.head = nn.Sequential(*layers)

    def forward(self, obs: dict[str, Tensor]) -> Tensor:
        parts = [einops.rearrange(obs[k], "b t d -> b (t d)") for k in self.vector_keys]  # (B, To*D) each
        for key, encoder in zip(self.image_keys, self.image_encoders, strict=True):
            img = obs[key]  # (B, To, C, Hi, Wi)
            if self.training:
                img = random_shift(img[:, :, None], self.config.image_random_shift)[:, :, 0]
            feats = encoder(einops.rearrange(img, "b t c h w -> (b t) c h w"))  # (B*To, F)
            parts.append(einops.rearrange(feats, "(b t) f -> b (t f)", b=img.shape[0]))  # (B, To*F)
        out = self.head(torch.cat(parts, dim=-1))  # (B, H*A)
        return einops.rearrange(out, "b (h a) -> b h a", h=self.config.horizon)  # (B, H, A)


class MlpPolicy(PreTrainedPolicy):
    """MLP behaviour-cloning baseline.

    Data contract: training batch `observation.*` (B, ...) for To = 1 or (B, To, ...), and `action` (B, A) for
    H = 1 or (B, H, A) (+ `action_is_pad` (B, H)); `predict_action_chunk` -> (B, H, A) starting at the current
    step; `select_action` -> (B, A). All tensors are normalized (LeRobot's processors do it, see
    `processor_mlp.py`).
    """

    config_class = MlpConfig
    name = "mlp"

    def __init__(self, config: MlpConfig, **kwargs):
        """`kwargs` (`dataset_stats`, `dataset_meta` from `make_policy`) are unused: normalization is in the processors."""
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.model = MlpModel(config)
        self.reset()

    # -- LeRobot hooks ---------------------------------------------------------------------------------------

    def get_optim_params(self):
        return self.model.parameters()

    def reset(self) -> None:
        """Start an episode: clear the observation history and the action queue."""
        self._history: dict[str, deque[Tensor]] = {}
        self._chunk: Tensor | None = None  # (B, Ta, A) actions of the current prediction to execute
        self._pos = 0  # index in _chunk of the next action to run

    def planned_actions(self) -> Tensor | None:
        """The queued actions not yet returned by `select_action`, (B, Ta', A) normalized, or None when empty.

        Right after a `select_action` that predicted, Ta' = Ta - 1; it shrinks by one per step (per-step
        control, Ta = 1, never has a remainder).
        """
        if self._chunk is None or self._pos >= self._chunk.shape[1]:
            return None
        return self._chunk[:, self._pos :]

    # -- Observations ----------------------------------------------------------------------------------------

    def _observation_keys(self) -> list[str]:
        return self.model.vector_keys + self.model.image_keys

    def _step_ndim(self, key: str) -> int:
        """Dims of one sample at one step: 1 for vectors, 3 for images."""
        return 3 if key in self.model.image_keys else 1

    def _has_time_axis(self, batch: dict[str, Tensor]) -> bool:
        key = self._observation_keys()[0]
        if key not in batch:
            raise KeyError(f"mlp expects {key!r} in the batch; got keys {sorted(batch)}.")
        return batch[key].ndim == self._step_ndim(key) + 2

    def _stack_observations(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """{key: (B, To, ...)} from a batch with a time axis, or from one step (B, ...) when To = 1."""
        to = self.config.n_obs_steps
        check_cameras(self.model.image_keys, batch)
        out = {}
        for key in self._observation_keys():
            if key not in batch:
                raise KeyError(f"mlp expects {key!r} in the batch; got keys {sorted(batch)}.")
            v = batch[key]
            if v.ndim == self._step_ndim(key) + 1:
                if to != 1:
                    raise ValueError(
                        f"{key!r} has no time axis (shape {tuple(v.shape)}) but n_obs_steps={to}: pass "
                        f"(B, {to}, ...) windows (lerobot-train builds them from observation_delta_indices)."
                    )
                v = v[:, None]  # (B, 1, ...)
            if v.ndim != self._step_ndim(key) + 2 or v.shape[1] != to:
                raise ValueError(
                    f"{key!r} must be (B, n_obs_steps={to}, ...) or, for n_obs_steps=1, (B, ...); got "
                    f"{tuple(v.shape)}."
                )
            out[key] = v
        return out

    def _push_observation(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """Append one step (B, ...) to the history (filled with it after `reset()`); return (B, To, ...)."""
        check_cameras(self.model.image_keys, batch)
        for key in self._observation_keys():
            if key not in batch:
                raise KeyError(f"mlp expects {key!r} in the batch; got keys {sorted(batch)}.")
            q = self._history.setdefault(key, deque(maxlen=self.config.n_obs_steps))
            if not q:
                q.extend([batch[key]] * self.config.n_obs_steps)
            else:
                q.append(batch[key])
        return {k: torch.stack(list(q), dim=1) for k, q in self._history.items()}

    # -- Training --------------------------------------------------------------------------------------------

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        """Regression loss on normalized actions: batch -> loss () (or (B,) with reduction="none")."""
        obs = self._stack_observations(batch)
        actions = batch[ACTION]
        H, A = self.config.horizon, self.model.action_dim  # noqa: N806 (axis letters)
        if actions.ndim == 2 and H == 1:
            actions = actions[:, None]  # (B, 1, A)
        if actions.ndim != 3 or tuple(actions.shape[1:]) != (H, A):
            raise ValueError(
                f"`action` must be (B, horizon={H}, {A})" + (f" or (B, {A})" if H == 1 else "") + f"; got "
                f"{tuple(batch[ACTION].shape)}. Build the dataset with delta_timestamps from this config "
                "(lerobot-train does this)."
            )
        pred = self.model(obs)  # (B, H, A)
        loss_fn = F.mse_loss if self.config.loss == "mse" else F.l1_loss
        loss = loss_fn(pred, actions, reduction="none")  # (B, H, A)
        pad_key = f"{ACTION}_is_pad"
        if self.config.do_mask_loss_for_padding and pad_key in batch and batch[pad_key].ndim == 2:
            valid = (~batch[pad_key]).to(loss.dtype)[..., None]  # (B, H, 1)
            per_sample = (loss * valid).sum(dim=(1, 2)) / (valid.sum(dim=(1, 2)) * A).clamp_min(1.0)  # (B,)
        else:
            per_sample = loss.mean(dim=(1, 2))  # (B,)
        if reduction == "none":
            return per_sample, {"loss": per_sample.mean().item()}
        out = per_sample.mean()
        return out, {"loss": out.item()}

    # -- Inference -------------------------------------------------------------------------------------------

    @torch.inference_mode()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """Predict a chunk (B, H, A) starting at the current step.

        Args:
            batch: observations, either histories (B, To, ...) (used as is) or one step (B, ...) (appended to the
                policy's observation history, filled with it at the first call after `reset()`).
        """
        has_time = self._has_time_axis(batch)
        obs = self._stack_observations(batch) if has_time else self._push_observation(batch)
        return self.model(obs)  # (B, H, A)

    @torch.inference_mode()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """One action (B, A) for the current step; predicts a chunk every Ta steps and queues Ta of it.

        batch: one observation step (B, ...) (normalized).
        """
        obs = self._push_observation(batch)  # every step, so the history stays contiguous
        if self._chunk is None or self._pos >= self._chunk.shape[1]:
            self._chunk = self.model(obs)[:, : self.config.n_action_steps]  # (B, Ta, A)
            self._pos = 0
        action = self._chunk[:, self._pos]  # (B, A)
        self._pos += 1
        return action
