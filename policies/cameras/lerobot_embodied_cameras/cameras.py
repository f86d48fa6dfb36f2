"""What a pixel policy reads, the camera-set check, and DrQ's random shift: one copy for rh_diffusion and mlp.

Axis letters: B batch, T observation steps, N cameras, C/Hi/Wi image channels/height/width.
"""

import einops
import torch
import torch.nn.functional as F
from torch import Tensor

#: The values of a policy config's ``observation`` field (see :func:`select_observations`).
OBSERVATION_MODES = ("auto", "pixels", "all")


def select_observations(input_features: dict, mode: str) -> dict:
    """The input features a policy reads under ``observation`` (a policy config field), in their order.

    ``auto``: with camera images, the images and ``observation.state`` (the privileged
    ``observation.environment_state`` is left out); without images, every feature. ``pixels``: the same as ``auto``
    with images, an error without. ``all``: every feature given.

    Raises:
        ValueError: ``mode`` is not one of :data:`OBSERVATION_MODES`, or ``pixels`` without an image feature.
    """
    from lerobot.configs import FeatureType

    if mode not in OBSERVATION_MODES:
        raise ValueError(f"`observation` must be one of {list(OBSERVATION_MODES)}. Got {mode!r}.")
    has_images = any(ft.type is FeatureType.VISUAL for ft in input_features.values())
    if mode == "pixels" and not has_images:
        raise ValueError(
            f"`observation=pixels` needs camera images among the input features; got {list(input_features)}. "
            "Record with env.obs_type=pixels_agent_pos, or use --policy.observation=auto."
        )
    if mode == "all" or not has_images:
        return dict(input_features)
    return {k: ft for k, ft in input_features.items() if ft.type is not FeatureType.ENV}


def check_cameras(expected: list[str], batch: dict) -> None:
    """Raise ValueError naming both camera sets when ``batch`` lacks one of the ``expected`` image keys."""
    missing = [k for k in expected if k not in batch]
    if missing:
        given = sorted(k for k in batch if k.startswith("observation.image"))
        raise ValueError(
            f"this policy was trained on the cameras {list(expected)}, but the observation has {given} "
            f"(missing {missing}): evaluate it on an env with the same cameras (env.cameras=[...]), or retrain."
        )


def random_shift(images: Tensor, pad: int, generator: torch.Generator | None = None) -> Tensor:
    """DrQ-style random shift: (B, T, N, C, Hi, Wi) -> the same shape, each (sample, camera) shifted at random.

    Every image is padded by ``pad`` pixels (edge replicated) and cropped back to (Hi, Wi) at an offset drawn
    uniformly from [0, 2 * pad] per axis; one offset per (sample, camera), shared by its T steps (a window of
    observation steps moves together, so no motion is invented). ``generator`` None draws from torch's global RNG.
    ``pad`` <= 0 returns ``images`` itself.
    """
    if pad <= 0:
        return images
    b, t, n, _, h, w = images.shape
    x = F.pad(einops.rearrange(images, "b t n c h w -> (b n) (t c) h w"), (pad,) * 4, mode="replicate")
    off = torch.randint(0, 2 * pad + 1, (b * n, 2), generator=generator, device="cpu").to(images.device)
    rows = off[:, :1] + torch.arange(h, device=images.device)  # (B*N, Hi)
    cols = off[:, 1:] + torch.arange(w, device=images.device)  # (B*N, Wi)
    batch_idx = torch.arange(b * n, device=images.device)[:, None, None]
    out = x[batch_idx, :, rows[:, :, None], cols[:, None, :]]  # (B*N, Hi, Wi, T*C)
    return einops.rearrange(out, "(b n) h w (t c) -> b t n c h w", b=b, n=n, t=t)
