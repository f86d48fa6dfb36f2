"""Pre/post-processing pipelines of `rh_diffusion` (LeRobot's own rename / batch / device / normalizer steps)."""

from typing import Any

import numpy as np
import torch
from lerobot.configs.types import FeatureType
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from .configuration_rh_diffusion import RhDiffusionConfig


def floor_stats(stats: dict[str, dict[str, Any]], keys: list[str], floor: float) -> dict[str, dict[str, Any]]:
    """A copy of ``stats`` where no normalization of ``keys`` divides by less than ``floor``.

    For each key: where ``max - min < floor`` (per dimension), min/max become ``centre -+ floor / 2``; where
    ``std < floor``, std becomes ``floor``. Other keys, other statistics and dimensions above the floor are kept.
    Values come back as float32 tensors of the same shapes.

    Args:
        stats: {feature key: {"min"/"max"/"mean"/"std"/...: array-like (D,)}}, e.g. `dataset.meta.stats`.
        keys: the features to floor (state, environment state, action; not images).
        floor: the smallest divisor, in the feature's own unit; 0 returns ``stats`` unchanged.
    """
    if floor <= 0:
        return stats
    out = {k: dict(v) for k, v in stats.items()}
    for key in keys:
        if key not in out:
            continue
        st = out[key]
        if "min" in st and "max" in st:
            lo = torch.as_tensor(np.asarray(st["min"]), dtype=torch.float32)  # (D,)
            hi = torch.as_tensor(np.asarray(st["max"]), dtype=torch.float32)  # (D,)
            narrow = (hi - lo) < floor
            centre = (hi + lo) / 2
            st["min"] = torch.where(narrow, centre - floor / 2, lo)
            st["max"] = torch.where(narrow, centre + floor / 2, hi)
        if "std" in st:
            std = torch.as_tensor(np.asarray(st["std"]), dtype=torch.float32)  # (D,)
            st["std"] = torch.clamp(std, min=floor)
    return out


def make_rh_diffusion_pre_post_processors(
    config: RhDiffusionConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Build the (preprocessor, postprocessor) pair.

    Preprocessor: rename -> add batch dim -> device -> normalize (inputs and `action`, per
    `config.normalization_mapping`). Postprocessor: unnormalize `action` (B, A) or (B, H, A) -> cpu.
    No custom steps, so checkpoints reload through LeRobot's step registry alone. The non-image features' stats
    are floored first (`config.norm_floor`, :func:`floor_stats`); the normalizer stores the floored stats.

    Args:
        config: the policy config (features, normalization mapping, device).
        dataset_stats: {feature key: {"min"/"max"/"mean"/"std": tensor}}, e.g. `dataset.meta.stats`.
    """
    if dataset_stats is not None:
        features = {**config.input_features, **config.output_features}
        keys = [k for k, ft in features.items() if ft.type is not FeatureType.VISUAL]
        dataset_stats = floor_stats(dataset_stats, keys, config.norm_floor)
    return make_default_pre_post_processors(config, dataset_stats)
